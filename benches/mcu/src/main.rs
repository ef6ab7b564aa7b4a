//! # mmuav-mcu: mmuav-core's controller on a Cortex-M4F, measured under QEMU
//!
//! Runs the same `mmuav_core` code the simulator runs on a stored trajectory (measurements,
//! references and the host's f32 commands of a Scenario 2 run with faults, see
//! `data/README.md`), checks that the commands computed here equal the host's, and measures each
//! item with SysTick. Under `qemu-system-arm -icount shift=0` QEMU advances its virtual clock by
//! exactly 1 ns per executed instruction, so SysTick ticks are a deterministic count of
//! instructions (the conversion is measured at start-up on a block of known length and printed).
//! QEMU is not cycle-accurate: these are instruction counts, not cycles of a real part.
//!
//! Output (semihosting stdout): log lines from the core (through [`log_shim`]), then one JSON
//! object per line: the calibration, the host-equality check, memory figures, and one object per
//! measured item. Exit status (semihosting): 0 when the host-equality check passes, 1 otherwise.
#![no_std]
#![no_main]

#[allow(dead_code)]
mod estimator_load;
mod log_shim;
mod m4_window;
mod measure;
mod out;
mod stack;
// Shared with build.rs, host-sim (export) and examples/mcu_items.rs: not every item is used here.
#[allow(dead_code)]
mod trajectory;
#[allow(dead_code)]
mod workload;

use core::mem::size_of;

use cortex_m_rt::entry;
use mmuav_core::controller::Controller;
use mmuav_core::fuzzy::{Firing, Reduction, RuleBase, SortOrder};
use mmuav_core::signals::{Command, Measurement, Reference};

use measure::{Samples, Timer};
use out::Sci;
use trajectory::{HostCommands, Trajectory};
use workload::{Equality, Item, Keep, Probe, Unmeasured};

/// Panics end the run with a failure exit status. run.sh checks that no panic path is linked in a
/// release build: the linker then drops this handler.
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    out::raw("{\"item\":\"panic\"}\n");
    out::exit(false)
}

/// The stored trajectory's inputs (`mmuav-sim export-trajectory`, see data/README.md).
static TRAJECTORY: &[u8] = include_bytes!("../data/trajectory.bin");
/// The host's commands on those inputs, computed by build.rs from the same core source.
static HOST_COMMANDS: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/host_commands.bin"));
/// The same with the multi-rate option on (`trajectory::MULTIRATE_DIV`), also from build.rs.
static HOST_COMMANDS_MULTIRATE: &[u8] =
    include_bytes!(concat!(env!("OUT_DIR"), "/host_commands_multirate.bin"));
/// The host's estimates on the estimator items' sensor streams, also from build.rs.
static HOST_ESTIMATES: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/host_estimates.bin"));
/// The host's rotor-loss episodes (decisions and command hashes per variant), also from build.rs.
static HOST_DECISIONS: &[u8] = include_bytes!(concat!(env!("OUT_DIR"), "/host_decisions.bin"));

/// Samples kept per item for the median (min and max see every call).
const CAP: usize = 2560;
/// Figures noted per item.
const NOTES: usize = 2;

/// The item whose timed calls a profiling build brackets with the markers of [`m4_window`] (`M4_WINDOW_ITEM=pt2fasmc_usd_step cargo build --release`, then
/// `m4-profile ELF --window m4_window_start,m4_window_end`). Unset (every other build), the
/// markers are not called and the timed code is the same.
const WINDOW_ITEM: Option<&str> = option_env!("M4_WINDOW_ITEM");
/// With [`WINDOW_ITEM`]: only this 0-based call of the item (a step number for the replayed
/// items) is bracketed, for one step's profile.
const WINDOW_CALL: Option<&str> = option_env!("M4_WINDOW_CALL");

/// The profiling window of this build: the item and the call (None: every call), from
/// [`WINDOW_ITEM`] and [`WINDOW_CALL`]; `Err` names what is wrong with them.
fn window() -> Result<Option<(Item, Option<u32>)>, &'static str> {
    let Some(name) = WINDOW_ITEM else {
        return Ok(None);
    };
    let item = Item::from_name(name).ok_or("M4_WINDOW_ITEM is not an item name")?;
    let call = match WINDOW_CALL {
        None => None,
        Some(c) => Some(
            c.parse::<u32>()
                .map_err(|_| "M4_WINDOW_CALL is not a call number")?,
        ),
    };
    Ok(Some((item, call)))
}

