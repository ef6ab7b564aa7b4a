//! Tests of the figures.

use super::*;
use std::fmt::Write as _;

/// A fresh directory under the system temp dir.
fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mmuav-plots-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes a synthetic `timeseries.csv` with the contract's header: a sine tracking task with a
/// first-order lag, chattering inputs for `csmc`, and observer estimates only when `observer`.
fn write_timeseries(path: &Path, rows: usize, observer: bool, chatter: f64, skip: &[&str]) {
    let header: Vec<&str> = KNOWN_COLUMNS
        .iter()
        .copied()
        .chain(std::iter::once("status"))
        .filter(|c| !skip.contains(c))
        .collect();
    let mut s = header.join(",");
    s.push('\n');
    let dt = 45.0 / rows as f64;
    for k in 0..rows {
        let t = k as f64 * dt;
        let w = std::f64::consts::PI / 20.0;
        let lag = (-t).exp();
        let row: Vec<String> = header
            .iter()
            .map(|c| {
                let v = match *c {
                    "t" => t,
                    "x_d" => 0.5 * (w * t).cos(),
                    "y_d" => 0.5 * (w * t).sin(),
                    "z_d" => 3.0 - 2.0 * (w * t).cos(),
                    "psi_d" => 0.5,
                    "x" => 0.5 * (w * t).cos() * (1.0 - lag),
                    "y" => 0.5 * (w * t).sin() + 0.02 * lag,
                    "z" => 3.0 - 2.0 * (w * t).cos() - lag,
                    "psi" => 0.5 * (1.0 - lag),
                    "q1_d" | "q1" => 0.2 * (t / 3.0).cos(),
                    "q2_d" | "q2" => 0.2 * (t / 3.0).sin(),
                    "u4" => 38.0 + chatter * (1000.0 * t).sin(),
                    c if c.starts_with('f') => 6.3 + chatter * (900.0 * t).sin(),
                    c if c.starts_with("s_") => lag * (3.0 * t).sin(),
                    c if c.starts_with("d_") => {
                        if t > 20.0 {
                            0.5 * (0.4 * t).cos() + 1.0
                        } else {
                            0.0
                        }
                    }
                    c if c.starts_with("dhat_") => {
                        if observer && t > 20.0 {
                            0.5 * (0.4 * t).cos() + 1.0 - (-(t - 20.0) * 5.0).exp()
                        } else {
                            0.0
                        }
                    }
                    "status" => 0.0,
                    // as a run on the true state writes them: no estimator
                    "est_status" => 0.0,
                    c if c.starts_with("est_") => f64::NAN,
                    _ => 0.01 * (t).sin(),
                };
                format!("{v}")
            })
            .collect();
        s.push_str(&row.join(","));
        s.push('\n');
    }
    std::fs::write(path, s).unwrap();
}

fn write_events(path: &Path) {
    let mut s = String::from("t,kind,target,magnitude,description\n");
    for (t, target) in [(5.0, "U1"), (10.0, "U2"), (15.0, "U3"), (20.0, "U4")] {
        writeln!(s, "{t},fault,{target},0.5,loss of effectiveness").unwrap();
    }
    s.push_str("5,mass_change,m,0.9,\n20,disturbance,all,,(103) on\n");
    std::fs::write(path, s).unwrap();
}

fn write_summary(dir: &Path, scenario: &str) {
    let c = |v: f64, diverged: bool| {
        serde_json::json!({
            "ise": {"x": v, "y": v * 0.9, "z": v * 0.1, "psi": v, "q1": v, "q2": v},
            "iae": {"x": 10.0 * v, "y": 9.0 * v, "z": v, "psi": v, "q1": v, "q2": v},
            "itae": {"x": 80.0 * v, "y": 70.0 * v, "z": null, "psi": v, "q1": v, "q2": v},
            "j1": 1e4, "j2": 2e4, "max_abs_error": {"x": v}, "diverged": diverged,
            "steps": 45000, "wall_s": 1.0
        })
    };
    let s = serde_json::json!({
        "scenario": scenario, "duration_s": 45.0,
        "controllers": {"csmc": c(1.2, false), "pt2fasmc": c(0.15, false)}
    });
    std::fs::write(dir.join("summary.json"), s.to_string()).unwrap();
}

