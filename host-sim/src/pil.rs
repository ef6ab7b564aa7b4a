//! Processor in the loop: the PIL firmware (`benches/mcu/src/bin/pil.rs`) under
//! `qemu-system-arm -machine mps2-an386 -icount shift=0` computes every control step's command
//! and the simulation flies the plant with it ([`crate::sim::FlightComputer`]).
//!
//! [`PilComputer::start`] binds a Unix socket, starts QEMU as a child process with UART0 on it
//! (`-chardev socket` + `-serial chardev:`) and, on the semihosting link ([`PilLink`], the
//! default), one end of a socket pair as its stdin and stdout (the firmware's `:tt` handles:
//! the frames go there, UART0 carries only a doorbell), sends the controller's configuration
//! (`PARAM_SET` per changed parameter, then `PIL_INIT`) and checks the firmware's answer
//! (`PIL_READY`: the same configuration hash). Each step then goes out as `PIL_IN` and comes back
//! as `HIL_ACTUATOR_CONTROLS` + `PIL_OUT` with the step's instruction count (frames:
//! `benches/mcu/src/pil_wire.rs`, docs/mavlink.md). QEMU is killed by its pid when the
//! [`PilComputer`] is dropped, also on error.
//!
//! Lockstep and faults: the host waits for the reply of step `k`. A reply with the
//! *held* flag (`pil_wire::OUT_HELD`) and `last_good == k - 1` (the firmware saw a corrupt frame and holds
//! its last good command) is the command of step `k`. Without a reply within
//! [`PilOptions::reply_timeout`] the frame is sent again (the firmware answers a repeated step
//! from its stored reply, without stepping twice), up to [`PilOptions::resends`] times; then the
//! run stops with [`PilError::Timeout`]. [`PilOptions::corrupt`] flips bytes of step frames on
//! the way out (the corrupted-frame test).

#[allow(dead_code)]
#[path = "../../benches/mcu/src/pil_wire.rs"]
mod wire;

use crate::sim::FlightComputer;
use mavlink::dialects::common::{
    MavParamType, HIL_ACTUATOR_CONTROLS_DATA, PARAM_SET_DATA, V2_EXTENSION_DATA,
};
use mavlink::{MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, MessageData};
use mmuav_core::controller::{Controller, Variant};
use mmuav_core::estimation::{Estimate, EstimatorConfig, SensorFrame};
use mmuav_core::fault::rotor_monitor::RotorDetection;
use mmuav_core::signals::{Command, Measurement, Reference};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use std::io::{Read, Write};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::{Path, PathBuf};
use std::process::{Child, Command as Process, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Why a PIL run could not start or went wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PilError {
    /// The firmware ELF is not there.
    #[error(
        "PIL firmware {0} not found: build it with `cd benches/mcu && cargo build --release --bins` \
         (needs the thumbv7em-none-eabihf target), or pass --pil-elf PATH"
    )]
    NoElf(PathBuf),
    /// QEMU could not be started.
    #[error("cannot start {0}: {1} (Debian/Ubuntu: apt-get install qemu-system-arm)")]
    NoQemu(String, String),
    /// Socket or process plumbing failed.
    #[error("PIL link: {0}")]
    Io(String),
    /// The firmware did not answer in time.
    #[error("PIL link: {0}")]
    Timeout(String),
    /// The firmware rejected the configuration or answered nonsense.
    #[error("PIL firmware: {0}")]
    Protocol(String),
}

/// Why a PIL run ([`run_controller_pil`]) failed: the link's error or the run's own.
#[derive(Debug, thiserror::Error)]
pub enum PilRunError {
    /// The processor-in-the-loop link failed.
    #[error(transparent)]
    Pil(#[from] PilError),
    /// The run failed as a host run would (the simulation or its output).
    #[error(transparent)]
    Run(#[from] crate::runner::RunError),
}

/// Flip bytes of step frames on their way to the firmware (tests of the link's fault handling).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Corruption {
    /// Probability that a step frame is corrupted.
    pub probability: f64,
    /// Seed of the choice of frames, bytes and bits.
    pub seed: u64,
    /// No corruption before this step.
    pub from_step: u64,
}

/// The link between the simulator and the firmware (the same MAVLink frames on either).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PilLink {
    /// UART0 (QEMU's CMSDK APB UART) on a Unix socket: the firmware reads every byte from the
    /// UART's one-byte receiver, one trip through QEMU's main loop per byte (real-time factor
    /// 0.06-0.2 on the shared build machine, docs/performance.md).
    Uart,
    /// Semihosting: the firmware reads the host's bytes with `SYS_READ` on QEMU's stdin (a
    /// whole step's frames per call) and writes each frame with one `SYS_WRITE` on its stdout
    /// (both a Unix socket pair here); with a firmware timeout the host rings a doorbell, one
    /// byte on UART0, after each write (`benches/mcu/src/bin/pil.rs`, module `semihost`).
    /// CHOICE: the default, since every PIL test (host-sim/tests/pil.rs) passes on it as on the
    /// UART, at a real-time factor about 15 times the UART's (docs/performance.md).
    #[default]
    Semihost,
}

impl PilLink {
    /// Its name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PilLink::Uart => "uart",
            PilLink::Semihost => "semihost",
        }
    }
}

impl std::str::FromStr for PilLink {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "uart" => Ok(PilLink::Uart),
            "semihost" => Ok(PilLink::Semihost),
            _ => Err(format!("unknown PIL link {s:?} (uart or semihost)")),
        }
    }
}