/// The firmware's [`Probe`]: SysTick timing of every call, per item.
struct Firmware<'a> {
    timer: &'a Timer,
    samples: [Samples<CAP>; Item::COUNT],
    notes: [[Option<(&'static str, u32)>; NOTES]; Item::COUNT],
    /// The profiling window ([`window`]) and the calls of its item so far.
    window: Option<(Item, Option<u32>)>,
    window_calls: u32,
}

impl Probe for Firmware<'_> {
    #[inline(always)]
    fn measure<R>(&mut self, item: Item, f: impl FnOnce() -> R) -> R {
        let (n, r) = if WINDOW_ITEM.is_some() {
            self.measure_in_window(item, f)
        } else {
            self.timer.time(f)
        };
        if let Some(s) = self.samples.get_mut(item.index()) {
            s.push(n);
        }
        r
    }

    fn note(&mut self, item: Item, key: &'static str, value: u32, how: Keep) {
        let Some(slots) = self.notes.get_mut(item.index()) else {
            return;
        };
        for slot in slots.iter_mut() {
            match slot {
                Some((k, v)) if *k == key => {
                    *v = match how {
                        Keep::Max => (*v).max(value),
                        Keep::Or => *v | value,
                        Keep::Sum => v.saturating_add(value),
                    };
                    return;
                }
                None => {
                    *slot = Some((key, value));
                    return;
                }
                _ => {}
            }
        }
    }
}

#[entry]
fn main() -> ! {
    log_shim::init();
    let Some(mut cp) = cortex_m::Peripherals::take() else {
        out::exit(false)
    };
    let mut timer = Timer::new(&mut cp.SYST);
    let cal = timer.calibrate();
    out::json_calibration(&cal);

    let traj = match Trajectory::parse(TRAJECTORY) {
        Ok(t) => t,
        Err(e) => {
            out::print(format_args!(
                "{{\"item\":\"error\",\"message\":\"{}\"}}\n",
                e
            ));
            out::exit(false)
        }
    };
    let host = match HostCommands::parse(HOST_COMMANDS) {
        Ok(h) => h,
        Err(e) => {
            out::print(format_args!(
                "{{\"item\":\"error\",\"message\":\"host commands: {}\"}}\n",
                e
            ));
            out::exit(false)
        }
    };
    log::info!("mmuav-mcu: replaying {} stored steps", traj.len());

    memory();
    stack_peaks(&traj);

    // Pass 1, unmeasured, with the core's log records on the console: the host-equality check.
    let eq = workload::replay(&mut Unmeasured, &traj, Some(&host));
    let mut ok = equality("host_equality", &eq);
    // The same with the multi-rate option on (`host_equality_multirate` lines).
    match (
        HostCommands::parse(HOST_COMMANDS_MULTIRATE),
        workload::multirate_config(),
    ) {
        (Ok(h), Some(cfg)) => {
            let eq = workload::replay_config(&mut Unmeasured, &traj, Some(&h), &cfg);
            ok &= equality("host_equality_multirate", &eq);
        }
        _ => {
            out::print(format_args!(
                "{{\"item\":\"error\",\"message\":\"multi-rate host commands or configuration\"}}\n"
            ));
            ok = false;
        }
    }
    ok &= estimator_equality(&traj);
    ok &= decision_equality(&traj);
    out::print(format_args!(
        "{{\"item\":\"log\",\"records_printed\":{},\"note\":\"log level Info during the check, off while timing\"}}\n",
        log_shim::records()
    ));

    // Pass 2, timed, logging off (formatting a record on the semihosting console would be
    // counted in the step that logs it; a flight build would log to a buffer).
    log::set_max_level(log::LevelFilter::Off);
    let window = match window() {
        Ok(w) => w,
        Err(e) => {
            out::print(format_args!(
                "{{\"item\":\"error\",\"message\":\"{}\"}}\n",
                e
            ));
            out::exit(false)
        }
    };
    let mut fw = Firmware {
        timer: &timer,
        samples: [const { Samples::new() }; Item::COUNT],
        notes: [[None; NOTES]; Item::COUNT],
        window,
        window_calls: 0,
    };
    workload::run_all(&mut fw, &traj, None);
    trig_micromath(&mut fw, &traj);
    for item in Item::ALL {
        let i = item.index();
        let stats = fw.samples[i].stats();
        if stats.count == 0 {
            continue;
        }
        let mut extra = Extra::new();
        for (k, v) in fw.notes[i].iter().flatten() {
            extra.push(k, *v);
        }
        out::json_item(item.name(), &stats, extra.as_str());
    }
    trig_accuracy();
    out::exit(ok)
}

impl Firmware<'_> {
    /// [`Timer::time`] of `f`, bracketed by the profiling markers when this call is the
    /// window's.
    #[inline(always)]
    fn measure_in_window<R>(&mut self, item: Item, f: impl FnOnce() -> R) -> (u32, R) {
        let open = match self.window {
            Some((w, call)) if w == item => {
                let k = self.window_calls;
                self.window_calls = k.saturating_add(1);
                call.is_none_or(|c| c == k)
            }
            _ => false,
        };
        m4_window::bracket(open, || self.timer.time(f))
    }
}

