//! The `type-reduce` and `fis eval` subcommands, driven as a user would: JSON lines on stdin.

use mmuav_core::fuzzy::{Fis2x3, RuleBase, SortOrder, TypeReducer};
use serde_json::Value;
use std::io::Write;
use std::process::{Command, Stdio};

/// Runs `mmuav-sim args...` with `input` on stdin: (exit success, stdout lines, stderr).
fn run(args: &[&str], input: &str) -> (bool, Vec<Value>, String) {
    let mut child = Command::new(env!("CARGO_BIN_EXE_mmuav-sim"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn mmuav-sim");
    // A run that refuses its arguments exits without reading stdin: a broken pipe is fine.
    if let Err(e) = child.stdin.take().unwrap().write_all(input.as_bytes()) {
        assert_eq!(e.kind(), std::io::ErrorKind::BrokenPipe, "{e}");
    }
    let out = child.wait_with_output().unwrap();
    let lines = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).expect("every output line is JSON"))
        .collect();
    (
        out.status.success(),
        lines,
        String::from_utf8(out.stderr).unwrap(),
    )
}

fn f(v: &Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("{key} missing in {v}"))
}

#[test]
fn type_reduce_two_rules_by_hand_for_every_method() {
    let input = "{\"theta\":[1,0],\"f_lower\":[0.5,0.5],\"f_upper\":[1,1]}\n";
    for m in ["km", "ekm", "exact"] {
        let (ok, lines, _) = run(&["type-reduce", "--method", m, "--basis"], input);
        assert!(ok, "{m}");
        assert_eq!(lines.len(), 1);
        let l = &lines[0];
        assert!((f(l, "y_l") - 1.0 / 3.0).abs() < 1e-7, "{m}: {l}");
        assert!((f(l, "y_r") - 2.0 / 3.0).abs() < 1e-7, "{m}: {l}");
        assert_eq!((l["k_l"].as_u64(), l["k_r"].as_u64()), (Some(1), Some(1)));
        if m == "exact" {
            assert_eq!(l["iterations"].as_u64(), Some(0));
        } else {
            assert!(l["iterations"].as_u64().unwrap() >= 1);
        }
        // Basis in rule order: rule 1 (theta 0) takes the upper firing for y_l.
        let wl: Vec<f64> = l["w_l"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        assert!((wl[1] - 2.0 / 3.0).abs() < 1e-7 && (wl[0] - 1.0 / 3.0).abs() < 1e-7);
    }
}

#[test]
fn type_reduce_reports_bad_lines_and_keeps_going() {
    let input = "\
{\"theta\":[0,1],\"f_lower\":[0.5,0.5],\"f_upper\":[1,1]}
not json

{\"theta\":[0,1],\"f_lower\":[0.5],\"f_upper\":[1,1]}
{\"theta\":[0,1],\"f_lower\":[0,0],\"f_upper\":[0,0]}
{\"theta\":[0,1],\"f_lower\":[0.9,0],\"f_upper\":[0.5,1]}
{\"theta\":[0,1e39],\"f_lower\":[0,0],\"f_upper\":[1,1]}
{\"theta\":[],\"f_lower\":[],\"f_upper\":[]}
{\"theta\":[5],\"f_lower\":[0.1],\"f_upper\":[0.2]}
";
    let (ok, lines, stderr) = run(&["type-reduce", "--method", "km"], input);
    assert!(!ok, "error lines make the exit status 1");
    assert!(stderr.contains("6 of 8 lines had errors"), "{stderr}");
    assert_eq!(lines.len(), 8, "one output line per non-blank input line");
    let err = |i: usize| lines[i]["error"].as_str().unwrap_or_default().to_string();
    assert!((f(&lines[0], "y") - 0.5).abs() < 1e-7);
    assert!(err(1).starts_with("line 2: invalid JSON"), "{}", err(1));
    assert_eq!(lines[1]["line"].as_u64(), Some(2));
    assert!(err(2).starts_with("line 4: lengths differ"), "{}", err(2));
    assert!(err(3).starts_with("line 5: no rule fires"), "{}", err(3));
    assert!(err(4).starts_with("line 6: firing interval"), "{}", err(4));
    assert!(
        err(5).contains("line 7: theta[1]") && err(5).contains("f32 range"),
        "{}",
        err(5)
    );
    assert!(
        err(6).starts_with("line 8: theta has 0 entries"),
        "{}",
        err(6)
    );
    assert_eq!(f(&lines[7], "y"), 5.0);
}

#[test]
fn type_reduce_methods_agree_with_the_library() {
    // Deterministic pseudo-random systems, N = 1..=256, with zeros and ties.
    let mut s: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut next = move || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        (s >> 11) as f64 / (1u64 << 53) as f64
    };
    let mut input = String::new();
    let mut systems = Vec::new();
    for i in 0..200 {
        let n = if i == 0 {
            256
        } else {
            1 + (next() * 120.0) as usize
        };
        let theta: Vec<f32> = (0..n)
            .map(|_| ((next() * 20.0).floor() - 10.0) as f32 * 0.5)
            .collect();
        let up: Vec<f32> = (0..n)
            .map(|_| if next() < 0.2 { 0.0 } else { next() as f32 })
            .collect();
        let lo: Vec<f32> = up.iter().map(|&u| u * next() as f32).collect();
        input.push_str(
            &serde_json::json!({"theta": theta, "f_lower": lo, "f_upper": up}).to_string(),
        );
        input.push('\n');
        systems.push((theta, lo, up));
    }
    let mut outs = Vec::new();
    for m in TypeReducer::ALL {
        let (_, lines, _) = run(&["type-reduce", "--method", m.name()], &input);
        assert_eq!(lines.len(), systems.len());
        let mut order = mmuav_core::fuzzy::DynSortOrder::new();
        for (l, (t, lo, up)) in lines.iter().zip(&systems) {
            let mut wl = vec![0.0; t.len()];
            let mut wr = vec![0.0; t.len()];
            match m.reduce_slice(t, lo, up, &mut order, &mut wl, &mut wr) {
                Ok(r) => {
                    assert_eq!(f(l, "y_l") as f32, r.y_l);
                    assert_eq!(f(l, "y_r") as f32, r.y_r);
                    assert_eq!(l["k_l"].as_u64(), Some(r.k_l as u64));
                    assert_eq!(l["iterations"].as_u64(), Some(r.iterations as u64));
                }
                Err(e) => assert!(l["error"].as_str().unwrap().contains(&e.to_string())),
            }
        }
        outs.push(lines);
    }
    for i in 0..systems.len() {
        if outs[2][i].get("error").is_some() {
            continue;
        }
        let tmax = systems[i]
            .0
            .iter()
            .fold(0.0f64, |a, &t| a.max(t.abs() as f64));
        let bound = (6.0 * systems[i].0.len() as f64 + 3.0) * tmax / 16_777_216.0;
        for o in &outs[..2] {
            assert!((f(&o[i], "y_l") - f(&outs[2][i], "y_l")).abs() <= 2.0 * bound);
            assert!((f(&o[i], "y_r") - f(&outs[2][i], "y_r")).abs() <= 2.0 * bound);
        }
    }
}

#[test]
fn fis_eval_matches_the_library_rule_base() {
    let dir = std::env::temp_dir().join(format!("mmuav-cli-fuzzy-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let theta = [1.0f32, -2.0, 0.5, 3.0, 0.0, -1.0, 2.5, -0.5, 1.5];
    let sys = serde_json::json!({
        "inputs": [{"range": [-1.0, 1.0]}, {"range": [-3.0, 3.0]}],
        "mfs": 3, "lower_scale": 0.8, "theta": theta, "method": "ekm"
    });
    let path = dir.join("sys.json");
    std::fs::write(&path, sys.to_string()).unwrap();
    let rules = RuleBase::uniform([(-1.0, 1.0), (-3.0, 3.0)], 0.8).unwrap();
    let mut fis = Fis2x3::new(rules, theta, TypeReducer::EnhancedKarnikMendel).unwrap();
    // `fis eval` runs the method the file names (EKM) on the grid firing; the core's `Fis`
    // takes its proportional fast path on this rule base (lower = 0.8 upper). So the CLI is
    // held bit for bit to the core's firing reduced by EKM, and to `Fis::eval` within the fast
    // path's stated bound `(6N + 3) 2^-24 max|theta|` (core/src/fuzzy/mod.rs).
    let mut order = SortOrder::<9>::new();
    let fast_bound = (6.0 * 9.0 + 3.0) * 3.0 / 16_777_216.0;
    let points: Vec<[f32; 2]> = (0..40)
        .map(|i| [i as f32 * 0.07 - 1.4, 2.5 - i as f32 * 0.13])
        .collect();
    let mut input: String = points
        .iter()
        .map(|p| format!("{{\"x\":[{},{}]}}\n", p[0], p[1]))
        .collect();
    input.push_str("[0.1]\n[1e3,-1e3]\n");
    let (ok, lines, _) = run(&["fis", "eval", path.to_str().unwrap()], &input);
    assert!(!ok);
    assert_eq!(lines.len(), points.len() + 2);
    for (l, p) in lines.iter().zip(&points) {
        let firing = rules.firing_scaled(p).unwrap();
        let r = TypeReducer::EnhancedKarnikMendel
            .reduce(&theta, &firing, &mut order)
            .unwrap();
        assert_eq!(f(l, "y") as f32, r.y);
        assert_eq!(f(l, "y_l") as f32, r.y_l);
        assert_eq!(f(l, "y_r") as f32, r.y_r);
        let fast = fis.eval(p).unwrap();
        for (cli, core) in [("y_l", fast.y_l), ("y_r", fast.y_r), ("y", fast.y)] {
            let d = (f(l, cli) - core as f64).abs();
            assert!(
                d <= fast_bound,
                "{cli} at {p:?}: CLI vs Fis::eval differ by {d:e}"
            );
        }
        let w: Vec<f32> = l["w"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap() as f32)
            .collect();
        assert_eq!(w, r.w.to_vec());
    }
    assert!(lines[points.len()]["error"]
        .as_str()
        .unwrap()
        .contains("1 coordinates"));
    // Far from every centre: the scaled firing still answers (the closest rule: sets 2, 0).
    assert_eq!(f(&lines[points.len() + 1], "y"), 2.5);

    // A broken description is refused as a whole, naming the problem.
    std::fs::write(
        &path,
        r#"{"inputs":[{"means":[0,1],"stds":[1,0]}],"theta":[1,2]}"#,
    )
    .unwrap();
    let (ok, lines, stderr) = run(&["fis", "eval", path.to_str().unwrap()], "[0]\n");
    assert!(!ok && lines.is_empty());
    assert!(
        stderr.contains("input 0 set 1: invalid fuzzy set"),
        "{stderr}"
    );
    std::fs::write(
        &path,
        r#"{"inputs":[{"range":[0,1]}],"mfs":3,"theta":[1,2]}"#,
    )
    .unwrap();
    let (_, _, stderr) = run(&["fis", "eval", path.to_str().unwrap()], "[0]\n");
    assert!(
        stderr.contains("theta has 2 entries, the grid has 3^1 = 3 rules"),
        "{stderr}"
    );
    std::fs::remove_dir_all(&dir).ok();
}
