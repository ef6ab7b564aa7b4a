//! The campaign's cluster path end to end, with the real binary: a small campaign run as one
//! process and as 4 shards in 4 separate processes (one shard by `--shard`, one by Slurm's
//! array variables, one by a Kubernetes completion index, one by `--shard` again), merged; the
//! merge must equal the single-process run byte for byte (runs.csv and summary.json). `merge`
//! must refuse a missing and a duplicate shard, `--seed` must repeat one run exactly, and a
//! finished output directory must not be overwritten.

use mmuav_core::controller::Variant;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output};

const BIN: &str = env!("CARGO_BIN_EXE_mmuav-sim");

const SHARD_ENV: [&str; 6] = [
    "SLURM_ARRAY_TASK_ID",
    "SLURM_ARRAY_TASK_COUNT",
    "SLURM_ARRAY_TASK_MIN",
    "JOB_COMPLETION_INDEX",
    "MMUAV_SHARDS",
    "RAYON_NUM_THREADS",
];

fn cmd(args: &[&str]) -> Command {
    let mut c = Command::new(BIN);
    c.args(args);
    for k in SHARD_ENV {
        c.env_remove(k);
    }
    c
}

fn ok(out: Output, what: &str) -> String {
    let so = String::from_utf8_lossy(&out.stdout).into_owned();
    assert!(
        out.status.success(),
        "{what} failed: {}\n{so}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
    so
}

fn fail(out: Output, what: &str) -> String {
    assert!(!out.status.success(), "{what} should have failed");
    String::from_utf8_lossy(&out.stderr).into_owned()
}

fn wait(c: Child, what: &str) -> String {
    ok(c.wait_with_output().unwrap(), what)
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mmuav-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A small campaign with every kind of draw, 1.5 s per run.
fn campaign_file(dir: &Path) -> PathBuf {
    let base = Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/scenario2.toml");
    let text = format!(
        r#"
name = "shard-test"
base = "{}"
seed = 7
runs = 10
duration_s = 1.5

[actuator]
count = [1, 3]
onset_s = [0.2, 1.2]
menu = [
  {{ kind = "loss_of_effectiveness", channels = ["U1", "U2", "U3", "U4"], magnitude = [0.5, 1.0], weight = 2.0 }},
  {{ kind = "bias", channels = ["U4"], magnitude = [-5.0, 5.0] }},
  {{ kind = "drift", channels = ["tau1", "tau2"], magnitude = [-0.01, 0.01] }},
  {{ kind = "loss_of_accuracy", channels = ["U1"], magnitude = [-0.3, 0.3] }},
]

[rotor]
count = [0, 1]
onset_s = [0.5, 1.0]
menu = [{{ kind = "off" }}, {{ kind = "stuck" }}, {{ kind = "scale", value = [0.3, 0.9] }}]

[mass]
onset_s = [0.3, 1.0]
factors = {{ m = [0.8, 1.9], m2 = [0.8, 1.7] }}

[disturbance]
scale = [0.0, 1.5]
start_s = [0.0, 1.0]

[noise]
scale = [0.5, 1.0]
position = 0.001

[initial]
position = [[-0.5, 0.5], [-0.5, 0.5], [0.0, 0.0]]
attitude = [[0.0, 0.0], [0.0, 0.0], [-0.5, 0.5]]
"#,
        base.display()
    );
    let p = dir.join("small.toml");
    std::fs::write(&p, text).unwrap();
    p
}

fn read(p: &Path) -> String {
    std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

#[test]
fn four_shard_processes_merge_to_the_single_process_run() {
    let d = scratch("campaign-shards");
    let file = campaign_file(&d);
    let f = file.to_str().unwrap();
    let single = d.join("single");
    let shards = d.join("shards");
    let s = shards.to_str().unwrap();

    // the 4 shards at once, as a scheduler would start them
    let c0 = cmd(&["campaign", f, "--out", s, "--shard", "0/4", "--jobs", "1"])
        .spawn()
        .unwrap();
    let c1 = cmd(&["campaign", f, "--out", s, "--shard", "1/4", "--jobs", "1"])
        .spawn()
        .unwrap();
    let c2 = cmd(&["campaign", f, "--out", s, "--jobs", "1"])
        .env("SLURM_ARRAY_TASK_ID", "3")
        .env("SLURM_ARRAY_TASK_MIN", "1")
        .env("SLURM_ARRAY_TASK_COUNT", "4")
        .spawn()
        .unwrap();
    let c3 = cmd(&["campaign", f, "--out", s, "--jobs", "1"])
        .env("JOB_COMPLETION_INDEX", "3")
        .env("MMUAV_SHARDS", "4")
        .spawn()
        .unwrap();
    wait(c0, "shard 0");
    wait(c1, "shard 1");
    wait(c2, "shard 2 (Slurm)");
    wait(c3, "shard 3 (Kubernetes)");
    ok(
        cmd(&[
            "campaign",
            f,
            "--out",
            single.to_str().unwrap(),
            "--no-plots",
        ])
        .output()
        .unwrap(),
        "single process",
    );
    let mut names: Vec<String> = std::fs::read_dir(&shards)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        (0..4)
            .map(|i| format!("shard-{i:05}-of-00004"))
            .collect::<Vec<_>>(),
        "no temporary directory left behind"
    );

    let merged = d.join("merged");
    let so = ok(
        cmd(&["merge", s, "--out", merged.to_str().unwrap()])
            .output()
            .unwrap(),
        "merge",
    );
    assert!(so.contains("merged 4 shards"), "{so}");
    let runs = read(&single.join("runs.csv"));
    let n = Variant::ALL.len();
    assert_eq!(
        runs.lines().count(),
        1 + 10 * n,
        "10 runs x {n} controllers"
    );
    assert_eq!(read(&merged.join("runs.csv")), runs);
    assert_eq!(
        read(&merged.join("summary.json")),
        read(&single.join("summary.json"))
    );
    assert!(merged.join("plots/distributions.png").is_file());
    assert!(merged.join("plots/failure-loe.png").is_file());
    let summary: serde_json::Value =
        serde_json::from_str(&read(&merged.join("summary.json"))).unwrap();
    assert_eq!(summary["campaign"], "shard-test");
    for v in Variant::ALL {
        assert_eq!(summary["controllers"][v.name()]["runs"], 10, "{v}");
    }

    // a missing shard and a duplicate shard are refused
    let partial = d.join("partial");
    std::fs::create_dir_all(&partial).unwrap();
    for i in [0, 1, 3] {
        let n = format!("shard-{i:05}-of-00004");
        copy_dir(&shards.join(&n), &partial.join(&n));
    }
    let e = fail(
        cmd(&[
            "merge",
            partial.to_str().unwrap(),
            "--out",
            d.join("m2").to_str().unwrap(),
        ])
        .output()
        .unwrap(),
        "merge with a missing shard",
    );
    assert!(
        e.contains("missing") && e.contains("shard-00002-of-00004"),
        "{e}"
    );
    assert!(!d.join("m2").exists(), "nothing written on refusal");
    let e = fail(
        cmd(&[
            "merge",
            s,
            shards.join("shard-00001-of-00004").to_str().unwrap(),
            "--out",
            d.join("m3").to_str().unwrap(),
        ])
        .output()
        .unwrap(),
        "merge with a duplicate shard",
    );
    assert!(
        e.contains("duplicate") && e.contains("shard-00001-of-00004"),
        "{e}"
    );

    // a finished directory is not overwritten; a finished shard is not redone
    let e = fail(
        cmd(&["campaign", f, "--out", single.to_str().unwrap()])
            .output()
            .unwrap(),
        "campaign into a finished directory",
    );
    assert!(e.contains("not empty"), "{e}");
    let so = ok(
        cmd(&["campaign", f, "--out", s, "--shard", "2/4"])
            .output()
            .unwrap(),
        "finished shard again",
    );
    assert!(so.contains("already complete"), "{so}");

    // one run again from its seed alone: the same rows
    let row5: Vec<&str> = runs.lines().filter(|l| l.starts_with("5,")).collect();
    let seed = row5[0].split(',').nth(1).unwrap();
    let one = d.join("one");
    ok(
        cmd(&[
            "campaign",
            f,
            "--out",
            one.to_str().unwrap(),
            "--seed",
            seed,
        ])
        .output()
        .unwrap(),
        "--seed",
    );
    let again = read(&one.join("runs.csv"));
    assert_eq!(again.lines().skip(1).collect::<Vec<_>>(), row5);
    assert!(one.join(format!("scenario-seed-{seed}.toml")).is_file());
    let _ = std::fs::remove_dir_all(&d);
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        if e.path().is_dir() {
            copy_dir(&e.path(), &to.join(e.file_name()));
        } else {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
        }
    }
}
