//! Build script of the firmware:
//! - puts memory.x where the linker finds it;
//! - computes the host's commands on the stored trajectory: replays data/trajectory.bin through
//!   a fresh `Controller` of every variant (default configuration), compiled for the build host
//!   from the same `mmuav-core` source, and writes `$OUT_DIR/host_commands.bin`, which the
//!   firmware includes and must reproduce. Expected commands therefore always belong to the core
//!   being built; only the inputs are stored in the repository;
//! - the same with the multi-rate option on (`FIS_DIV = MULTIRATE_DIV` for every variant):
//!   `$OUT_DIR/host_commands_multirate.bin`;
//! - the estimator's items (`src/estimator_load.rs`): the host's estimates on the sensor samples
//!   made from the trajectory -> `$OUT_DIR/host_estimates.bin`;
//! - the rotor-loss episodes of the stressed items (`workload::rotor_loss_episodes`): per
//!   variant, and for PT2FASMC with the multi-rate option, the decisions and the hash of every
//!   command -> `$OUT_DIR/host_decisions.bin`.
use std::{env, fs, path::PathBuf};

use mmuav_core::controller::Controller;
use mmuav_core::params::ControllerConfig;

#[allow(dead_code)]
#[path = "src/estimator_load.rs"]
mod estimator_load;
#[allow(dead_code)]
#[path = "src/trajectory.rs"]
mod trajectory;
#[allow(dead_code)]
#[path = "src/workload.rs"]
mod workload;

use trajectory::{
    command_words, header, word_bytes, Trajectory, COMMAND_WORDS, MAGIC_COMMANDS, MEASURED,
    MULTIRATE_DIV, VARIANTS,
};

fn main() {
    let out = PathBuf::from(env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x to OUT_DIR");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    println!("cargo:rerun-if-changed=data/trajectory.bin");
    println!("cargo:rerun-if-changed=src/trajectory.rs");
    println!("cargo:rerun-if-changed=src/estimator_load.rs");
    println!("cargo:rerun-if-changed=src/workload.rs");

    let bytes = fs::read("data/trajectory.bin").unwrap_or_else(|e| {
        panic!("data/trajectory.bin: {e} (see data/README.md to regenerate it)")
    });
    let t = Trajectory::parse(&bytes).unwrap_or_else(|e| {
        panic!("data/trajectory.bin: {e} (see data/README.md to regenerate it)")
    });
    let mut multirate = ControllerConfig::default();
    multirate
        .set_param("FIS_DIV", MULTIRATE_DIV)
        .expect("MULTIRATE_DIV is a valid FIS_DIV");
    for (cfg, file) in [
        (ControllerConfig::default(), "host_commands.bin"),
        (multirate, "host_commands_multirate.bin"),
    ] {
        host_table(&t, &cfg, &out.join(file));
    }
    estimates(&t, &out.join("host_estimates.bin"));
    decisions(&t, &out.join("host_decisions.bin"));
}

/// The host's rotor-loss episodes per run (`workload::DECISION_RECORD` bytes each, in
/// `workload::decision_run` order), written to `path`.
fn decisions(t: &Trajectory, path: &std::path::Path) {
    let mut table = Vec::new();
    for k in 0..workload::DECISION_RUNS {
        let (v, cfg, item) = workload::decision_run(k)
            .unwrap_or_else(|| panic!("rotor-loss run {k} has no configuration"));
        let d = workload::rotor_loss_episodes(&mut workload::Unmeasured, item, v, &cfg, t)
            .unwrap_or_else(|| panic!("rotor-loss episodes of {} ({})", v.name(), item.name()));
        table.extend_from_slice(&workload::decision_record(&d));
    }
    fs::write(path, table).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
}

/// The host's estimates on the estimator items' sensor streams, written to `path`.
fn estimates(t: &Trajectory, path: &std::path::Path) {
    use estimator_load as el;
    let mut est = el::estimator(t).expect("the default estimator configuration is valid");
    let mut words = Vec::new();
    let hash = el::replay(t, &mut est, |k, w| {
        if k % el::SUB == 0 {
            words.extend_from_slice(&word_bytes::<{ el::EST_WORDS }, { el::EST_WORDS * 4 }>(w));
        }
    });
    let mut est = el::estimator_stressed(t).expect("the default estimator configuration is valid");
    let hash_stressed = el::replay_stressed(t, &mut est);
    let n = (words.len() / (el::EST_WORDS * 4)) as u32;
    let mut table = el::table_header(n, hash, hash_stressed).to_vec();
    table.extend_from_slice(&words);
    fs::write(path, table).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
}

/// The host's commands of every variant under `cfg` on the trajectory, written to `path`.
fn host_table(t: &Trajectory, cfg: &ControllerConfig, path: &std::path::Path) {
    let mut ctrls: Vec<Controller> = MEASURED
        .iter()
        .map(|v| {
            Controller::new(*v, cfg)
                .unwrap_or_else(|e| panic!("default configuration of {}: {e}", v.name()))
        })
        .collect();
    assert_eq!(
        ctrls.len(),
        VARIANTS,
        "the tables store {VARIANTS} variants"
    );
    let mut table = header(&MAGIC_COMMANDS, t.len() as u32, VARIANTS as u32).to_vec();
    for i in 0..t.len() {
        let s = t.step(i).expect("step within the checked length");
        for c in ctrls.iter_mut() {
            let cmd = c.step(s.dt, &s.measurement, &s.reference);
            let w: [f32; COMMAND_WORDS] = command_words(&cmd);
            table.extend_from_slice(&word_bytes::<COMMAND_WORDS, { COMMAND_WORDS * 4 }>(&w));
        }
    }
    fs::write(path, table).unwrap_or_else(|e| panic!("write {}: {e}", path.display()));
}