/// How to run the firmware.
#[derive(Debug, Clone, PartialEq)]
pub struct PilOptions {
    /// The link to the firmware.
    pub link: PilLink,
    /// The PIL firmware ELF.
    pub elf: PathBuf,
    /// The QEMU binary.
    pub qemu: String,
    /// How long to wait for the reply of a step (wall time) before sending it again.
    pub reply_timeout: Duration,
    /// How often a step is sent again before the run stops.
    pub resends: u32,
    /// Bytes flipped on the link.
    pub corrupt: Option<Corruption>,
    /// The firmware's own timeout for a missing step frame (emulated time after its last
    /// reply; zero: none): it then answers the step with its last good command, flagged
    /// `pil_wire::OUT_TIMEOUT`, and counts the event.
    pub firmware_timeout: Duration,
    /// QEMU's `-icount` option: `shift=0` (1 instruction = 1 ns of emulated time, what SysTick
    /// counts) with QEMU's defaults otherwise (`sleep=on`: the emulated clock runs at wall-clock
    /// speed while the firmware sleeps, which the firmware's timeout needs).
    pub icount: String,
    /// Steps whose frames are not sent at all (the first time; a resend goes out): lost
    /// frames, for the test of the firmware's timeout.
    pub drop_steps: Vec<u64>,
}

/// The firmware ELF `cargo build --release --bins` writes in `benches/mcu`.
pub fn default_elf() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../benches/mcu/target/thumbv7em-none-eabihf/release/pil")
}

impl Default for PilOptions {
    fn default() -> Self {
        PilOptions {
            elf: default_elf(),
            qemu: "qemu-system-arm".into(),
            // CHOICE: a step takes about a millisecond of wall time; 2 s only trips on a lost
            // frame or a stalled QEMU (and survives a loaded machine).
            reply_timeout: Duration::from_secs(2),
            resends: 3,
            corrupt: None,
            // CHOICE: 1 s, half the host's reply timeout, so the firmware's hold answers a
            // lost frame before the host resends it; far above a step's wall time (about 10 ms
            // at RTF 0.1), so a busy host does not trip it. (Under -icount with sleep=on the
            // emulated clock runs at wall-clock speed while the firmware waits.)
            firmware_timeout: Duration::from_secs(1),
            drop_steps: Vec::new(),
            icount: "shift=0".into(),
            link: PilLink::default(),
        }
    }
}

/// What the firmware said about the run (from `PIL_READY`, the replies and `PIL_STATS`).
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize)]
pub struct PilStats {
    /// Instructions of `Controller::step` per computed step (in step order; held steps absent).
    #[serde(skip)]
    pub instructions: Vec<u32>,
    /// Step index of each entry of `instructions`.
    #[serde(skip)]
    pub instruction_steps: Vec<u64>,
    /// Status bits of each computed step.
    #[serde(skip)]
    pub statuses: Vec<u16>,
    /// Instructions of `Estimator::step` per computed step (real sensors only).
    #[serde(skip)]
    pub estimator_instructions: Vec<u32>,
    /// Step index of each entry of `estimator_instructions`.
    #[serde(skip)]
    pub estimator_steps: Vec<u64>,
    /// Whether the firmware ran the estimator (`[sensors] model = "real"`).
    pub estimator: bool,
    /// Steps answered with the held command.
    pub held_steps: Vec<u64>,
    /// Of those, the steps the firmware held because its timeout fired (no frame came).
    pub timeout_steps: Vec<u64>,
    /// Timeouts the firmware counted (`PIL_STATS`).
    pub firmware_timeouts: u32,
    /// Step frames not sent on purpose ([`PilOptions::drop_steps`]).
    pub frames_dropped: u32,
    /// Corrupt frames the firmware counted.
    pub frame_errors: u32,
    /// Step frames corrupted on purpose ([`PilOptions::corrupt`]).
    pub frames_corrupted: u32,
    /// Step frames sent again after a reply timeout.
    pub resends: u32,
    /// Replies ignored (stale, or a second reply of a repeated step).
    pub stale_replies: u32,
    /// Steps the firmware computed (`PIL_STATS`).
    pub firmware_steps: u32,
    /// Repeated steps the firmware answered from its stored reply.
    pub firmware_duplicates: u32,
    /// Stack high-water mark of the flight (from `PIL_INIT` to `PIL_END`: framing, parsing,
    /// the steps), bytes from the top of the stack (`None`: beyond the painted area).
    pub stack_high_water_bytes: Option<u32>,
    /// The same for the set-up (parameters, `Controller::new`).
    pub stack_setup_high_water_bytes: Option<u32>,
    /// `size_of::<Controller>()` on the firmware (held in the loop's frame, part of both marks).
    pub controller_bytes: u32,
    /// Bytes painted for the high-water mark.
    pub stack_painted_bytes: u32,
    /// SysTick calibration: ticks over the 4 000-nop block, instructions per tick, overhead ticks.
    pub calibration: [u32; 3],
    /// Wall time of the steps' exchanges, summed, s: from writing a step's frames to the first
    /// complete reply frame (QEMU delivering the bytes to the firmware, the firmware's work,
    /// the first reply frame's bytes back), and from there to the last (the rest of the reply).
    pub wall_to_first_reply_s: f64,
    /// See [`PilStats::wall_to_first_reply_s`].
    pub wall_reply_rest_s: f64,
    /// Bytes of step frames written (the first sends; resends not counted).
    pub step_bytes_out: u64,
}

/// The firmware as a [`FlightComputer`] (a handle: clones share the link and its statistics).
#[derive(Debug, Clone)]
pub struct PilComputer(Arc<Mutex<Link>>);

/// QEMU as a child process, killed by its pid on drop.
#[derive(Debug)]
struct Qemu {
    child: Child,
    log: PathBuf,
}

impl Drop for Qemu {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
        }
        let _ = self.child.wait();
    }
}