/// A run dir with `csmc` (no observer, chattering) and `pt2fasmc`.
fn synthetic_run(name: &str, rows: usize) -> PathBuf {
    let dir = temp_dir(name);
    for (c, obs, chat) in [("csmc", false, 3.0), ("pt2fasmc", true, 0.2)] {
        std::fs::create_dir_all(dir.join(c)).unwrap();
        write_timeseries(&dir.join(c).join("timeseries.csv"), rows, obs, chat, &[]);
        write_events(&dir.join(c).join("events.csv"));
    }
    write_summary(&dir, "scenarios/scenario2.toml");
    dir
}

fn assert_images(files: &[PathBuf]) {
    for f in files {
        let bytes = std::fs::read(f).unwrap();
        assert!(
            bytes.len() > 1000,
            "{} is {} bytes",
            f.display(),
            bytes.len()
        );
        match f.extension().and_then(|e| e.to_str()) {
            Some("png") => assert_eq!(&bytes[..8], b"\x89PNG\r\n\x1a\n", "{}", f.display()),
            Some("svg") => {
                let s = String::from_utf8_lossy(&bytes);
                assert!(s.contains("<svg"), "{}", f.display());
                assert!(s.contains("<polyline") || s.contains("<rect"));
            }
            _ => panic!("unexpected output {}", f.display()),
        }
    }
}