/// `micromath`'s `sin` and `cos` of each step's five angles (firmware only: the host example
/// has no `micromath`), beside `workload::trig`'s libm and kernel items.
fn trig_micromath(fw: &mut Firmware<'_>, traj: &Trajectory) {
    use core::hint::black_box;
    for i in 0..traj.len() {
        let Some(s) = traj.step(i) else { break };
        let a = workload::trig_angles(&s.measurement);
        fw.measure(Item::TrigMicromath, || {
            black_box(&a).map(|x| (micromath::F32(x).sin().0, micromath::F32(x).cos().0))
        });
    }
}

/// Accuracy of the three `sin`/`cos` implementations on this target against `libm`'s `f64`
/// `sin`/`cos` of the same `f32` argument, over 8001 evenly spaced angles in `[-4, 4]` rad (the
/// controller's range): largest absolute error and largest error in ulps of the result (where
/// `|value| > 1e-3`).
fn trig_accuracy() {
    type SinCos = fn(f32) -> (f32, f32);
    let ways: [(&str, SinCos); 3] = [
        ("libm", |x| (libm::sinf(x), libm::cosf(x))),
        ("kernel", mmuav_core::trig::sin_cos),
        ("micromath", |x| {
            (micromath::F32(x).sin().0, micromath::F32(x).cos().0)
        }),
    ];
    for (name, f) in ways {
        let (mut abs, mut ulps) = (0.0f64, 0.0f64);
        for k in 0..=8000 {
            let x = -4.0 + k as f32 * 1e-3;
            let (s, c) = f(x);
            for (got, exact) in [(s, libm::sin(x as f64)), (c, libm::cos(x as f64))] {
                let e = libm::fabs(got as f64 - exact);
                abs = abs.max(e);
                if libm::fabs(exact) > 1e-3 {
                    // ulp of f32 at |exact|: 2^(floor(log2 |exact|) - 23)
                    let ulp = libm::exp2(libm::floor(libm::log2(libm::fabs(exact))) - 23.0);
                    ulps = ulps.max(e / ulp);
                }
            }
        }
        out::print(format_args!(
            "{{\"item\":\"trig_accuracy\",\"implementation\":\"{}\",\"max_abs_error\":{},\"max_ulp\":{}}}\n",
            name,
            Sci(abs as f32),
            Sci(ulps as f32)
        ));
    }
}

/// A small fixed buffer for the extra JSON fields of one item.
struct Extra {
    buf: [u8; 128],
    len: usize,
}

impl Extra {
    fn new() -> Self {
        Extra {
            buf: [0; 128],
            len: 0,
        }
    }
    fn push(&mut self, key: &str, v: u32) {
        use core::fmt::Write;
        let _ = write!(self, ",\"{}\":{}", key, v);
    }
    fn as_str(&self) -> &str {
        core::str::from_utf8(self.buf.get(..self.len).unwrap_or(&[])).unwrap_or("")
    }
}

impl core::fmt::Write for Extra {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        let b = s.as_bytes();
        let end = self.len + b.len();
        match self.buf.get_mut(self.len..end) {
            Some(dst) => {
                dst.copy_from_slice(b);
                self.len = end;
                Ok(())
            }
            None => Err(core::fmt::Error),
        }
    }
}