#[derive(Debug)]
struct Link {
    /// The frames' link: UART0's socket, or the socket pair on QEMU's stdin and stdout.
    stream: UnixStream,
    /// UART0's socket on the semihosting link (kept open; the doorbell with a timeout).
    uart: Option<UnixStream>,
    /// Ring the doorbell after each write (the semihosting link with a firmware timeout, from
    /// `PIL_READY` on).
    doorbell: bool,
    rx: Vec<u8>,
    seq: u8,
    opts: PilOptions,
    rng: ChaCha8Rng,
    pending_reset: bool,
    /// The next step's index (every call of `step` or `step_sensors`).
    next_step: u64,
    /// The host controller's rotor effectiveness last passed on (a change is a `tell`).
    told: [f32; 6],
    detection: Option<RotorDetection>,
    stats: PilStats,
    max_input: Option<MaxInput>,
    error: Option<PilError>,
    dir: PathBuf,
    // Last: dropped after the stream, so QEMU sees the socket close first.
    qemu: Qemu,
}

const STX: u8 = 0xFD;

fn io(e: impl std::fmt::Display) -> PilError {
    PilError::Io(e.to_string())
}

/// A fresh directory for the socket and QEMU's log.
fn temp_dir() -> Result<PathBuf, PilError> {
    use std::sync::atomic::{AtomicU32, Ordering};
    static N: AtomicU32 = AtomicU32::new(0);
    let d = std::env::temp_dir().join(format!(
        "mmuav-pil-{}-{}",
        std::process::id(),
        N.fetch_add(1, Ordering::Relaxed)
    ));
    std::fs::create_dir_all(&d).map_err(|e| io(format!("{}: {e}", d.display())))?;
    Ok(d)
}

/// A decoded reply frame.
enum Reply {
    Array(wire::Frame),
    Hil(HIL_ACTUATOR_CONTROLS_DATA),
}

impl Link {
    fn send<D: MessageData>(&mut self, m: &D) -> Result<(), PilError> {
        let bytes = self.frame(m);
        self.put(&bytes)
    }

    /// Writes bytes to the firmware in one write (and rings the doorbell after them).
    fn put(&mut self, bytes: &[u8]) -> Result<(), PilError> {
        self.stream.write_all(bytes).map_err(io)?;
        if self.doorbell {
            if let Some(u) = self.uart.as_mut() {
                u.write_all(&[0x55]).map_err(io)?;
            }
        }
        Ok(())
    }

    fn frame<D: MessageData>(&mut self, m: &D) -> Vec<u8> {
        let mut raw = MAVLinkV2MessageRaw::new();
        let header = MavHeader {
            system_id: u32::from(wire::HOST_SYSTEM),
            component_id: wire::COMPONENT,
            sequence: self.seq,
        };
        self.seq = self.seq.wrapping_add(1);
        raw.serialize_message_data(header, m);
        raw.raw_bytes().to_vec()
    }

