//! `simulate --svg`, `plan --svg` and `fit --svg`: each file is well-formed SVG and holds the
//! series it promises (told apart by their legend entries), and no existing file is replaced.

use std::path::Path;

use rehabplan_tests::{run, run_error, run_ok};

/// A `<text>`: its content, position and anchor.
struct Label {
    text: String,
    x: f64,
    y: f64,
    anchor: String,
}

/// The parsed file's texts, its `<line>`s (stroke, width, ends) and its element counts by name.
struct Figure {
    texts: Vec<String>,
    labels: Vec<Label>,
    lines: Vec<(String, String, [f64; 4])>,
    counts: std::collections::HashMap<String, usize>,
}

impl Figure {
    fn read(path: &Path) -> Figure {
        let text = std::fs::read_to_string(path).expect("the SVG file was written");
        let doc = roxmltree::Document::parse(&text)
            .unwrap_or_else(|e| panic!("{} is not well-formed XML: {e}", path.display()));
        let root = doc.root_element();
        assert_eq!(root.tag_name().name(), "svg");
        assert!(root.attribute("width").is_some() && root.attribute("height").is_some());
        let mut counts = std::collections::HashMap::new();
        let (mut texts, mut labels, mut lines) = (Vec::new(), Vec::new(), Vec::new());
        let num = |n: &roxmltree::Node, a: &str| {
            n.attribute(a)
                .and_then(|v| v.parse().ok())
                .unwrap_or(f64::NAN)
        };
        for node in doc.descendants().filter(|n| n.is_element()) {
            *counts
                .entry(node.tag_name().name().to_string())
                .or_insert(0) += 1;
            match node.tag_name().name() {
                "text" => {
                    let text = node.text().unwrap_or("").trim().to_string();
                    texts.push(text.clone());
                    labels.push(Label {
                        text,
                        x: num(&node, "x"),
                        y: num(&node, "y"),
                        anchor: node.attribute("text-anchor").unwrap_or("").to_string(),
                    });
                }
                "line" => lines.push((
                    node.attribute("stroke").unwrap_or("").to_string(),
                    node.attribute("stroke-width").unwrap_or("").to_string(),
                    ["x1", "y1", "x2", "y2"].map(|a| num(&node, a)),
                )),
                _ => {}
            }
        }
        Figure {
            texts,
            labels,
            lines,
            counts,
        }
    }

    /// How many texts equal `label` exactly.
    fn count(&self, label: &str) -> usize {
        self.texts.iter().filter(|t| *t == label).count()
    }

    fn has_prefix(&self, prefix: &str) -> bool {
        self.texts.iter().any(|t| t.starts_with(prefix))
    }

    /// The linear map pixel → value of an axis from its numeric tick labels: the x axis's are
    /// centred below it, the y axis's end left of it.
    fn axis(&self, anchor: &str) -> (f64, f64) {
        let ticks: Vec<(f64, f64)> = self
            .labels
            .iter()
            .filter(|l| l.anchor == anchor)
            .filter_map(|l| {
                let v: f64 = l.text.parse().ok()?;
                Some((if anchor == "middle" { l.x } else { l.y }, v))
            })
            .collect();
        assert!(ticks.len() >= 3, "too few {anchor} ticks: {ticks:?}");
        let (p0, v0) = ticks[0];
        let (p1, v1) = ticks[ticks.len() - 1];
        let slope = (v1 - v0) / (p1 - p0);
        // every tick on the same line: the axis is linear
        for (p, v) in &ticks {
            assert!(
                (v0 + slope * (p - p0) - v).abs() <= slope.abs() * 1.5,
                "tick {v} at {p}"
            );
        }
        (v0 - slope * p0, slope)
    }

    fn elements(&self, name: &str) -> usize {
        self.counts.get(name).copied().unwrap_or(0)
    }
}

#[test]
fn simulate_draws_angles_rates_accelerations_and_eight_poses() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("cycle.svg");
    run_ok(&[
        "simulate",
        "--n",
        "7",
        "--samples",
        "80",
        "--svg",
        path.to_str().unwrap(),
    ]);
    let fig = Figure::read(&path);
    for title in [
        "Joint angles",
        "Joint angular velocities",
        "Joint angular accelerations",
        "Linkage at 8 poses of the cycle",
    ] {
        assert_eq!(fig.count(title), 1, "{title}: {:?}", fig.texts);
    }
    // one legend entry per joint in each of the three time panels
    for joint in ["hip", "knee", "ankle"] {
        assert_eq!(fig.count(joint), 3, "{joint}");
    }
    // 80 steps: poses at samples 0, 10, …, 70 of a 5-s cycle
    let poses: Vec<&String> = fig.texts.iter().filter(|t| t.starts_with("t = ")).collect();
    assert_eq!(poses.len(), 8, "{poses:?}");
    assert_eq!(poses[0], "t = 0.00 s");
    assert_eq!(poses[7], "t = 4.38 s");
    assert_eq!(fig.count("pedal circle"), 1);
    assert_eq!(fig.count("t [s]"), 3);
    for axis in [
        "angle [deg]",
        "velocity [deg/s]",
        "acceleration [deg/s²]",
        "x from the hip [mm]",
        "y [mm]",
    ] {
        assert_eq!(fig.count(axis), 1, "{axis}");
    }
    // 9 joint lines, 8 linkage chains and the pedal circle, plus the legend's own samples
    assert!(fig.elements("polyline") >= 18, "{:?}", fig.counts);
}