#[test]
fn draws_every_figure_of_scenario_2_as_png_and_svg() {
    let dir = synthetic_run("all", 600);
    let files = draw_all(&dir).unwrap();
    let stems: Vec<String> = files
        .iter()
        .filter(|f| f.extension().is_some_and(|e| e == "png"))
        .map(|f| f.file_stem().unwrap().to_string_lossy().into_owned())
        .collect();
    let expected = [
        "fig16_position_yaw",
        "fig17_attitude_arm",
        "fig18_rotor_forces",
        "fig19_control_inputs",
        "fig20_arm_torques",
        "fig21_disturbances_1_4",
        "fig22_disturbances_5_7",
        "fig23_path_3d",
        "fig24_sliding_position_yaw",
        "fig25_sliding_attitude_arm",
        "fig26_criteria",
    ];
    for e in expected {
        assert!(stems.iter().any(|s| s == e), "{e} missing from {stems:?}");
    }
    assert_eq!(files.len(), 2 * expected.len());
    assert!(files.iter().all(|f| f.starts_with(dir.join(PLOT_DIR))));
    assert_images(&files);
    // The SVG carries the figure number and the legend names.
    let svg = std::fs::read_to_string(dir.join("plots/fig16_position_yaw.svg")).unwrap();
    assert!(svg.contains("Fig. 16."));
    assert!(svg.contains("pt2fasmc") && svg.contains("csmc") && svg.contains("reference"));
    assert!(svg.contains("t=20 s"), "event footer missing");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scenario_1_numbers_and_missing_summary() {
    let dir = synthetic_run("s1", 200);
    write_summary(&dir, "Scenario 1");
    let files = draw_all(&dir).unwrap();
    assert!(files
        .iter()
        .any(|f| f.ends_with("plots/fig06_position_yaw.png")));
    assert!(files
        .iter()
        .any(|f| f.ends_with("plots/fig15_sliding_attitude_arm.svg")));
    std::fs::remove_file(dir.join("summary.json")).unwrap();
    std::fs::remove_dir_all(dir.join(PLOT_DIR)).unwrap();
    let files = draw_all(&dir).unwrap();
    // Without a summary: no figure numbers, no bar chart, everything else.
    assert!(files.iter().any(|f| f.ends_with("plots/position_yaw.png")));
    assert!(!files
        .iter()
        .any(|f| f.to_string_lossy().contains("criteria")));
    assert_eq!(files.len(), 20);
    assert_images(&files);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn malformed_value_names_file_line_and_column() {
    let dir = synthetic_run("bad", 50);
    let path = dir.join("pt2fasmc/timeseries.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let mut lines: Vec<String> = text.lines().map(String::from).collect();
    let zi = KNOWN_COLUMNS.iter().position(|c| *c == "z").unwrap();
    let mut fields: Vec<String> = lines[4].split(',').map(String::from).collect();
    fields[zi] = "1.2.3".into();
    lines[4] = fields.join(",");
    std::fs::write(&path, lines.join("\n")).unwrap();
    let err = draw_all(&dir).unwrap_err();
    let msg = err.to_string();
    assert!(
        matches!(&err, PlotError::Field { line: 5, column, .. } if column == "z"),
        "{msg}"
    );
    assert!(
        msg.contains("pt2fasmc/timeseries.csv") && msg.contains("`z`"),
        "{msg}"
    );
    assert!(msg.contains("1.2.3"), "{msg}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn structural_errors_are_reported_not_panics() {
    let dir = synthetic_run("struct", 30);
    let ts = dir.join("csmc/timeseries.csv");
    // A short record.
    let mut text = std::fs::read_to_string(&ts).unwrap();
    text.push_str("1,2,3\n");
    std::fs::write(&ts, &text).unwrap();
    let msg = draw_all(&dir).unwrap_err().to_string();
    assert!(
        msg.contains("csmc/timeseries.csv") && msg.contains("line 32"),
        "{msg}"
    );
    // A missing required column.
    write_timeseries(&ts, 30, false, 1.0, &["theta"]);
    let err = draw_all(&dir).unwrap_err();
    assert!(
        matches!(&err, PlotError::MissingColumn { column, .. } if column == "theta"),
        "{err}"
    );
    // Header only.
    std::fs::write(&ts, "t,x,y,z,phi,theta,psi\n").unwrap();
    let msg = draw_all(&dir).unwrap_err().to_string();
    assert!(msg.contains("no data rows"), "{msg}");
    write_timeseries(&ts, 30, false, 1.0, &[]);
    // A broken events.csv.
    std::fs::write(dir.join("csmc/events.csv"), "t,kind\nsoon,fault\n").unwrap();
    let err = draw_all(&dir).unwrap_err();
    assert!(
        matches!(&err, PlotError::Field { column, line: 2, .. } if column == "t"),
        "{err}"
    );
    write_events(&dir.join("csmc/events.csv"));
    // A summary.json of another schema.
    std::fs::write(
        dir.join("summary.json"),
        r#"{"scenario": "s", "controllers": 3}"#,
    )
    .unwrap();
    let msg = draw_all(&dir).unwrap_err().to_string();
    assert!(
        msg.contains("summary.json") && msg.contains("schema"),
        "{msg}"
    );
    // No run at all.
    let empty = temp_dir("empty");
    assert!(matches!(draw_all(&empty), Err(PlotError::NoRuns { .. })));
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&empty);
}

#[test]
fn missing_optional_columns_skip_curves_and_figures() {
    let dir = temp_dir("optional");
    std::fs::create_dir_all(dir.join("csmc")).unwrap();
    let skip: Vec<&str> = KNOWN_COLUMNS
        .iter()
        .copied()
        .filter(|c| c.starts_with("dhat_") || c.starts_with("d_") || c.starts_with('f'))
        .collect();
    write_timeseries(&dir.join("csmc/timeseries.csv"), 100, false, 1.0, &skip);
    let files = draw_all(&dir).unwrap();
    let names: Vec<String> = files
        .iter()
        .map(|f| f.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert!(
        !names.iter().any(|n| n.contains("disturbances")),
        "{names:?}"
    );
    assert!(
        !names.iter().any(|n| n.contains("rotor_forces")),
        "{names:?}"
    );
    assert!(names.iter().any(|n| n == "attitude_arm.png"), "{names:?}");
    assert!(names.iter().any(|n| n == "path_3d.svg"), "{names:?}");
    assert_images(&files);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn non_finite_samples_do_not_break_drawing() {
    let dir = synthetic_run("nan", 100);
    let path = dir.join("csmc/timeseries.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let xi = KNOWN_COLUMNS.iter().position(|c| *c == "x").unwrap();
    let lines: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i > 90 {
                let mut f: Vec<&str> = l.split(',').collect();
                f[xi] = "NaN";
                f.join(",")
            } else {
                l.to_string()
            }
        })
        .collect();
    std::fs::write(&path, lines.join("\n")).unwrap();
    let files = draw_all(&dir).unwrap();
    assert_images(&files);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn huge_values_of_a_diverging_run_are_drawn_at_the_edge() {
    let dir = synthetic_run("huge", 100);
    let path = dir.join("csmc/timeseries.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    let cols = ["x", "u4", "s_x"].map(|c| KNOWN_COLUMNS.iter().position(|k| *k == c).unwrap());
    let lines: Vec<String> = text
        .lines()
        .enumerate()
        .map(|(i, l)| {
            let mut f: Vec<String> = l.split(',').map(String::from).collect();
            if i > 80 {
                for c in cols {
                    f[c] = if i % 2 == 0 { "1e308" } else { "-inf" }.into();
                }
            }
            f.join(",")
        })
        .collect();
    std::fs::write(&path, lines.join("\n")).unwrap();
    let summary = std::fs::read_to_string(dir.join("summary.json")).unwrap();
    let summary = summary.replacen("\"x\":1.2", "\"x\":1e308", 1);
    assert!(summary.contains("1e308"));
    std::fs::write(dir.join("summary.json"), summary).unwrap();
    let files = draw_all(&dir).unwrap();
    assert_images(&files);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn decimation_bounds_points_and_keeps_extremes() {
    let n = 450_000;
    let t: Vec<f64> = (0..n).map(|k| k as f64 * 1e-4).collect();
    let mut y: Vec<f64> = t.iter().map(|t| (1000.0 * t).sin()).collect();
    y[123_457] = 7.5;
    y[300_001] = -9.0;
    let d = decimate(&t, &y, MAX_DRAWN_POINTS);
    assert!(d.len() <= MAX_DRAWN_POINTS + 2, "{}", d.len());
    let max = d.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max);
    let min = d.iter().map(|p| p.1).fold(f64::INFINITY, f64::min);
    assert_eq!(max, 7.5);
    assert_eq!(min, -9.0);
    assert!(d.windows(2).all(|w| w[0].0 <= w[1].0), "time order lost");
    // The chattering envelope survives: most buckets reach close to +-1.
    assert!(d.iter().filter(|p| p.1 > 0.99).count() > 1000);
    // Short series are passed through; a NaN becomes a gap.
    let d = decimate(&[0.0, 1.0, 2.0], &[1.0, f64::NAN, 3.0], 10);
    assert_eq!(d.len(), 3);
    assert_eq!(segments(&d, |p| p.1.is_finite()).len(), 2);
}

#[test]
fn known_columns_are_the_writers_header() {
    let written = crate::output::TIMESERIES_HEADER;
    assert_eq!(written.last(), Some(&"status"));
    assert_eq!(KNOWN_COLUMNS, &written[..written.len() - 1]);
    assert_eq!(
        crate::output::EVENTS_HEADER,
        ["t", "kind", "target", "magnitude", "description"]
    );
}

#[test]
fn draws_a_real_short_compare_run() {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/scenario2.toml");
    let mut sc = crate::scenario::Scenario::load(&path).unwrap();
    sc.duration_s = 1.5;
    let dir = temp_dir("real");
    let variants = [
        mmuav_core::controller::Variant::Csmc,
        mmuav_core::controller::Variant::Pt2fasmc,
    ];
    crate::runner::compare(
        &sc,
        &variants,
        Some(&dir),
        crate::runner::RunOptions { progress: false },
    )
    .unwrap();
    let files = draw_all(&dir).unwrap();
    // 11 figures of the paper and the chattering chart, PNG and SVG each
    assert_eq!(files.len(), 24, "{files:?}");
    assert!(files
        .iter()
        .any(|f| f.ends_with("plots/fig16_position_yaw.png")));
    assert!(files.iter().any(|f| f.ends_with("plots/chattering.png")));
    assert_images(&files);
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn scenario_names_map_to_paper_figures() {
    assert_eq!(scenario_number("scenarios/scenario2.toml"), Some(2));
    assert_eq!(scenario_number("Scenario 1"), Some(1));
    assert_eq!(scenario_number("scenario_2"), Some(2));
    assert_eq!(scenario_number("hover"), None);
}

/// `mmuav-sim run` on the estimator in the loop: the truth-against-estimate figure is drawn, its
/// errors are summary.json's (the same definitions: RMS of the derived columns after 1 s equal
/// the "estimation" block within 1 %, the timeseries being every 10th step), and a run on the
/// true state draws nothing.
#[test]
fn estimation_figure_with_the_estimator_in_the_loop_only() {
    use crate::runner::{run_controller, RunOptions};
    use crate::scenario::Scenario;
    use mmuav_core::controller::Variant;
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios");
    let mut sc = Scenario::load(root.join("scenario2-mocap.toml")).unwrap();
    sc.duration_s = 6.0;
    sc.actuators.ideal = true; // csmc-dob flies these sensors on ideal actuators
    sc.actuators.delay_s = None;
    sc.actuators.rotor_tau_up_s = None;
    sc.actuators.rotor_tau_down_s = None;
    sc.actuators.arm_tau_s = None;
    sc.actuators.delay_uncertainty_s = None; // the ideal actuators state no delay budget
    let dir = temp_dir("estimation");
    let opts = RunOptions { progress: false };
    let s = run_controller(&sc, Variant::CsmcDob, Some(&dir), opts).unwrap();
    output_summary(&dir, &sc, &s);
    let files = draw_estimation(&dir).unwrap();
    assert!(
        files.iter().any(|f| f.ends_with("plots/estimation.png")),
        "{files:?}"
    );
    let run = read_run("csmc-dob", &dir.join("csmc-dob/timeseries.csv")).unwrap();
    assert!(run.has_estimate());
    let est = s.estimation.expect("estimation block");
    let t = run.t();
    let rms = |c: &str| {
        let v: Vec<f64> = run
            .column(c)
            .unwrap()
            .iter()
            .zip(t)
            .filter(|(_, t)| **t >= 1.0)
            .map(|(v, _)| v * v)
            .collect();
        (v.iter().sum::<f64>() / v.len() as f64).sqrt()
    };
    for (c, want) in [
        ("err_tilt", est.rms.tilt),
        ("err_position", est.rms.position),
    ] {
        let got = rms(c);
        assert!(
            (got - want).abs() <= 0.01 * want,
            "{c}: {got} against {want}"
        );
    }
    // the paper's setting: no estimator, no figure
    let mut sc = Scenario::load(root.join("scenario2.toml")).unwrap();
    sc.duration_s = 1.0;
    let dir2 = temp_dir("estimation-none");
    let s = run_controller(&sc, Variant::CsmcDob, Some(&dir2), opts).unwrap();
    output_summary(&dir2, &sc, &s);
    assert!(draw_estimation(&dir2).unwrap().is_empty());
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&dir2);
}

fn output_summary(
    dir: &Path,
    sc: &crate::scenario::Scenario,
    s: &crate::metrics::ControllerSummary,
) {
    let mut summary = crate::metrics::Summary {
        scenario: sc.name.clone(),
        duration_s: sc.duration_s,
        controllers: Default::default(),
    };
    summary.controllers.insert("csmc-dob".into(), s.clone());
    crate::output::write_summary(&dir.join("summary.json"), &summary).unwrap();
}