    /// The next valid reply frame, or `None` after `timeout` without one.
    fn recv(&mut self, timeout: Duration) -> Result<Option<Reply>, PilError> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(r) = self.take_frame() {
                return Ok(Some(r));
            }
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            self.stream.set_read_timeout(Some(left)).map_err(io)?;
            let mut buf = [0u8; 4096];
            match self.stream.read(&mut buf) {
                Ok(0) => {
                    return Err(PilError::Io(format!(
                        "the firmware closed the link (QEMU exited?){}",
                        self.qemu_log_tail()
                    )))
                }
                Ok(n) => self.rx.extend_from_slice(&buf[..n]),
                Err(e)
                    if matches!(
                        e.kind(),
                        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
                    ) => {}
                Err(e) if e.kind() == std::io::ErrorKind::Interrupted => {}
                Err(e) => return Err(io(e)),
            }
        }
    }

    /// Extracts the first complete, valid frame from the receive buffer (bytes before it and
    /// invalid candidates are dropped).
    fn take_frame(&mut self) -> Option<Reply> {
        loop {
            let start = self.rx.iter().position(|b| *b == STX)?;
            self.rx.drain(..start);
            if self.rx.len() < 10 {
                return None;
            }
            let len = usize::from(self.rx[1]);
            let end = 10 + len + 2;
            if self.rx.len() < end {
                return None;
            }
            let msgid = u32::from_le_bytes([self.rx[7], self.rx[8], self.rx[9], 0]);
            let crc = u16::from_le_bytes([self.rx[end - 2], self.rx[end - 1]]);
            let body = &self.rx[1..10 + len];
            let payload = &self.rx[10..10 + len];
            let ok = |extra: u8| self.rx[2] == 0 && mavlink::calculate_crc(body, extra) == crc;
            let r = match msgid {
                V2_EXTENSION_DATA::ID if ok(V2_EXTENSION_DATA::EXTRA_CRC) => {
                    V2_EXTENSION_DATA::deser(MavlinkVersion::V2, payload)
                        .ok()
                        .as_ref()
                        .and_then(wire::parse_frame)
                        .map(Reply::Array)
                }
                HIL_ACTUATOR_CONTROLS_DATA::ID if ok(HIL_ACTUATOR_CONTROLS_DATA::EXTRA_CRC) => {
                    HIL_ACTUATOR_CONTROLS_DATA::deser(MavlinkVersion::V2, payload)
                        .ok()
                        .map(Reply::Hil)
                }
                _ => None,
            };
            match r {
                Some(r) => {
                    self.rx.drain(..end);
                    return Some(r);
                }
                None => {
                    self.rx.drain(..1);
                }
            }
        }
    }

    fn qemu_log_tail(&self) -> String {
        let s = std::fs::read_to_string(&self.qemu.log).unwrap_or_default();
        let tail: Vec<&str> = s.lines().rev().take(5).collect();
        if tail.is_empty() {
            String::new()
        } else {
            let t: Vec<&str> = tail.into_iter().rev().collect();
            format!("; QEMU said: {}", t.join(" | "))
        }
    }

    /// The PIL frame of `kind`, waiting up to the reply timeout.
    fn expect_frame(&mut self, kind: u8, what: &str) -> Result<wire::Frame, PilError> {
        let t = self.opts.reply_timeout;
        let deadline = Instant::now() + t;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.recv(left)? {
                Some(Reply::Array(a)) if a.kind == kind => return Ok(a),
                Some(_) => self.stats.stale_replies += 1,
                None => {
                    return Err(PilError::Timeout(format!(
                        "no {what} from the firmware within {:.1} s{}",
                        t.as_secs_f64(),
                        self.qemu_log_tail()
                    )))
                }
            }
        }
    }

    fn step(
        &mut self,
        host: &Controller,
        k: u64,
        dt: f32,
        m: &Measurement,
        r: &Reference,
    ) -> Result<Command, PilError> {
        // The host controller is not stepped: its effectiveness changes only when the
        // simulation tells it about a rotor, and only then goes to the firmware (whose own
        // monitor's decisions must not be overwritten with the host's undecided copy).
        let e = host.allocator().effectiveness();
        let tell = e.map(f32::to_bits) != self.told.map(f32::to_bits);
        let reset = if self.pending_reset {
            wire::IN_RESET
        } else {
            0
        };
        let s = wire::StepIn {
            step: k,
            dt,
            measurement: *m,
            reference: *r,
            effectiveness: e,
            flags: reset | if tell { wire::IN_EFFECTIVENESS } else { 0 },
        };
        let clean = self.frame(&wire::step_in(&s));
        let (cmd, _) = self.exchange(k, clean, e, m, r)?;
        Ok(cmd)
    }

    /// One step with real sensors: `HIL_SENSOR` (the IMU) and `PIL_SENS` (fix, encoders,
    /// reference) out; the estimate and, armed, the command back.
    #[allow(clippy::too_many_arguments)]
    fn step_sensors(
        &mut self,
        host: &Controller,
        k: u64,
        dt: f32,
        frame: &SensorFrame,
        r: &Reference,
        armed: bool,
    ) -> Result<(Estimate, Option<Command>), PilError> {
        let e = host.allocator().effectiveness();
        let tell = e.map(f32::to_bits) != self.told.map(f32::to_bits);
        let mut flags = if tell { wire::IN_EFFECTIVENESS } else { 0 };
        if self.pending_reset {
            flags |= wire::IN_RESET;
        }
        if armed {
            flags |= wire::IN_ARMED;
        }
        let s = wire::SensIn {
            step: k,
            dt,
            reference: *r,
            effectiveness: e,
            flags,
            fix: frame.fix,
            encoders: frame.encoders,
        };
        let mut bytes = self.frame(&wire::hil_sensor(k, frame.imu.as_ref()));
        bytes.extend(self.frame(&wire::sens_in(&s)));
        let m = Measurement::default();
        let (cmd, rep) = self.exchange(k, bytes, e, &m, r)?;
        let Some((est, n)) = rep.estimate else {
            return Err(PilError::Protocol(format!(
                "the reply to step {k} carries no estimate (a firmware without the estimator?)"
            )));
        };
        if rep.flags & wire::OUT_HELD == 0 {
            self.stats.estimator_instructions.push(n);
            self.stats.estimator_steps.push(k);
        }
        Ok((est, armed.then_some(cmd)))
    }

    /// Sends the bytes of step `k` (corrupted as [`PilOptions::corrupt`] says) and waits for
    /// its reply, resending on a timeout; `e` is the effectiveness the frames told, `m` and `r`
    /// what the controller read (for `pil.json`'s maximum).
    fn exchange(
        &mut self,
        k: u64,
        clean: Vec<u8>,
        e: [f32; 6],
        m: &Measurement,
        r: &Reference,
    ) -> Result<(Command, wire::StepReport), PilError> {
        let mut out = clean.clone();
        if let Some(c) = self.opts.corrupt {
            if k >= c.from_step && self.rng.random_bool(c.probability.clamp(0.0, 1.0)) {
                let i = self.rng.random_range(0..out.len());
                out[i] ^= 1 << self.rng.random_range(0..8);
                self.stats.frames_corrupted += 1;
            }
        }
        let sent = Instant::now();
        let mut first: Option<Instant> = None;
        if self.opts.drop_steps.contains(&k) {
            self.stats.frames_dropped += 1;
        } else {
            self.put(&out)?;
            self.stats.step_bytes_out += out.len() as u64;
        }
        let mut sends = 0;
        let mut hil: Option<HIL_ACTUATOR_CONTROLS_DATA> = None;
        loop {
            let reply = self.recv(self.opts.reply_timeout)?;
            if reply.is_some() && first.is_none() {
                first = Some(Instant::now());
            }
            match reply {
                Some(Reply::Hil(h)) => hil = Some(h),
                Some(Reply::Array(a)) if a.kind == wire::ID_OUT => {
                    let Some(h) = hil.take() else {
                        self.stats.stale_replies += 1;
                        continue;
                    };
                    let Some((cmd, rep)) = wire::parse_step_out(&h, &a) else {
                        return Err(PilError::Protocol(format!(
                            "malformed reply to step {k} (HIL_ACTUATOR_CONTROLS time {} / PIL_OUT step {})",
                            h.time_usec, a.step
                        )));
                    };
                    let held = rep.flags & wire::OUT_HELD != 0;
                    let expected_last = k.checked_sub(1).map(|v| v as u32);
                    let mine = if held {
                        rep.last_good == expected_last
                    } else {
                        a.step == k
                    };
                    if !mine {
                        self.stats.stale_replies += 1;
                        continue;
                    }
                    self.stats.frame_errors = rep.frame_errors;
                    self.detection = rep.detection;
                    self.pending_reset = held && self.pending_reset;
                    if !held {
                        self.told = e;
                    }
                    // With the estimator the controller read the estimate; disarmed steps
                    // (no controller instructions) are not counted.
                    let m = rep.estimate.map_or(*m, |(est, _)| est.measurement);
                    if held {
                        self.stats.held_steps.push(k);
                        if rep.flags & wire::OUT_TIMEOUT != 0 {
                            self.stats.timeout_steps.push(k);
                        }
                    } else if rep.estimate.is_none() || rep.instructions > 0 {
                        if self
                            .max_input
                            .is_none_or(|mi| rep.instructions > mi.instructions)
                        {
                            self.max_input = Some(MaxInput {
                                step: k,
                                instructions: rep.instructions,
                                measurement: m,
                                reference: *r,
                            });
                        }
                        self.stats.instructions.push(rep.instructions);
                        self.stats.instruction_steps.push(k);
                        self.stats.statuses.push(cmd.status.0);
                    }
                    let f = first.unwrap_or(sent);
                    self.stats.wall_to_first_reply_s += (f - sent).as_secs_f64();
                    self.stats.wall_reply_rest_s += f.elapsed().as_secs_f64();
                    return Ok((cmd, rep));
                }
                Some(Reply::Array(_)) => self.stats.stale_replies += 1,
                None => {
                    if sends >= self.opts.resends {
                        return Err(PilError::Timeout(format!(
                            "no reply to step {k} from the firmware within {:.1} s, sent {} times{}",
                            self.opts.reply_timeout.as_secs_f64(),
                            sends + 1,
                            self.qemu_log_tail()
                        )));
                    }
                    sends += 1;
                    self.stats.resends += 1;
                    self.put(&clean)?;
                }
            }
        }
    }
}

