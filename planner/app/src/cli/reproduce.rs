//! `rehabplan reproduce`: one report, the article next to the model, with the difference and
//! its reason in each row. The checks are `rehabplan_planner::reproduce`; this file renders them
//! (Markdown by default, `--json`).

use std::process::ExitCode;

use clap::Args;
use rehabplan_planner::reproduce::{reproduce, Claims, ReproduceReport, Verdict};

/// Flags of `rehabplan reproduce`.
#[derive(Debug, Args)]
pub struct ReproduceArgs {
    /// Print one JSON document instead of the Markdown report.
    #[arg(long)]
    json: bool,
}

/// Runs `reproduce` (exit 0: disagreements are findings, not failures).
pub fn run(a: &ReproduceArgs, out: &mut String) -> anyhow::Result<ExitCode> {
    let report = reproduce(&Claims::embedded())?;
    if a.json {
        // through a `Value`, whose maps sort their keys: the document's stable order
        let doc = serde_json::to_value(&report)?;
        say!(out, "{}", serde_json::to_string_pretty(&doc)?);
    } else {
        markdown(&report, out);
    }
    Ok(ExitCode::SUCCESS)
}

/// The report as Markdown: the counts, then one table per section of the article.
fn markdown(report: &ReproduceReport, out: &mut String) {
    let s = &report.summary;
    say!(out, "# The article next to the model");
    say!(out);
    say!(
        out,
        "Reference subject (Table I), the calibrated device, the embedded cohort and error model; \
         the article's numbers from `planner/data/article_claims.json` and the cohort CSV. \
         Of {} rows: {} agree, {} differ, {} hold by construction (the model's input, or a prior \
         taken from the article), {} show a number where the article claims nothing.",
        report.checks.len(),
        s.agrees,
        s.differs,
        s.by_construction,
        s.no_claim
    );
    let mut section = "";
    for c in &report.checks {
        if c.section != section {
            section = &c.section;
            say!(out);
            say!(out, "## {section}");
            say!(out);
            say!(
                out,
                "| claim | article | model | difference | verdict | reason |"
            );
            say!(out, "|---|---|---|---|---|---|");
        }
        let verdict = match c.verdict {
            Verdict::Differs => "**differs**",
            v => v.as_str(),
        };
        say!(
            out,
            "| {} | {} | {} | {} | {} | {} |",
            cell(&c.claim),
            cell(&c.article),
            cell(&c.model),
            cell(&c.difference),
            verdict,
            cell(&c.reason)
        );
    }
}

/// A table cell: pipes escaped, one line.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}
