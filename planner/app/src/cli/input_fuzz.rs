//! Property-based fuzzing of the command line's input paths: arbitrary flag values through the
//! flag → request conversion, arbitrary bytes through the patients CSV reader. The property is
//! the product's promise: never a panic; bad input is one line that counts as bad input (exit
//! code 2); whatever is accepted is within the documented limits.

use clap::{CommandFactory, Parser};
use proptest::prelude::*;
use rehabplan_fits::stream::Splitter;
use rehabplan_model::smoothness::CLINICAL_N_CAP_DEG;

use rehabplan_model::dynamics::DynamicModel;

use super::args::PlanArgs;
use super::exit_code_of;
use super::simulate::{analyse_checked, SimulateArgs, SimulationRequest};
use rehabplan_planner::batch::{parse_header, read_batch, split_error, Rejected};

#[derive(Debug, Parser)]
struct PlanFlags {
    #[command(flatten)]
    plan: PlanArgs,
}

#[derive(Debug, Parser)]
struct SimulateFlags {
    #[command(flatten)]
    simulate: SimulateArgs,
}

/// Every long flag of a command, as `--name` (so that a new flag is fuzzed too).
fn flags_of<T: CommandFactory>() -> Vec<String> {
    T::command()
        .get_arguments()
        .filter_map(|a| a.get_long())
        .map(|l| format!("--{l}"))
        .collect()
}

/// Values a user might type, plausible or not.
fn value() -> impl Strategy<Value = String> {
    prop_oneof![
        // plausible numbers for the flags' units, most of the time
        4 => (-50.0f64..1000.0).prop_map(|v| format!("{v:.3}")),
        4 => (0.0f64..12.0).prop_map(|v| format!("{v:.2}")),
        1 => Just("NaN".to_string()),
        1 => Just("inf".to_string()),
        1 => Just("-inf".to_string()),
        1 => Just("1e308".to_string()),
        1 => Just("-1e308".to_string()),
        1 => Just("0".to_string()),
        1 => Just("".to_string()),
        1 => Just("hip".to_string()),
        1 => Just("cw".to_string()),
        1 => Just("foot_acc_dps2=100".to_string()),
        1 => Just("foot_acc_dps2=-1".to_string()),
        1 => Just("nonsense=1".to_string()),
        1 => "\\PC{0,12}",
    ]
}

fn one_line_bad_input(e: anyhow::Error) -> Result<(), TestCaseError> {
    let msg = super::one_line(&e);
    prop_assert!(!msg.trim().is_empty());
    prop_assert!(!msg.contains('\n'), "{msg}");
    prop_assert_eq!(exit_code_of(&e), 2, "not bad input: {}", msg);
    Ok(())
}