impl PilComputer {
    /// Starts QEMU with the firmware and sets it up as `host`'s variant and configuration.
    pub fn start(host: &Controller, opts: &PilOptions) -> Result<PilComputer, PilError> {
        Self::start_with(host, None, opts)
    }

    /// Starts the firmware for `sim`: its controller, and with `[sensors] model = "real"` its
    /// estimator (the configuration and the state it was aligned on), so the firmware runs
    /// sensors -> estimator -> controller.
    pub fn start_for(
        sim: &crate::sim::Simulation,
        opts: &PilOptions,
    ) -> Result<PilComputer, PilError> {
        let est = sim.estimator_setup().map(|(e, m)| (*e.config(), m));
        Self::start_with(sim.controller(), est, opts)
    }

    /// [`PilComputer::start`], with an estimator of configuration and initial state `est`.
    pub fn start_with(
        host: &Controller,
        est: Option<(EstimatorConfig, Measurement)>,
        opts: &PilOptions,
    ) -> Result<PilComputer, PilError> {
        if !opts.elf.is_file() {
            return Err(PilError::NoElf(opts.elf.clone()));
        }
        let dir = temp_dir()?;
        let sock = dir.join("uart0.sock");
        let listener =
            UnixListener::bind(&sock).map_err(|e| io(format!("{}: {e}", sock.display())))?;
        let log = dir.join("qemu.log");
        let logf = std::fs::File::create(&log).map_err(io)?;
        // The semihosting link: QEMU's stdin and stdout are one end of a socket pair (the
        // firmware's `:tt` handles), the other end is the frames' stream here; the firmware
        // learns the link from its semihosting command line.
        let (pair, stdin, stdout, semihosting) = match opts.link {
            PilLink::Uart => (
                None,
                Stdio::null(),
                Stdio::from(logf.try_clone().map_err(io)?),
                "enable=on,target=native",
            ),
            PilLink::Semihost => {
                let (host, fw) = UnixStream::pair().map_err(io)?;
                let fw_out = fw.try_clone().map_err(io)?;
                (
                    Some(host),
                    Stdio::from(std::os::fd::OwnedFd::from(fw)),
                    Stdio::from(std::os::fd::OwnedFd::from(fw_out)),
                    "enable=on,target=native,arg=pil,arg=semihost",
                )
            }
        };
        let child = Process::new(&opts.qemu)
            .args(["-cpu", "cortex-m4", "-machine", "mps2-an386"])
            .args(["-display", "none", "-monitor", "none", "-nodefaults"])
            .args(["-semihosting-config", semihosting])
            .arg("-icount")
            .arg(&opts.icount)
            .arg("-chardev")
            .arg(format!("socket,id=uart0,path={}", sock.display()))
            .args(["-serial", "chardev:uart0"])
            .arg("-kernel")
            .arg(&opts.elf)
            .stdin(stdin)
            .stdout(stdout)
            .stderr(logf)
            .spawn()
            .map_err(|e| PilError::NoQemu(opts.qemu.clone(), e.to_string()))?;
        let mut qemu = Qemu {
            child,
            log: log.clone(),
        };
        // Accept QEMU's connection, watching for QEMU dying first.
        listener.set_nonblocking(true).map_err(io)?;
        let deadline = Instant::now() + Duration::from_secs(20);
        let stream = loop {
            match listener.accept() {
                Ok((s, _)) => break s,
                Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => {
                    if let Ok(Some(st)) = qemu.child.try_wait() {
                        let said = std::fs::read_to_string(&log).unwrap_or_default();
                        return Err(PilError::NoQemu(
                            opts.qemu.clone(),
                            format!("exited with {st} before connecting: {}", said.trim()),
                        ));
                    }
                    if Instant::now() > deadline {
                        return Err(PilError::Timeout(
                            "QEMU did not connect to the UART socket within 20 s".into(),
                        ));
                    }
                    std::thread::sleep(Duration::from_millis(10));
                }
                Err(e) => return Err(io(e)),
            }
        };
        stream.set_nonblocking(false).map_err(io)?;
        let (stream, uart) = match pair {
            Some(p) => (p, Some(stream)),
            None => (stream, None),
        };
        let mut link = Link {
            stream,
            uart,
            doorbell: false,
            rx: Vec::new(),
            seq: 0,
            opts: opts.clone(),
            rng: ChaCha8Rng::seed_from_u64(opts.corrupt.map_or(0, |c| c.seed)),
            pending_reset: false,
            next_step: 0,
            told: host.allocator().effectiveness(),
            detection: None,
            stats: PilStats::default(),
            max_input: None,
            error: None,
            dir,
            qemu,
        };
        link.expect_frame(wire::ID_HELLO, "PIL_HELLO")?;
        // The configuration: the changed parameters, then PIL_INIT.
        let cfg = *host.config();
        let params: Vec<(&str, f32)> = wire::changed_params(&cfg).collect();
        match wire::apply_params(params.iter().copied()) {
            Ok(c) if c == cfg => {}
            Ok(_) => {
                return Err(PilError::Protocol(
                    "the controller's configuration is not reachable through its parameters".into(),
                ))
            }
            Err(name) => {
                return Err(PilError::Protocol(format!(
                    "parameter {name} cannot be set on a default configuration"
                )))
            }
        }
        for (name, v) in &params {
            let mut id = [0u8; 16];
            for (d, b) in id.iter_mut().zip(name.bytes()) {
                *d = b;
            }
            link.send(&PARAM_SET_DATA {
                param_value: *v,
                target_system: wire::FW_SYSTEM,
                target_component: wire::COMPONENT,
                param_id: id.into(),
                param_type: MavParamType::MAV_PARAM_TYPE_REAL32,
            })?;
        }
        if let Some((cfg, m0)) = &est {
            link.send(&wire::est_init(cfg, m0))?;
        }
        let variant = Variant::ALL
            .iter()
            .position(|v| *v == host.variant())
            .unwrap_or(usize::MAX) as u32;
        let hash = wire::config_hash(&cfg);
        let h = wire::hash_words(hash);
        let timeout_us = u32::try_from(opts.firmware_timeout.as_micros())
            .unwrap_or(u32::MAX)
            .min(16_000_000);
        link.send(&wire::frame(
            wire::ID_INIT,
            0,
            &[
                wire::int(variant),
                wire::int(params.len() as u32),
                h[0],
                h[1],
                wire::int(timeout_us),
            ],
        ))?;
        let ready = link.expect_frame(wire::ID_READY, "PIL_READY")?;
        let d = &ready.data;
        let code = wire::as_int(d[4]).unwrap_or(u32::MAX);
        if wire::as_int(d[0]) != Some(1) || code != wire::READY_OK {
            let why = match code {
                wire::READY_BAD_VARIANT => "unknown variant",
                wire::READY_BAD_PARAM => "a parameter was rejected",
                wire::READY_BAD_CONFIG => "the controller could not be built",
                wire::READY_PARAM_COUNT => "parameter count mismatch (PARAM_SET frames lost?)",
                wire::READY_TOO_MANY => "more parameters than the firmware holds",
                wire::READY_BAD_ESTIMATOR => "the estimator's configuration was rejected",
                _ => "unknown error",
            };
            return Err(PilError::Protocol(format!(
                "PIL_INIT refused: {why} (code {code})"
            )));
        }
        let fw_hash = wire::hash_from_words([d[2], d[3]]);
        if fw_hash != Some(hash) {
            return Err(PilError::Protocol(format!(
                "configuration hash {fw_hash:?} differs from the host's {hash:#010x}"
            )));
        }
        link.stats.calibration = [5, 6, 7].map(|i| wire::as_int(d[i]).unwrap_or(0));
        let fw_est = wire::as_int(d[8]) == Some(1);
        if fw_est != est.is_some() {
            return Err(PilError::Protocol(format!(
                "the firmware {} an estimator, the simulation {} (an older firmware ELF?)",
                if fw_est { "runs" } else { "runs no" },
                if est.is_some() {
                    "needs one"
                } else {
                    "does not"
                }
            )));
        }
        link.stats.estimator = fw_est;
        // From here on the firmware takes a doorbell before each read (semihosting, timeout).
        link.doorbell = link.uart.is_some() && timeout_us > 0;
        log::info!(
            "PIL: {} on {} over {} ({} parameters sent, hash {hash:#010x})",
            host.variant().name(),
            opts.elf.display(),
            opts.link.name(),
            params.len()
        );
        Ok(PilComputer(Arc::new(Mutex::new(link))))
    }

