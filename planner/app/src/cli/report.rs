//! The one way every `--json` document is printed.

/// A typed report as one pretty JSON document, keys in alphabetical order (through
/// `serde_json::Value`, whose maps sort them): the order every `--json` document has.
pub fn json_document<T: serde::Serialize>(report: &T) -> serde_json::Result<String> {
    serde_json::to_string_pretty(&serde_json::to_value(report)?)
}