/// `rehabplan` ARGS for `flags` with `values`.
fn argv(flags: &[(usize, String)], names: &[String]) -> Vec<String> {
    let mut v = vec!["rehabplan".to_string()];
    for (i, value) in flags {
        v.push(format!("{}={value}", names[*i % names.len()]));
    }
    v
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, ..ProptestConfig::default() })]

    #[test]
    fn plan_flags_become_a_valid_request_or_one_line_of_bad_input(
        flags in prop::collection::vec((0usize..64, value()), 0..6),
    ) {
        let Ok(parsed) = PlanFlags::try_parse_from(argv(&flags, &flags_of::<PlanFlags>())) else {
            // clap's own refusals are rendered to one line by `cli::parse` (tested end to end)
            return Ok(());
        };
        let request = parsed
            .plan
            .fields()
            .map_err(anyhow::Error::from)
            .and_then(|f| f.request(rehabplan_fits::ErrorModel::embedded()).map_err(anyhow::Error::from));
        match request {
            Err(e) => one_line_bad_input(e)?,
            Ok(req) => {
                let p = &req.params;
                prop_assert!(p.n_max <= CLINICAL_N_CAP_DEG && p.n_min <= p.n_max);
                prop_assert!(p.distance_mm.0 < p.distance_mm.1);
                prop_assert!(req.subject.height_m.is_finite() && req.subject.weight_kg.is_finite());
                // and the planner takes it: a status, never a panic
                let plan = rehabplan_planner::plan(&req);
                if let Ok(plan) = plan {
                    let [n, d] = plan.evaluation.x;
                    prop_assert!(n <= CLINICAL_N_CAP_DEG + 1e-12 && n.is_finite() && d.is_finite());
                }
            }
        }
    }

    #[test]
    fn near_valid_patients_get_a_status_and_never_a_plan_past_the_cap(
        height in 120.0f64..220.0,
        weight in 35.0f64..150.0,
        n_max in 0.5f64..7.5,
        travel in (300.0f64..700.0, 50.0f64..500.0),
        focus in prop_oneof![Just("hip"), Just("knee"), Just("balanced")],
    ) {
        let argv = [
            "rehabplan".to_string(),
            format!("--height-cm={height}"),
            format!("--weight-kg={weight}"),
            format!("--n-max={n_max}"),
            format!("--distance-min-mm={}", travel.0),
            format!("--distance-max-mm={}", travel.0 + travel.1),
            format!("--focus={focus}"),
        ];
        let parsed = PlanFlags::try_parse_from(argv).unwrap();
        let request = parsed
            .plan
            .fields()
            .map_err(anyhow::Error::from)
            .and_then(|f| f.request(rehabplan_fits::ErrorModel::embedded()).map_err(anyhow::Error::from));
        match request {
            Err(e) => {
                // only the cap (n_max > 7) and the travel outside the device may refuse here
                prop_assert!(n_max > CLINICAL_N_CAP_DEG || travel.0 < 400.0 || travel.0 + travel.1 > 900.0, "{e}");
                one_line_bad_input(e)?;
            }
            Ok(req) => {
                let plan = rehabplan_planner::plan(&req).map_err(|e| TestCaseError::fail(e.to_string()))?;
                let [n, d] = plan.evaluation.x;
                prop_assert!(n <= n_max + 1e-9 && (travel.0..=travel.0 + travel.1 + 1e-9).contains(&d));
            }
        }
    }

    #[test]
    fn simulate_flags_become_a_valid_setup_or_one_line_of_bad_input(
        flags in prop::collection::vec((0usize..64, value()), 0..6),
    ) {
        let Ok(parsed) = SimulateFlags::try_parse_from(argv(&flags, &flags_of::<SimulateFlags>())) else {
            return Ok(());
        };
        // the command's own conversion and analysis
        let built = (|| -> anyhow::Result<()> {
            let req = SimulationRequest::from_args(&parsed.simulate)?;
            let model = DynamicModel::new(&req.subject, &req.device);
            analyse_checked(&model, &req.cycle, &req.device)?;
            Ok(())
        })();
        if let Err(e) = built {
            one_line_bad_input(e)?;
        }
    }

    #[test]
    fn the_patients_reader_takes_any_bytes(
        bytes in prop_oneof![
            prop::collection::vec(any::<u8>(), 0..400),
            mutated_patients(),
        ],
    ) {
        read_all(&bytes)?;
    }
}

/// A valid patients file with one byte changed, inserted or removed, or cut short.
fn mutated_patients() -> impl Strategy<Value = Vec<u8>> {
    let base: &[u8] = b"patient,height_cm,weight_kg,focus,crank_direction\r\nA,180,78,hip,ccw\n\"B, quoted\",170,65,,\n\nC,158,60,knee,cw\n";
    (0usize..base.len(), any::<u8>(), 0u8..4).prop_map(move |(at, byte, how)| {
        let mut v = base.to_vec();
        match how {
            0 => v[at] = byte,
            1 => v.insert(at, byte),
            2 => {
                v.remove(at);
            }
            _ => v.truncate(at),
        }
        v
    })
}

/// Runs the patients reader over `bytes` in small batches (so that pieces and carries are
/// exercised); checks every reason is one line naming a line of the file.
fn read_all(bytes: &[u8]) -> Result<(), TestCaseError> {
    let lines = bytes.iter().filter(|&&b| b == b'\n').count() as u64 + 1;
    let mut split = Splitter::new(bytes, 16, 8);
    let header = match split.header() {
        Ok(Some((h, _))) => match parse_header(&h, "fuzz.csv") {
            Ok(h) => h,
            Err(e) => return one_line_bad_input(e.into()),
        },
        Ok(None) => return Ok(()),
        Err(e) => return one_line_bad_input(split_error("fuzz.csv", e).into()),
    };
    loop {
        let batch = match split.next_batch() {
            Ok(Some(b)) => b,
            Ok(None) => return Ok(()),
            Err(e) => return one_line_bad_input(split_error("fuzz.csv", e).into()),
        };
        let (rows, bad) = match read_batch(&batch, &header) {
            Ok(read) => read,
            Err(quote) => {
                prop_assert!((2..=lines).contains(&quote.line), "{quote:?} of {lines}");
                return one_line_bad_input(quote.in_file("fuzz.csv").into());
            }
        };
        for Rejected { line, reason, .. } in &bad {
            prop_assert!(
                (2..=lines).contains(line),
                "line {line} of {lines}: {reason}"
            );
            prop_assert!(
                !reason.contains('\n') && reason.starts_with(&format!("line {line}")),
                "{reason}"
            );
        }
        for row in &rows {
            prop_assert!((2..=lines).contains(&row.line));
        }
        split.recycle(batch);
    }
}
