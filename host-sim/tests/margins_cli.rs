//! `mmuav-sim margins` end to end on a short Scenario 2 (8 s) with a coarse grid: the JSON has the
//! documented shape, a variant that does not fly unperturbed is reported (not a panic), the breaks
//! find an edge inside the grid, and bad arguments get a clear error.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_mmuav-sim");

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mmuav-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Scenario 2 cut to 8 s (its first fault at 5 s, the mass change at 5 s).
fn short_scenario(dir: &Path) -> PathBuf {
    short_file(dir, "scenario2.toml")
}

/// The shipped scenario `name` cut to 8 s.
fn short_file(dir: &Path, name: &str) -> PathBuf {
    let src = format!("{}/../scenarios/{name}", env!("CARGO_MANIFEST_DIR"));
    let text = std::fs::read_to_string(src).unwrap();
    let line = text
        .lines()
        .find(|l| l.starts_with("duration_s"))
        .expect("duration_s line");
    let p = dir.join("short.toml");
    std::fs::write(&p, text.replace(line, "duration_s = 8.0")).unwrap();
    p
}

fn margins(args: &[&str]) -> Output {
    Command::new(BIN)
        .arg("margins")
        .args(args)
        .env_remove("RAYON_NUM_THREADS")
        .output()
        .unwrap()
}

#[test]
fn margins_json_plot_and_an_unflyable_variant_reported() {
    let d = scratch("margins");
    let sc = short_scenario(&d);
    let out = d.join("out");
    let o = margins(&[
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--controllers",
        "csmc-dob,csmc-paper",
        "--max-delay-ms",
        "20",
        "--gain-steps-per-octave",
        "2",
        "--gain-steps",
        "4",
        "--jobs",
        "2",
    ]);
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("margins.json")).unwrap()).unwrap();
    // csmc-paper (Table 4's gains) loses altitude after 5 s and diverges at 5.8 s on
    // Scenario 2: reported with its reason, no margins
    assert!(j["unperturbed_fails"]["csmc-paper"]
        .as_str()
        .is_some_and(|w| w.contains(" s")));
    assert_eq!(j["runs"]["csmc-paper"], 1);
    assert!(j["variants"].get("csmc-paper").is_none());
    let v = &j["variants"]["csmc-dob"];
    let groups = ["roll-pitch", "yaw", "altitude", "horizontal", "arm"];
    for g in groups {
        let d = v["delay_margin_s"][g].as_f64().unwrap();
        assert!((0.0..=0.020 + 1e-12).contains(&d), "{g}: {d}");
        let r = v["gain_range"][g].as_array().unwrap();
        let (lo, hi) = (r[0].as_f64().unwrap(), r[1].as_f64().unwrap());
        assert!(
            (0.25..=1.0).contains(&lo) && (1.0..=4.0).contains(&hi),
            "{g}: {r:?}"
        );
    }
    // the breaks act: some delay and some gain on the 8 s run are beyond a margin inside the grid
    let first = j["first_failure"].as_object().unwrap();
    assert!(first.keys().any(|k| k.ends_with("/delay")), "{first:?}");
    assert!(first.keys().any(|k| k.contains("/gain_")), "{first:?}");
    assert_eq!(j["method"]["grid"]["max_delay_periods"], 20);
    assert_eq!(j["method"]["tracks"]["position"]["z_m"], 0.3);
    for f in ["margins.png", "margins.svg"] {
        assert!(std::fs::metadata(out.join(f)).unwrap().len() > 1000, "{f}");
    }
    // a finished result is not overwritten
    let again = margins(&[sc.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    assert!(!again.status.success());
    assert!(String::from_utf8_lossy(&again.stderr).contains("margins.json already"));
    let _ = std::fs::remove_dir_all(&d);
}

/// `--sensor-seeds`: each seed's margins in `per_seed`, and in `variants` the worst over them
/// (the smallest delay margin, the narrowest gain range), on the real sensors of scenario2-mocap.
#[test]
fn several_sensor_seeds_give_the_worst_margin_over_them() {
    let d = scratch("margins-seeds");
    let sc = short_file(&d, "scenario2-mocap.toml");
    let out = d.join("out");
    let o = margins(&[
        sc.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
        "--controllers",
        "csmc-dob",
        "--max-delay-ms",
        "12",
        "--gain-steps-per-octave",
        "2",
        "--gain-steps",
        "4",
        "--sensor-seeds",
        "1,2,3",
        "--jobs",
        "2",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let j: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("margins.json")).unwrap()).unwrap();
    assert_eq!(j["seeds"], serde_json::json!([1, 2, 3]));
    let worst = &j["variants"]["csmc-dob"];
    let per: Vec<&serde_json::Value> = ["1", "2", "3"]
        .iter()
        .map(|k| &j["per_seed"][k]["csmc-dob"])
        .collect();
    for g in ["roll-pitch", "yaw", "altitude", "horizontal", "arm"] {
        let f = |v: &serde_json::Value, i: Option<usize>| match i {
            None => v["delay_margin_s"][g].as_f64().unwrap(),
            Some(i) => v["gain_range"][g][i].as_f64().unwrap(),
        };
        let min = |i| per.iter().map(|v| f(v, i)).fold(f64::INFINITY, f64::min);
        let max = |i| {
            per.iter()
                .map(|v| f(v, i))
                .fold(f64::NEG_INFINITY, f64::max)
        };
        assert_eq!(f(worst, None), min(None), "{g} delay");
        assert_eq!(f(worst, Some(0)), max(Some(0)), "{g} gain low");
        assert_eq!(f(worst, Some(1)), min(Some(1)), "{g} gain high");
    }
    // the seeds reach the sensors: on this grid seed 3's margins are not seed 1's
    assert!(per.iter().any(|v| *v != per[0]), "{per:?}");
    // three seeds' runs, each at least the unperturbed one and the searches
    assert!(j["runs"]["csmc-dob"].as_u64().unwrap() >= 3 * 16);
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn bad_arguments_are_named() {
    let d = scratch("margins-bad");
    let sc = short_scenario(&d);
    let out = d.join("out");
    let (s, o) = (sc.to_str().unwrap(), out.to_str().unwrap());
    for (args, want) in [
        (
            vec![s, "--out", o, "--controllers", "pid"],
            "unknown controller `pid`",
        ),
        (vec![s, "--out", o, "--max-delay-ms=-1"], "--max-delay-ms"),
        (
            vec![s, "--out", o, "--max-delay-ms", "NaN"],
            "--max-delay-ms",
        ),
        (
            vec![s, "--out", o, "--gain-steps-per-octave", "0"],
            "per octave",
        ),
        (
            vec!["/nonexistent/s.toml", "--out", o],
            "/nonexistent/s.toml",
        ),
        (
            vec![s, "--out", o, "--sensor-seeds", "1,x"],
            "--sensor-seeds",
        ),
    ] {
        let r = margins(&args);
        let err = String::from_utf8_lossy(&r.stderr);
        assert!(!r.status.success(), "{args:?}");
        assert!(err.contains(want), "{args:?}: {err}");
        assert!(!err.contains("panicked"), "{args:?}: {err}");
    }
    let _ = std::fs::remove_dir_all(&d);
}