/// Prints the host-equality result per variant as `item` lines; true when every variant passes.
fn equality(item: &str, eq: &[Equality; trajectory::VARIANTS]) -> bool {
    let mut ok = true;
    for (v, e) in trajectory::MEASURED.iter().zip(eq.iter()) {
        let pass = e.failed == 0 && e.compared > 0;
        ok &= pass;
        out::print(format_args!(
            "{{\"item\":\"{}\",\"variant\":\"{}\",\"compared\":{},\"bit_identical\":{},\"failed\":{},\"max_abs_diff\":{},\"max_rel_diff\":{},\"first_failed_step\":{},\"tolerance\":\"|target-host| <= {} * max(1,|host|), status bits exact\",\"pass\":{}}}\n",
            item,
            v.name(),
            e.compared,
            e.compared - e.differing,
            e.failed,
            Sci(e.max_abs_diff),
            Sci(e.max_rel_diff),
            FirstFailed(e.first_failed_step),
            Sci(workload::REL_TOL),
            pass
        ));
    }
    ok
}

/// A step index, or `null` for none (`u32::MAX`).
struct FirstFailed(u32);

impl core::fmt::Display for FirstFailed {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        if self.0 == u32::MAX {
            f.write_str("null")
        } else {
            write!(f, "{}", self.0)
        }
    }
}

/// The rotor-loss episodes' host equality (`host_equality_rotor_decision` lines): per run of
/// `workload::decision_run` (every variant, then PT2FASMC with the multi-rate option), the
/// monitor decides in every episode and the hash of every command's bits is the host's; true
/// when every run passes.
fn decision_equality(traj: &Trajectory) -> bool {
    let mut ok = true;
    for k in 0..workload::DECISION_RUNS {
        let Some((v, cfg, item)) = workload::decision_run(k) else {
            out::print(format_args!(
                "{{\"item\":\"error\",\"message\":\"rotor-loss run configuration\"}}\n"
            ));
            ok = false;
            continue;
        };
        let got = workload::rotor_loss_episodes(&mut Unmeasured, item, v, &cfg, traj);
        let want = workload::decision_at(HOST_DECISIONS, k);
        let (pass, d, host_hash) = match (got, want) {
            (Some(d), Some(w)) => (d == w && d.decided == 6, d, w.hash),
            _ => (
                false,
                workload::Decisions {
                    decided: 0,
                    steps_after_stop: 0,
                    hash: 0,
                },
                0,
            ),
        };
        ok &= pass;
        out::print(format_args!(
            "{{\"item\":\"host_equality_rotor_decision\",\"variant\":\"{}\",\"measured_as\":\"{}\",\"episodes\":6,\"steps_per_episode\":{},\"decided\":{},\"decision_steps_after_stop_sum\":{},\"hash\":{},\"host_hash\":{},\"pass\":{}}}\n",
            v.name(),
            item.name(),
            workload::EPISODE_STEPS,
            d.decided,
            d.steps_after_stop,
            d.hash,
            host_hash,
            pass
        ));
    }
    ok
}

/// The estimator's host equality: every estimate of the realistic and the stressed stream
/// (hashes of their bits) and every `SUB`-th realistic one word by word against the host's
/// (`host_equality_estimator` line); true when all are bit-identical.
fn estimator_equality(traj: &Trajectory) -> bool {
    use estimator_load as el;
    let (Some(host), Some(mut est), Some(mut est2)) = (
        el::HostEstimates::parse(HOST_ESTIMATES),
        el::estimator(traj),
        el::estimator_stressed(traj),
    ) else {
        out::print(format_args!(
            "{{\"item\":\"error\",\"message\":\"host estimates or estimator configuration\"}}\n"
        ));
        return false;
    };
    let (mut compared, mut differing, mut first) = (0u32, 0u32, u32::MAX);
    let mut max_abs = 0.0f32;
    let hash = el::replay(traj, &mut est, |k, w| {
        if k % el::SUB != 0 {
            return;
        }
        let Some(want) = host.get(k / el::SUB) else {
            differing += 1;
            return;
        };
        for (a, b) in w.iter().zip(want.iter()) {
            compared += 1;
            if a.to_bits() != b.to_bits() {
                differing += 1;
                if first == u32::MAX {
                    first = k as u32;
                }
                let d = (a - b).abs();
                if d.is_finite() {
                    max_abs = max_abs.max(d);
                }
            }
        }
    });
    let hash_stressed = el::replay_stressed(traj, &mut est2);
    let pass =
        differing == 0 && compared > 0 && hash == host.hash && hash_stressed == host.hash_stressed;
    out::print(format_args!(
        "{{\"item\":\"host_equality_estimator\",\"steps\":{},\"stressed_steps\":{},\"compared\":{},\"bit_identical\":{},\"max_abs_diff\":{},\"first_differing_step\":{},\"all_steps_hash_equal\":{},\"stressed_hash_equal\":{},\"pass\":{}}}\n",
        el::steps(traj),
        el::WORST_STEPS,
        compared,
        compared - differing.min(compared),
        Sci(max_abs),
        FirstFailed(first),
        hash == host.hash,
        hash_stressed == host.hash_stressed,
        pass
    ));
    pass
}

