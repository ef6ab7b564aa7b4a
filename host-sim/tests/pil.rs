//! Processor in the loop: the PIL firmware under QEMU (mps2-an386) flies Scenario 2.
//!
//! These need `qemu-system-arm` and the firmware ELF (`cd benches/mcu && cargo build --release
//! --bins`), so they are `#[ignore]`d in a plain `cargo test`; scripts/test-all.sh runs them with
//! `--ignored` after building the firmware. Each QEMU is killed by its pid when its
//! `PilComputer` is dropped, also when an assertion fails.
//!
//! Every test runs on both links (`PilLink::Uart`, the default, and `PilLink::Semihost`): the
//! same frames, so the same assertions.

use mmuav_core::controller::Variant;
use mmuav_sim::pil::PilStats;
use mmuav_sim::pil::{Corruption, PilComputer, PilLink, PilOptions};
use mmuav_sim::scenario::Scenario;
use mmuav_sim::sim::{Event, Simulation, StepRecord};
use std::time::Duration;

/// Two `#[ignore]`d tests of one body, `$uart` on `PilLink::Uart` and `$semihost` on
/// `PilLink::Semihost`.
macro_rules! on_both_links {
    ($uart:ident, $semihost:ident, $body:ident) => {
        #[test]
        #[ignore = "needs qemu-system-arm and the PIL firmware (cd benches/mcu && cargo build --release --bins); scripts/test-all.sh runs it"]
        fn $uart() {
            $body(PilLink::Uart);
        }

        #[test]
        #[ignore = "needs qemu-system-arm and the PIL firmware (cd benches/mcu && cargo build --release --bins); scripts/test-all.sh runs it"]
        fn $semihost() {
            $body(PilLink::Semihost);
        }
    };
}

fn scenario2(seconds: f64) -> Scenario {
    let mut sc = Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/scenario2.toml"
    ))
    .unwrap();
    sc.duration_s = seconds;
    sc
}

/// The default options on `link`.
fn on(link: PilLink) -> PilOptions {
    PilOptions {
        link,
        ..PilOptions::default()
    }
}

/// Flies `sc` with `variant` on the host and in PIL (the firmware started for the PIL run's
/// controller, and its estimator with `[sensors] model = "real"`) side by side over `link`:
/// at every step the PIL run has not diverged and its record (state, reference, the whole
/// command with its diagnostics and status, what the actuators produced, the estimate) is the
/// host's; `each` sees the host run and each record. Then the events are compared; returns the
/// link's figures and the PIL run's events.
fn lockstep(
    sc: &Scenario,
    variant: Variant,
    link: PilLink,
    mut each: impl FnMut(&Simulation, &StepRecord),
) -> (PilStats, Vec<Event>) {
    let mut host = Simulation::new(sc, variant).unwrap();
    let mut pil = Simulation::new(sc, variant).unwrap();
    let fc = PilComputer::start_for(&pil, &on(link)).unwrap_or_else(|e| panic!("{e}"));
    pil.set_flight_computer(Box::new(fc.clone()));
    while !host.finished() {
        let h = *host.step();
        let p = *pil.step();
        assert_eq!(pil.diverged(), None, "{}", variant.name());
        each(&host, &h);
        assert_eq!(h, p, "{} step {}", variant.name(), h.step);
    }
    assert_eq!(host.events(), pil.events());
    (fc.finish().unwrap(), pil.events().to_vec())
}

/// Steps a host run and a PIL run of `variant` over the first 2 s of Scenario 2 side by side:
/// every step's record identical ([`lockstep`]), every step computed once, no link error.
fn pil_equals_host(variant: Variant, link: PilLink) {
    let (stats, _) = lockstep(&scenario2(2.0), variant, link, |_, _| {});
    assert_eq!(stats.instructions.len(), 2000);
    assert_eq!(stats.firmware_steps, 2000);
    assert_eq!((stats.frame_errors, stats.resends), (0, 0));
    assert!(stats.held_steps.is_empty());
    // Plausible per-step counts (the MCU table's stored-trajectory steps are tens of thousands
    // of instructions) and a measured stack.
    assert!(
        stats.instructions.iter().all(|&n| n > 1_000),
        "{:?}",
        &stats.instructions[..5]
    );
    assert!(stats.stack_high_water_bytes.is_some_and(|b| b > 0));
}

