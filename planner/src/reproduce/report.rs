//! The report's types: one [`Check`] per claim, its [`Verdict`], and the [`Summary`] counts.
//!
//! These are the document `rehabplan reproduce --json` prints: the field names and the
//! verdict words below are its stable keys.

use serde::Serialize;

/// How a claim of the article and the model's number compare.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
pub enum Verdict {
    /// The model reproduces the claim (within the check's tolerance).
    #[serde(rename = "agrees")]
    Agrees,
    /// It does not.
    #[serde(rename = "differs")]
    Differs,
    /// The number is the model's input (or a prior taken from the article): it cannot differ,
    /// so it is no evidence either way.
    #[serde(rename = "by construction")]
    ByConstruction,
    /// The article makes no checkable claim; the model's number is shown for completeness.
    #[serde(rename = "no claim")]
    NoClaim,
}

impl Verdict {
    /// Every verdict, in the order the summary lists them.
    pub const ALL: [Verdict; 4] = [
        Verdict::Agrees,
        Verdict::Differs,
        Verdict::ByConstruction,
        Verdict::NoClaim,
    ];

    /// [`Verdict::Agrees`] if `agrees`, else [`Verdict::Differs`].
    pub fn of(agrees: bool) -> Verdict {
        if agrees {
            Verdict::Agrees
        } else {
            Verdict::Differs
        }
    }

    /// The verdict in words, as the report prints it (`by construction`).
    pub fn as_str(self) -> &'static str {
        match self {
            Verdict::Agrees => "agrees",
            Verdict::Differs => "differs",
            Verdict::ByConstruction => "by construction",
            Verdict::NoClaim => "no claim",
        }
    }
}

/// One claim of the article next to the model's number. Every field is one line of text with
/// its numbers already formatted (units in `claim`).
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Check {
    /// Where the claim is in the article (`§4.2, Fig. 6`).
    pub section: String,
    /// What is claimed, with the unit in brackets (`knee range at n = 10, … [deg]`).
    pub claim: String,
    /// The article's number or words.
    pub article: String,
    /// The model's number, computed now.
    pub model: String,
    /// Model minus article (or the ratio, or the model's direction); `-` where there is none.
    pub difference: String,
    /// How the two compare.
    pub verdict: Verdict,
    /// Why they differ, or why the comparison proves nothing.
    pub reason: String,
}

/// How many checks have each verdict.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
pub struct Summary {
    /// Checks the model reproduces.
    pub agrees: usize,
    /// Checks it does not.
    pub differs: usize,
    /// Checks that hold by construction.
    #[serde(rename = "by construction")]
    pub by_construction: usize,
    /// Numbers shown where the article claims nothing.
    #[serde(rename = "no claim")]
    pub no_claim: usize,
}

impl Summary {
    /// Counts the verdicts of `checks`.
    pub fn of(checks: &[Check]) -> Summary {
        let mut s = Summary::default();
        for c in checks {
            *s.slot(c.verdict) += 1;
        }
        s
    }

    /// How many checks have verdict `v`.
    pub fn count(&self, v: Verdict) -> usize {
        match v {
            Verdict::Agrees => self.agrees,
            Verdict::Differs => self.differs,
            Verdict::ByConstruction => self.by_construction,
            Verdict::NoClaim => self.no_claim,
        }
    }

    /// The number of checks counted.
    pub fn total(&self) -> usize {
        Verdict::ALL.iter().map(|&v| self.count(v)).sum()
    }

    fn slot(&mut self, v: Verdict) -> &mut usize {
        match v {
            Verdict::Agrees => &mut self.agrees,
            Verdict::Differs => &mut self.differs,
            Verdict::ByConstruction => &mut self.by_construction,
            Verdict::NoClaim => &mut self.no_claim,
        }
    }
}

/// The article next to the model: every check, in the article's order, and their counts.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct ReproduceReport {
    /// The verdicts' counts over `checks`.
    pub summary: Summary,
    /// One row per claim.
    pub checks: Vec<Check>,
}

impl ReproduceReport {
    /// The report of `checks`, with their summary.
    pub fn new(checks: Vec<Check>) -> ReproduceReport {
        ReproduceReport {
            summary: Summary::of(&checks),
            checks,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(verdict: Verdict) -> Check {
        Check {
            section: "§0".into(),
            claim: "c".into(),
            article: "a".into(),
            model: "m".into(),
            difference: "-".into(),
            verdict,
            reason: "r".into(),
        }
    }

    #[test]
    fn verdicts_serialise_as_their_words() {
        for v in Verdict::ALL {
            assert_eq!(serde_json::to_value(v).unwrap(), v.as_str());
        }
        assert_eq!(Verdict::of(true), Verdict::Agrees);
        assert_eq!(Verdict::of(false), Verdict::Differs);
    }

    #[test]
    fn summary_counts_each_check_once_by_its_verdict() {
        use Verdict::*;
        let r = ReproduceReport::new(
            [Agrees, Differs, Differs, NoClaim, Differs, ByConstruction]
                .map(check)
                .to_vec(),
        );
        let want = Summary {
            agrees: 1,
            differs: 3,
            by_construction: 1,
            no_claim: 1,
        };
        assert_eq!(r.summary, want);
        assert_eq!(r.summary.total(), r.checks.len());
        assert_eq!(r.summary.count(Differs), 3);
    }

    #[test]
    fn the_document_has_the_stable_keys_in_sorted_order() {
        let r = ReproduceReport::new(vec![check(Verdict::ByConstruction)]);
        let text = serde_json::to_string(&serde_json::to_value(&r).unwrap()).unwrap();
        assert_eq!(
            text,
            "{\"checks\":[{\"article\":\"a\",\"claim\":\"c\",\"difference\":\"-\",\"model\":\"m\",\
             \"reason\":\"r\",\"section\":\"§0\",\"verdict\":\"by construction\"}],\
             \"summary\":{\"agrees\":0,\"by construction\":1,\"differs\":0,\"no claim\":0}}"
        );
    }
}