/// Bytes of the core's types as this firmware holds them.
fn memory() {
    out::print(format_args!(
        "{{\"item\":\"memory\",\"controller_bytes\":{},\"estimator_bytes\":{},\"command_bytes\":{},\"measurement_bytes\":{},\"reference_bytes\":{},\"rule_base_2x3_bytes\":{},\"rule_base_4x3_bytes\":{},\"firing_81_bytes\":{},\"reduction_81_bytes\":{},\"sort_order_81_bytes\":{}}}\n",
        size_of::<Controller>(),
        size_of::<mmuav_core::estimation::Estimator>(),
        size_of::<Command>(),
        size_of::<Measurement>(),
        size_of::<Reference>(),
        size_of::<RuleBase<2, 3, 9>>(),
        size_of::<RuleBase<4, 3, 81>>(),
        size_of::<Firing<81>>(),
        size_of::<Reduction<81>>(),
        size_of::<SortOrder<81>>(),
    ));
}

/// Peak stack of one `Controller::step` of each variant (stack painting), on step 1 of the
/// trajectory after step 0 warmed the controller up.
fn stack_peaks(traj: &Trajectory) {
    for v in trajectory::MEASURED {
        let Some(mut c) = workload::controller(v) else {
            continue;
        };
        let (Some(s0), Some(s1)) = (traj.step(0), traj.step(1)) else {
            return;
        };
        let _ = c.step(s0.dt, &s0.measurement, &s0.reference);
        let (bytes, _cmd) = stack::peak(|| c.step(s1.dt, &s1.measurement, &s1.reference));
        match bytes {
            Some(b) => out::print(format_args!(
                "{{\"item\":\"stack\",\"variant\":\"{}\",\"step_peak_bytes\":{}}}\n",
                v.name(),
                b
            )),
            None => out::print(format_args!(
                "{{\"item\":\"stack\",\"variant\":\"{}\",\"step_peak_bytes\":\"over the painted 64 KiB\"}}\n",
                v.name()
            )),
        }
    }
    // The estimator: the peak over the realistic steps of two stored intervals (one with a fix)
    // and over the stressed steps of four bursts (each falling due in one step).
    use estimator_load as el;
    let Some(mut est) = el::estimator(traj) else {
        return;
    };
    let mut peak: Option<usize> = Some(0);
    for k in 0..2 * el::SUB {
        let Some((dt, f)) = el::frame(traj, k) else {
            return;
        };
        let (b, _) = stack::peak(|| est.step(dt, &f));
        peak = peak.zip(b).map(|(p, b)| p.max(b));
    }
    let Some(mut est) = el::estimator_stressed(traj) else {
        return;
    };
    let mut rng = el::Rng::new(el::WORST_SEED);
    for n in 0..4 * el::BURST {
        let Some((dt, f)) = el::stress(traj, &mut rng, n) else {
            return;
        };
        let (b, _) = stack::peak(|| est.step(dt, &f));
        peak = peak.zip(b).map(|(p, b)| p.max(b));
    }
    match peak {
        Some(b) => out::print(format_args!(
            "{{\"item\":\"stack\",\"variant\":\"estimator\",\"step_peak_bytes\":{}}}\n",
            b
        )),
        None => out::print(format_args!(
            "{{\"item\":\"stack\",\"variant\":\"estimator\",\"step_peak_bytes\":\"over the painted 64 KiB\"}}\n"
        )),
    }
}