#[test]
#[ignore = "needs llvm (llvm-nm, llvm-objdump, llvm-addr2line) and the PIL firmware (cd benches/mcu && cargo build --release --bins); scripts/test-all.sh runs it"]
fn pil_firmware_links_no_panic_path() {
    // benches/mcu/check-panics.sh: exit 0 = no panic handler and no core::panicking symbol in
    // the ELF (LTO + --gc-sections keep them only if reachable code calls them).
    let elf = mmuav_sim::pil::default_elf();
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../benches/mcu/check-panics.sh"
    );
    let out = std::process::Command::new("bash")
        .arg(script)
        .arg(&elf)
        .output()
        .expect("bash");
    let said = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}: {said}", elf.display());
    assert!(said.contains("PASS"), "{said}");
}

/// PT2FASMC and CSMC, each in its own QEMU at the same time.
fn pt2fasmc_and_csmc(link: PilLink) {
    let t = std::thread::spawn(move || pil_equals_host(Variant::Csmc, link));
    pil_equals_host(Variant::Pt2fasmc, link);
    t.join().unwrap();
}

on_both_links!(
    pil_run_of_scenario2_first_2s_equals_the_host_run_pt2fasmc_and_csmc,
    pil_run_over_semihosting_of_scenario2_first_2s_equals_the_host_run_pt2fasmc_and_csmc,
    pt2fasmc_and_csmc
);

on_both_links!(
    corrupted_frames_are_counted_and_held_and_the_vehicle_keeps_flying,
    corrupted_frames_over_semihosting_are_counted_and_held_and_the_vehicle_keeps_flying,
    corrupted_frames
);

fn corrupted_frames(link: PilLink) {
    let sc = scenario2(1.0);
    let mut sim = Simulation::new(&sc, Variant::Pt2fasmc).unwrap();
    let opts = PilOptions {
        reply_timeout: Duration::from_millis(500),
        corrupt: Some(Corruption {
            probability: 0.03,
            seed: 7,
            from_step: 100,
        }),
        ..on(link)
    };
    let fc = PilComputer::start(sim.controller(), &opts).unwrap_or_else(|e| panic!("{e}"));
    sim.set_flight_computer(Box::new(fc.clone()));
    let mut host = Simulation::new(&sc, Variant::Pt2fasmc).unwrap();
    let mut max_dev: f64 = 0.0;
    while !sim.finished() {
        let r = *sim.step();
        let h = *host.step();
        assert_eq!(sim.diverged(), None);
        let d = (0..3)
            .map(|i| (r.state.position[i] - h.state.position[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        max_dev = max_dev.max(d);
    }
    let stats = fc.finish().unwrap();
    assert!(stats.frames_corrupted >= 10, "{stats:?}");
    // Every corrupted frame the firmware saw is counted (a flipped start marker or length can
    // make it miss a frame instead: the host then resends it).
    assert!(stats.frame_errors >= 1, "{stats:?}");
    assert!(
        stats.frame_errors + stats.resends >= stats.frames_corrupted,
        "{stats:?}"
    );
    assert!(!stats.held_steps.is_empty(), "{stats:?}");
    assert_eq!(
        stats.instructions.len() + stats.held_steps.len(),
        1000,
        "every step has one command"
    );
    // Holding a command for one step now and then keeps the vehicle on the host run's path.
    assert!(max_dev < 0.05, "{max_dev} m from the host run");
}

on_both_links!(
    rotor_out_found_by_the_firmware_monitor_equals_the_host_run,
    rotor_out_over_semihosting_found_by_the_firmware_monitor_equals_the_host_run,
    rotor_out
);

fn rotor_out(link: PilLink) {
    // rotor-out.toml with the fault at 1 s instead of 5 s, 1.5 s in all.
    let mut sc = Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/rotor-out.toml"
    ))
    .unwrap();
    sc.duration_s = 1.5;
    sc.rotor_faults[0].start_s = 1.0;
    let (_, events) = lockstep(&sc, Variant::Pt2fasmc, link, |_, _| {});
    assert!(
        events.iter().any(|e| e.kind == "rotor_detected"),
        "{events:?}"
    );
}

on_both_links!(
    pil_with_real_sensors_runs_the_estimator_on_the_firmware_and_equals_the_host_run,
    pil_over_semihosting_with_real_sensors_runs_the_estimator_and_equals_the_host_run,
    real_sensors
);

fn real_sensors(link: PilLink) {
    // scenario2-mocap.toml (IMU, motion capture, encoders, the core estimator) on ideal
    // actuators, where csmc-dob flies (docs/results.md), 2 s: the host sends the samples
    // (HIL_SENSOR + PIL_SENS), the firmware runs Estimator::step -> Controller::step.
    let mut sc = Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/scenario2-mocap.toml"
    ))
    .unwrap();
    sc.duration_s = 2.0;
    sc.actuators = mmuav_sim::actuators::ActuatorSpec::ideal();
    let mut fixes = 0;
    // The whole record: truth, the estimate and its status, the command, the actuators.
    let (stats, _) = lockstep(&sc, Variant::CsmcDob, link, |host, h| {
        assert_eq!(host.diverged(), None, "csmc-dob no longer flies this file");
        assert!(h.estimate.is_some());
        fixes += u32::from(h.estimator_status == 0);
    });
    assert!(fixes > 0, "the estimate never converged");
    assert!(stats.estimator);
    assert_eq!(stats.estimator_instructions.len(), 2000);
    assert_eq!(stats.instructions.len(), 2000);
    assert_eq!((stats.frame_errors, stats.resends), (0, 0));
    assert!(stats.estimator_instructions.iter().all(|&n| n > 500));
    // each count with its step, in step order (pil.json's estimator_top_steps names them)
    assert_eq!(stats.estimator_steps.len(), 2000);
    assert!(stats.estimator_steps.windows(2).all(|w| w[0] < w[1]));
}