#[test]
fn plan_draws_the_region_contours_limits_and_the_plan() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("plane.svg");
    // a short patient on a 120 mm crank (the advice for her on the default one)
    let out = run(&[
        "plan",
        "--height-cm",
        "158",
        "--weight-kg",
        "60",
        "--crank-mm",
        "120",
        "--json",
        "--svg",
        path.to_str().unwrap(),
    ]);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let plan: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let fig = Figure::read(&path);
    assert_eq!(fig.count("man-machine distance d [mm]"), 1);
    assert_eq!(fig.count("hip swing amplitude n [deg]"), 1);
    // the plan's cross sits where the axes put the plan: d across, n up
    let cross: Vec<&[f64; 4]> = fig
        .lines
        .iter()
        .filter(|(stroke, width, _)| stroke == "#000000" && width == "3")
        .map(|(_, _, l)| l)
        .collect();
    assert_eq!(cross.len(), 2, "{cross:?}");
    let centre = |i: usize| cross.iter().map(|l| l[i] + l[i + 2]).sum::<f64>() / 4.0;
    let ((d0, dd), (n0, dn)) = (fig.axis("middle"), fig.axis("end"));
    let (d, n) = (d0 + dd * centre(0), n0 + dn * centre(1));
    let (want_d, want_n) = (
        plan["distance_mm"].as_f64().unwrap(),
        plan["n"].as_f64().unwrap(),
    );
    assert!(
        (d - want_d).abs() <= 2.0 * dd.abs(),
        "cross at d = {d}, plan {want_d}"
    );
    assert!(
        (n - want_n).abs() <= 2.0 * dn.abs(),
        "cross at n = {n}, plan {want_n}"
    );
    assert_eq!(fig.count("feasible (darker: lower objective)"), 1);
    assert_eq!(fig.count("infeasible (a limit broken or the loop open)"), 1);
    assert_eq!(fig.count("objective contours"), 1);
    assert!(fig.has_prefix("plan (solved): n = "), "{:?}", fig.texts);
    assert!(fig.has_prefix("binding limit: "), "{:?}", fig.texts);
    // one cell per grid point (33 × 51), besides the frame and the legend
    assert!(fig.elements("rect") >= 33 * 51, "{:?}", fig.counts);
}

#[test]
fn fit_draws_six_panels_with_points_line_and_band() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("fit.svg");
    run_ok(&["fit", "--svg", path.to_str().unwrap()]);
    let fig = Figure::read(&path);
    for joint in ["hip", "knee"] {
        for feature in ["height", "weight", "BMI"] {
            assert_eq!(fig.count(&format!("{joint} error vs {feature}")), 1);
        }
    }
    assert_eq!(fig.count("subjects (6)"), 6);
    for axis in ["height [cm]", "weight [kg]", "BMI [kg/m²]"] {
        assert_eq!(fig.count(axis), 2, "{axis}");
    }
    for axis in ["hip error [%]", "knee error [%]"] {
        assert_eq!(fig.count(axis), 3, "{axis}");
    }
    assert_eq!(fig.count("95 % band of the line"), 6);
    assert_eq!(
        fig.texts.iter().filter(|t| t.starts_with("fit ")).count(),
        6
    );
    assert!(
        fig.has_prefix("fit -0.320 %/cm, R² = 0.78"),
        "{:?}",
        fig.texts
    );
    assert!(
        fig.elements("polygon") >= 6 && fig.elements("circle") >= 36,
        "{:?}",
        fig.counts
    );
}

#[test]
fn an_existing_svg_is_never_replaced_without_force() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("mine.svg");
    std::fs::write(&path, "not ours").unwrap();
    let p = path.to_str().unwrap();
    for args in [
        vec!["simulate", "--svg", p],
        vec![
            "plan",
            "--height-cm",
            "177.5",
            "--weight-kg",
            "75",
            "--svg",
            p,
        ],
        vec!["fit", "--svg", p],
    ] {
        let line = run_error(&args, 2);
        assert!(line.contains("svg") && line.contains("--force"), "{line}");
        assert_eq!(std::fs::read_to_string(&path).unwrap(), "not ours");
    }
    run_ok(&["simulate", "--svg", p, "--force"]);
    assert!(std::fs::read_to_string(&path).unwrap().starts_with("<svg"));
}

#[test]
fn svg_is_refused_with_a_sweep_and_beside_another_output_of_the_same_name() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.svg");
    let p = p.to_str().unwrap();
    let line = run_error(&["simulate", "--sweep-n", "4:8", "--svg", p], 2);
    assert!(
        line.contains("--svg is not allowed with --sweep-n"),
        "{line}"
    );
    let line = run_error(&["fit", "--out", p, "--svg", p], 2);
    assert!(line.contains("svg") && line.contains("--out"), "{line}");
    assert!(!Path::new(p).exists());
}