    /// Ends the run: `PIL_END`, the firmware's `PIL_STATS`, QEMU's exit. Returns the statistics.
    pub fn finish(&self) -> Result<PilStats, PilError> {
        let mut l = self.0.lock().map_err(|_| io("PIL link lock poisoned"))?;
        if let Some(e) = l.error.clone() {
            return Err(e);
        }
        l.send(&wire::frame(wire::ID_END, 0, &[]))?;
        let st = l.expect_frame(wire::ID_STATS, "PIL_STATS")?;
        let d = &st.data;
        l.stats.stack_high_water_bytes = wire::as_int(d[0]);
        l.stats.frame_errors = wire::as_int(d[1]).unwrap_or(l.stats.frame_errors);
        l.stats.firmware_steps = wire::as_int(d[3]).unwrap_or(0);
        l.stats.firmware_duplicates = wire::as_int(d[4]).unwrap_or(0);
        l.stats.stack_painted_bytes = wire::as_int(d[6]).unwrap_or(0);
        l.stats.stack_setup_high_water_bytes = wire::as_int(d[7]);
        l.stats.controller_bytes = wire::as_int(d[8]).unwrap_or(0);
        l.stats.firmware_timeouts = wire::as_int(d[9]).unwrap_or(0);
        // The firmware exits through semihosting after PIL_STATS.
        let deadline = Instant::now() + Duration::from_secs(5);
        while Instant::now() < deadline {
            if let Ok(Some(_)) = l.qemu.child.try_wait() {
                break;
            }
            std::thread::sleep(Duration::from_millis(5));
        }
        let _ = std::fs::remove_dir_all(&l.dir);
        Ok(l.stats.clone())
    }