on_both_links!(
    missing_frames_trip_the_firmware_timeout_which_holds_the_last_command,
    missing_frames_over_semihosting_trip_the_firmware_timeout_which_holds_the_last_command,
    missing_frames
);

fn missing_frames(link: PilLink) {
    // (Over semihosting, the doorbell on UART0 is what the firmware waits for with its timeout.)
    // Three step frames are never sent. The firmware's timeout (250 ms of emulated time, which
    // runs at wall-clock speed while it waits) answers each with its last good command, flagged
    // and counted, long before the host's 2 s resend: no resend, the vehicle keeps flying. 250 ms
    // is about 40 steps' exchange (~6 ms each): a busy machine (the other PIL tests' QEMUs run
    // beside this one) does not stall a step that long, so only the dropped frames time out.
    let sc = scenario2(1.0);
    let v = Variant::Pt2fasmc;
    let mut sim = Simulation::new(&sc, v).unwrap();
    let opts = PilOptions {
        firmware_timeout: Duration::from_millis(250),
        drop_steps: vec![200, 400, 600],
        ..on(link)
    };
    let fc = PilComputer::start(sim.controller(), &opts).unwrap_or_else(|e| panic!("{e}"));
    sim.set_flight_computer(Box::new(fc.clone()));
    let mut host = Simulation::new(&sc, v).unwrap();
    let mut max_dev: f64 = 0.0;
    while !sim.finished() {
        let r = *sim.step();
        let h = *host.step();
        assert_eq!(sim.diverged(), None);
        if r.step == 200 {
            // The held command is the step before's.
            assert_eq!(r.command.rotor_forces, host_prev_forces(&sc, v, 199));
        }
        let d = (0..3)
            .map(|i| (r.state.position[i] - h.state.position[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        max_dev = max_dev.max(d);
    }
    let stats = fc.finish().unwrap();
    assert_eq!(stats.frames_dropped, 3, "{stats:?}");
    assert_eq!(stats.firmware_timeouts, 3, "{stats:?}");
    assert_eq!(stats.timeout_steps, vec![200, 400, 600], "{stats:?}");
    assert_eq!(stats.held_steps, vec![200, 400, 600], "{stats:?}");
    assert_eq!((stats.resends, stats.frame_errors), (0, 0), "{stats:?}");
    assert_eq!(stats.firmware_steps, 997);
    assert!(max_dev < 0.05, "{max_dev} m from the host run");
}

/// The rotor forces the host run commands at `step` (a fresh run up to it).
fn host_prev_forces(sc: &Scenario, v: Variant, step: u64) -> [f32; 6] {
    let mut s = Simulation::new(sc, v).unwrap();
    loop {
        let r = *s.step();
        if r.step == step {
            return r.command.rotor_forces;
        }
    }
}

#[test]
#[ignore = "needs qemu-system-arm and the PIL firmware (cd benches/mcu && cargo build --release --bins); scripts/test-all.sh runs it"]
fn campaign_pil_with_two_runs_equals_the_host_campaign() {
    // `mmuav-sim campaign --pil --runs 2` (two workers, one QEMU per run) on a small campaign
    // of 0.5 s runs with faults, noise and offsets, on either link (`--pil-link`): runs.csv byte
    // for byte the host campaign's, and pil.csv one row per run and controller with the
    // firmware's counts; sharded and merged, the same.
    let bin = env!("CARGO_BIN_EXE_mmuav-sim");
    let dir = std::env::temp_dir().join(format!("mmuav-pil-campaign-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let base = concat!(env!("CARGO_MANIFEST_DIR"), "/../scenarios/scenario2.toml");
    let file = dir.join("small.toml");
    std::fs::write(
        &file,
        format!(
            r#"
name = "pil-test"
base = "{base}"
seed = 11
runs = 5
duration_s = 0.5
controllers = ["csmc", "pt2fasmc"]

[actuator]
count = [1, 2]
onset_s = [0.1, 0.4]
menu = [{{ kind = "loss_of_effectiveness", channels = ["U1", "U2", "U3", "U4"], magnitude = [0.5, 1.0] }}]

[noise]
scale = [0.5, 1.0]
position = 0.001

[initial]
position = [[-0.2, 0.2], [-0.2, 0.2], [0.0, 0.0]]
"#
        ),
    )
    .unwrap();
    let run = |out: &str, pil: Option<&str>, extra: &[&str]| {
        let mut c = std::process::Command::new(bin);
        if extra.first() == Some(&"merge") {
            c.args(extra);
        } else {
            c.args([
                "campaign",
                file.to_str().unwrap(),
                "--runs",
                "2",
                "--jobs",
                "2",
            ])
            .args(extra);
        }
        c.arg("--out").arg(dir.join(out)).arg("--no-plots");
        if let Some(link) = pil {
            c.args(["--pil", "--pil-link", link]);
        }
        for k in [
            "SLURM_ARRAY_TASK_ID",
            "SLURM_ARRAY_TASK_COUNT",
            "JOB_COMPLETION_INDEX",
            "MMUAV_SHARDS",
        ] {
            c.env_remove(k);
        }
        let o = c.output().unwrap();
        (
            o.status.success(),
            format!(
                "{}\n{}",
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            ),
        )
    };
    let ok = |r: (bool, String)| assert!(r.0, "{}", r.1);
    ok(run("host", None, &[]));
    ok(run("pil", Some("uart"), &[]));
    ok(run("pil-semihost", Some("semihost"), &[]));
    // Sharded (two shards of one run each, as a Slurm array would) and merged: the merged
    // pil.csv is the unsharded one's (but the wall time of each run).
    ok(run("shards", Some("semihost"), &["--shard", "0/2"]));
    ok(run("shards", Some("semihost"), &["--shard", "1/2"]));
    let shards = dir.join("shards");
    let s = shards.to_str().unwrap();
    ok(run("merged", None, &["merge", s]));
    // A PIL shard merged with a host shard: refused, naming the file.
    ok(run("host-shards", None, &["--shard", "1/2"]));
    let mixed = run(
        "mixed",
        None,
        &[
            "merge",
            shards.join("shard-00000-of-00002").to_str().unwrap(),
            dir.join("host-shards/shard-00001-of-00002")
                .to_str()
                .unwrap(),
        ],
    );
    assert!(
        !mixed.0 && mixed.1.contains("has no pil.csv"),
        "{}",
        mixed.1
    );
    let read = |p: std::path::PathBuf| {
        std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
    };
    for pil_dir in ["pil", "pil-semihost"] {
        assert_eq!(
            read(dir.join("host/runs.csv")),
            read(dir.join(pil_dir).join("runs.csv")),
            "{pil_dir}"
        );
        let pil = read(dir.join(pil_dir).join("pil.csv"));
        let rows: Vec<&str> = pil.lines().skip(1).collect();
        assert_eq!(rows.len(), 4, "{pil}");
        for r in rows {
            let f: Vec<&str> = r.split(',').collect();
            assert_eq!(f[3], "500", "{r}");
            let max: u32 = f[6].parse().unwrap();
            assert!(max > 1_000, "{r}");
            assert_eq!(&f[9..12], ["0", "0", "0"], "{r}");
        }
    }
    assert!(!dir.join("host/pil.csv").exists());
    assert_eq!(
        read(dir.join("host/runs.csv")),
        read(dir.join("merged/runs.csv"))
    );
    // The merged pil.csv has the unsharded one's header and rows in order: run, seed,
    // controller, steps and the link counters equal; the instruction counts (min, median, max)
    // within one SysTick tick of 40 instructions (a step's count moves by a tick between runs:
    // the tick's phase depends on all that ran before), the wall time free.
    let merged = read(dir.join("merged/pil.csv"));
    let single = read(dir.join("pil-semihost/pil.csv"));
    assert_eq!(merged.lines().next(), single.lines().next());
    assert_eq!(merged.lines().count(), single.lines().count(), "{merged}");
    for (m, s) in merged.lines().zip(single.lines()).skip(1) {
        let m: Vec<&str> = m.split(',').collect();
        let s: Vec<&str> = s.split(',').collect();
        assert_eq!((&m[..4], &m[9..12]), (&s[..4], &s[9..12]), "{m:?} / {s:?}");
        for i in 4..7 {
            let (a, b): (i64, i64) = (m[i].parse().unwrap(), s[i].parse().unwrap());
            assert!((a - b).abs() <= 40, "{m:?} / {s:?}");
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}