    /// The error that stopped the run, if any.
    pub fn error(&self) -> Option<PilError> {
        self.0.lock().ok().and_then(|l| l.error.clone())
    }
}

impl Drop for Link {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.dir);
    }
}

impl FlightComputer for PilComputer {
    fn step(
        &mut self,
        host: &Controller,
        dt: f32,
        m: &Measurement,
        r: &Reference,
    ) -> Result<Command, String> {
        let mut l = self
            .0
            .lock()
            .map_err(|_| "PIL link lock poisoned".to_string())?;
        if let Some(e) = &l.error {
            return Err(e.to_string());
        }
        let k = l.next_step;
        l.next_step += 1;
        match l.step(host, k, dt, m, r) {
            Ok(c) => Ok(c),
            Err(e) => {
                l.error = Some(e.clone());
                Err(e.to_string())
            }
        }
    }

    fn runs_estimator(&self) -> bool {
        self.0.lock().is_ok_and(|l| l.stats.estimator)
    }

    fn step_sensors(
        &mut self,
        host: &Controller,
        dt: f32,
        frame: &SensorFrame,
        r: &Reference,
        armed: bool,
    ) -> Result<(Estimate, Option<Command>), String> {
        let mut l = self
            .0
            .lock()
            .map_err(|_| "PIL link lock poisoned".to_string())?;
        if let Some(e) = &l.error {
            return Err(e.to_string());
        }
        let k = l.next_step;
        l.next_step += 1;
        match l.step_sensors(host, k, dt, frame, r, armed) {
            Ok(c) => Ok(c),
            Err(e) => {
                l.error = Some(e.clone());
                Err(e.to_string())
            }
        }
    }

    fn reset(&mut self) {
        if let Ok(mut l) = self.0.lock() {
            l.pending_reset = true;
        }
    }

    fn last_detection(&self) -> Option<RotorDetection> {
        self.0.lock().ok().and_then(|l| l.detection)
    }
}

/// The input of the step with the most instructions.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct MaxInput {
    step: u64,
    instructions: u32,
    measurement: Measurement,
    reference: Reference,
}

/// `pil.json` of a PIL run.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct PilReport {
    /// Scenario name.
    pub scenario: String,
    /// Controller variant.
    pub controller: String,
    /// The firmware ELF.
    pub elf: String,
    /// Control steps run.
    pub steps: u64,
    /// Simulated time, s.
    pub simulated_s: f64,
    /// Wall time of the run (QEMU start to `PIL_STATS`), s.
    pub wall_s: f64,
    /// Simulated seconds per wall second.
    pub real_time_factor: f64,
    /// Instructions per computed step: min, median, mean, max.
    pub instructions: InstructionStats,
    /// Instructions per `Estimator::step` on the firmware (real sensors only).
    pub estimator_instructions: Option<InstructionStats>,
    /// The step with the most instructions.
    pub max_step: MaxStep,
    /// The ten steps with the most instructions, `[step, instructions]`, most first.
    pub top_steps: Vec<[u64; 2]>,
    /// The same for `Estimator::step` (empty without the estimator).
    pub estimator_top_steps: Vec<[u64; 2]>,
    /// The link and memory figures.
    pub link: PilStats,
}

/// min / median / mean / max of the per-step instruction counts.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize)]
pub struct InstructionStats {
    /// Fewest.
    pub min: u32,
    /// Median.
    pub median: u32,
    /// Mean.
    pub mean: f64,
    /// Most.
    pub max: u32,
    /// Steps counted.
    pub count: u64,
}

/// Where the maximum happened.
#[derive(Debug, Clone, PartialEq, Default, serde::Serialize)]
pub struct MaxStep {
    /// Step index.
    pub step: u64,
    /// Its time, s.
    pub t: f64,
    /// Its instructions.
    pub instructions: u32,
    /// Its status bits (the core's `Status`).
    pub status: u16,
    /// The status flags by name.
    pub status_flags: Vec<String>,
    /// The measurement words of that step (attitude, rates, position, velocity, joint, joint
    /// rate; as `benches/mcu/src/trajectory.rs`).
    pub measurement: Vec<f32>,
    /// The reference words of that step.
    pub reference: Vec<f32>,
    /// Events within 1 s of it: `[t, kind, target, description]`.
    pub events_near: Vec<[String; 4]>,
}

/// The names of the status bits set in `s`.
pub fn status_names(s: u16) -> Vec<String> {
    use mmuav_core::signals::Status;
    let all = [
        (Status::INVALID_MEASUREMENT, "invalid_measurement"),
        (Status::INVALID_REFERENCE, "invalid_reference"),
        (Status::INVALID_DT, "invalid_dt"),
        (Status::ADAPTATION_FROZEN, "adaptation_frozen"),
        (Status::TILT_LIMITED, "tilt_limited"),
        (Status::ALLOCATION_SATURATED, "allocation_saturated"),
        (Status::FUZZY_DEGENERATE, "fuzzy_degenerate"),
        (Status::ROTOR_FAILED, "rotor_failed"),
        (Status::GAIN_GUARDED, "gain_guarded"),
        (Status::NUMERIC_FAULT, "numeric_fault"),
        (Status::ROTOR_FAULT_DETECTED, "rotor_fault_detected"),
        (Status::YAW_RELAXED, "yaw_relaxed"),
        (Status::HOVER_INFEASIBLE, "hover_infeasible"),
    ];
    all.iter()
        .filter(|(f, _)| Status(s).contains(*f) && f.0 != 0)
        .map(|(_, n)| n.to_string())
        .collect()
}

/// Result of [`run_controller_pil`].
#[derive(Debug, Clone)]
pub struct PilRun {
    /// The run's figures (as a host run's).
    pub summary: crate::metrics::ControllerSummary,
    /// `pil.json`.
    pub report: PilReport,
}

/// Runs `variant` on `scenario` with the firmware computing every command, as
/// [`crate::runner::run_controller`] does on the host, and with `dir` writes the same files
/// plus `dir/<name>/pil.json` and `pil_instructions.{png,svg}`.
pub fn run_controller_pil(
    scenario: &crate::scenario::Scenario,
    variant: Variant,
    dir: Option<&Path>,
    opts: crate::runner::RunOptions,
    pil: &PilOptions,
) -> Result<PilRun, PilRunError> {
    let start = Instant::now();
    let mut sim =
        crate::sim::Simulation::new(scenario, variant).map_err(crate::runner::RunError::from)?;
    let fc = PilComputer::start_for(&sim, pil)?;
    sim.set_flight_computer(Box::new(fc.clone()));
    let summary = crate::runner::run_simulation(&mut sim, variant.name(), dir, opts)?;
    if let Some(e) = fc.error() {
        return Err(e.into());
    }
    let stats = fc.finish()?;
    let max_input = fc.0.lock().ok().and_then(|l| l.max_input);
    let wall = start.elapsed().as_secs_f64();
    let report = report(scenario, variant, pil, &sim, stats, max_input, wall);
    if let Some(d) = dir {
        let sub = d.join(variant.name());
        let path = sub.join("pil.json");
        let json = serde_json::to_string_pretty(&report).map_err(io)?;
        std::fs::write(&path, json + "\n").map_err(|e| io(format!("{}: {e}", path.display())))?;
        let m = &report.max_step;
        let footer = vec![
            format!(
                "{} steps; min {} / median {} / max {} instructions; max at step {} (t = {:.3} s), status [{}]",
                report.instructions.count,
                report.instructions.min,
                report.instructions.median,
                report.instructions.max,
                m.step,
                m.t,
                m.status_flags.join(", ")
            ),
            format!(
                "stack high-water mark {} bytes; frame errors {}, held steps {}, resends {}",
                report
                    .link
                    .stack_high_water_bytes
                    .map_or("?".to_string(), |b| b.to_string()),
                report.link.frame_errors,
                report.link.held_steps.len(),
                report.link.resends
            ),
        ];
        crate::plots::draw_pil_histogram(
            &sub,
            "pil_instructions",
            &format!(
                "PIL: {} on {}, instructions per Controller::step (Cortex-M4F, QEMU mps2-an386)",
                variant.name(),
                scenario.name
            ),
            &report.link.instructions,
            footer,
        )
        .map_err(|e| io(format!("plot: {e}")))?;
    }
    Ok(PilRun { summary, report })
}

/// min / median / mean / max of `v`.
fn instruction_stats(v: &[u32]) -> InstructionStats {
    let mut sorted = v.to_vec();
    sorted.sort_unstable();
    InstructionStats {
        min: sorted.first().copied().unwrap_or(0),
        median: sorted.get(sorted.len() / 2).copied().unwrap_or(0),
        mean: if v.is_empty() {
            0.0
        } else {
            v.iter().map(|&x| x as f64).sum::<f64>() / v.len() as f64
        },
        max: sorted.last().copied().unwrap_or(0),
        count: v.len() as u64,
    }
}

fn report(
    scenario: &crate::scenario::Scenario,
    variant: Variant,
    pil: &PilOptions,
    sim: &crate::sim::Simulation,
    stats: PilStats,
    max_input: Option<MaxInput>,
    wall: f64,
) -> PilReport {
    let v = &stats.instructions;
    let instructions = instruction_stats(v);
    let estimator_instructions = stats
        .estimator
        .then(|| instruction_stats(&stats.estimator_instructions));
    let order = most_first(v);
    let top = |order: &[usize], v: &[u32], steps: &[u64]| -> Vec<[u64; 2]> {
        order
            .iter()
            .take(10)
            .filter_map(|&i| Some([*steps.get(i)?, u64::from(v[i])]))
            .collect()
    };
    let top_steps = top(&order, v, &stats.instruction_steps);
    let estimator_top_steps = top(
        &most_first(&stats.estimator_instructions),
        &stats.estimator_instructions,
        &stats.estimator_steps,
    );
    let dt = sim.dt();
    let max_step = match order.first() {
        Some(&i) => {
            let step = stats.instruction_steps[i];
            let t = step as f64 * dt;
            let status = stats.statuses.get(i).copied().unwrap_or(0);
            let (measurement, reference) = match max_input {
                Some(mi) if mi.step == step => (
                    wire::measurement_words(&mi.measurement).to_vec(),
                    wire::reference_words(&mi.reference).to_vec(),
                ),
                _ => (Vec::new(), Vec::new()),
            };
            MaxStep {
                step,
                t,
                instructions: v[i],
                status,
                status_flags: status_names(status),
                measurement,
                reference,
                events_near: sim
                    .events()
                    .iter()
                    .filter(|e| (e.t - t).abs() <= 1.0)
                    .map(|e| {
                        [
                            format!("{:.4}", e.t),
                            e.kind.clone(),
                            e.target.clone(),
                            e.description.clone(),
                        ]
                    })
                    .collect(),
            }
        }
        None => MaxStep::default(),
    };
    let simulated_s = sim.steps() as f64 * dt;
    PilReport {
        scenario: scenario.name.clone(),
        controller: variant.name().to_string(),
        elf: pil.elf.display().to_string(),
        steps: sim.steps(),
        simulated_s,
        wall_s: wall,
        real_time_factor: simulated_s / wall.max(1e-9),
        instructions,
        estimator_instructions,
        max_step,
        top_steps,
        estimator_top_steps,
        link: stats,
    }
}

/// Indices of `v`, most first; the earlier index first among equals.
fn most_first(v: &[u32]) -> Vec<usize> {
    let mut order: Vec<usize> = (0..v.len()).collect();
    order.sort_by(|&a, &b| v[b].cmp(&v[a]).then(a.cmp(&b)));
    order
}
