//! # Processor in the loop: the firmware flies the simulated vehicle over its UART
//!
//! `mmuav-sim run SCENARIO --controller V --pil` starts this firmware under
//! `qemu-system-arm -machine mps2-an386 -icount shift=0` with UART0 on a socket and runs the
//! plant in lockstep with it (`--pil-link semihost`: the same frames over semihosting calls on
//! QEMU's stdin and stdout, UART0 only the doorbell; see [`semihost`]; the link is chosen by the
//! semihosting command line). Each control step the firmware reads one `PIL_IN` frame (the
//! measurement, the reference, `dt`), runs `Controller::step` exactly as the flight MCU would,
//! counts the step's instructions with SysTick (see `measure.rs`) and writes the command back
//! (`HIL_ACTUATOR_CONTROLS` + `PIL_OUT`). Frames and their layout: `pil_wire.rs`,
//! docs/mavlink.md.
//!
//! Link faults: a frame with a bad checksum (or an unknown message, or a malformed header) is
//! counted, and the step is answered with the last good command and the [`pil_wire::OUT_HELD`]
//! flag (the controller is not stepped). A step frame that repeats the last step computed (the
//! host resent it after a lost reply) is answered with the stored reply, without stepping.
//!
//! The stack is painted at start-up and again after `PIL_INIT` has built the controller;
//! `PIL_STATS` reports both peaks (set-up; flight: framing, parsing and the steps), counted from
//! the top of the stack, then the firmware prints a JSON line on the semihosting console and
//! exits.
#![no_std]
#![no_main]

#[allow(dead_code)]
#[path = "../m4_window.rs"]
mod m4_window;
#[allow(dead_code)]
#[path = "../measure.rs"]
mod measure;
#[allow(dead_code)]
#[path = "../out.rs"]
mod out;
#[allow(dead_code)]
#[path = "../pil_wire.rs"]
mod pil_wire;

use core::ptr::{read_volatile, write_volatile};

use cortex_m_rt::entry;
use mavlink::dialects::common::{HIL_SENSOR_DATA, PARAM_SET_DATA, V2_EXTENSION_DATA};
use mavlink::{MAVLinkV2MessageRaw, MavlinkVersion, MessageData};
use mmuav_core::controller::{Controller, Variant};
use mmuav_core::estimation::{Estimator, EstimatorConfig, ImuSample, SensorFrame};
use mmuav_core::signals::Measurement;
use mmuav_core::signals::{Command, Status};

use measure::Timer;
use pil_wire as wire;

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    out::raw("{\"item\":\"pil_panic\"}\n");
    out::exit(false)
}

/// CMSDK APB UART0 of mps2-an386 (QEMU `-serial`): DATA, STATE (bit 0 TX full, bit 1 RX
/// full), CTRL (bit 0 TX enable, bit 1 RX enable, bit 3 RX interrupt enable), INTCLEAR,
/// BAUDDIV; its RX interrupt is IRQ 0 (QEMU hw/arm/mps2.c).
///
/// The receiver holds one byte (no FIFO). Waiting for it, the core sleeps in `wfi` with
/// interrupts masked (a pending interrupt wakes `wfi` even then, ARMv7-M B1.5.19) and the RX
/// interrupt's handler only clears it: busy polling the status register would keep QEMU's
/// vCPU thread taking its I/O lock and slow the delivery of the next byte several fold.
mod uart {
    use super::{read_volatile, write_volatile};
    const BASE: usize = 0x4000_4000;
    const DATA: *mut u32 = BASE as *mut u32;
    const STATE: *mut u32 = (BASE + 0x04) as *mut u32;
    const CTRL: *mut u32 = (BASE + 0x08) as *mut u32;
    const INTCLEAR: *mut u32 = (BASE + 0x0C) as *mut u32;
    const BAUDDIV: *mut u32 = (BASE + 0x10) as *mut u32;
    /// NVIC interrupt set-enable register 0.
    const NVIC_ISER0: *mut u32 = 0xE000_E100 as *mut u32;
    const RX_IRQ: u32 = 0;

    /// Enables TX, RX and the RX interrupt (115 200 baud at 25 MHz; QEMU does not pace the
    /// bytes).
    pub fn init() {
        // SAFETY: the UART0 and NVIC registers of the mps2-an386 memory map; nothing else uses
        // them.
        unsafe {
            write_volatile(BAUDDIV, 25_000_000 / 115_200);
            write_volatile(CTRL, 0b1011);
            write_volatile(NVIC_ISER0, 1 << RX_IRQ);
            // A read of DATA makes QEMU's model call qemu_chr_fe_accept_input, which wakes
            // QEMU's main loop to poll the socket again: bytes that came while the receiver was
            // off would otherwise wait until the next main-loop event.
            let _ = read_volatile(DATA);
        }
    }

    /// Clears the RX interrupt (the handler's only work).
    pub fn clear_interrupt() {
        // SAFETY: as in `init`.
        unsafe { write_volatile(INTCLEAR, 0b10) };
    }

    /// The next received byte, or `None` when `timer0`'s timeout fired first (sleeps until one
    /// of the two).
    pub fn read_or_timeout() -> Option<u8> {
        // SAFETY: as in `init`.
        unsafe {
            loop {
                cortex_m::interrupt::disable();
                if read_volatile(STATE) & 0b10 != 0 {
                    cortex_m::interrupt::enable();
                    break;
                }
                if super::timer0::fired() {
                    cortex_m::interrupt::enable();
                    return None;
                }
                cortex_m::asm::wfi();
                cortex_m::interrupt::enable();
            }
            Some(read_volatile(DATA) as u8)
        }
    }

    /// The next received byte (sleeps until it is there).
    pub fn read() -> u8 {
        // SAFETY: as in `init`.
        unsafe {
            loop {
                cortex_m::interrupt::disable();
                if read_volatile(STATE) & 0b10 != 0 {
                    cortex_m::interrupt::enable();
                    break;
                }
                cortex_m::asm::wfi();
                cortex_m::interrupt::enable();
            }
            read_volatile(DATA) as u8
        }
    }

    /// The received byte, if there is one (does not wait).
    pub fn try_read() -> Option<u8> {
        // SAFETY: as in `init`.
        unsafe { (read_volatile(STATE) & 0b10 != 0).then(|| read_volatile(DATA) as u8) }
    }

    /// Sends bytes (waits while the transmitter is full).
    pub fn write(bytes: &[u8]) {
        for &b in bytes {
            // SAFETY: as in `init`.
            unsafe {
                while read_volatile(STATE) & 0b01 != 0 {}
                write_volatile(DATA, u32::from(b));
            }
        }
    }
}

/// The semihosting link (`--pil-link semihost`): the same MAVLink frames over QEMU's own stdin
/// and stdout, read and written with the semihosting calls `SYS_READ` and `SYS_WRITE` on the
/// `:tt` handles (QEMU maps them to its process's file descriptors 0 and 1; semihosting/
/// arm-compat-semi.c, `SYS_OPEN`). A read returns whatever the host has written (a whole step's
/// frames in one call), a write sends a whole frame: no per-byte trip through QEMU's main loop.
///
/// QEMU runs the call in the vCPU thread holding its big lock, so a read that waits for the host
/// stops the emulated clock and the firmware's timeout cannot fire inside it. With a timeout
/// (`PIL_INIT`'s word 4 non-zero) the host therefore rings a doorbell, one byte on UART0, after
/// each of its writes from `PIL_READY` on; the firmware takes one doorbell before each read
/// (waiting for it with the timeout at a frame's start, as the UART link waits for a byte), so
/// the read finds the host's bytes there and returns at once.
mod semihost {
    use cortex_m_semihosting::syscall;
    /// Receive buffer, bytes (a step's frames are at most 340: `HIL_SENSOR` and a full
    /// `V2_EXTENSION`).
    const RX: usize = 512;
    /// `SYS_OPEN` modes: "r" and "w".
    const MODE_R: usize = 0;
    const MODE_W: usize = 4;

    /// The open link.
    pub struct Link {
        fd_in: usize,
        fd_out: usize,
        buf: [u8; RX],
        start: usize,
        end: usize,
        /// The host rings a doorbell before each read (set once `PIL_INIT` asked for a
        /// timeout).
        pub doorbell: bool,
    }

    /// Whether the semihosting command line (`-semihosting-config ...,arg=pil,arg=semihost`)
    /// names this link.
    pub fn requested() -> bool {
        let mut cmd = [0u8; 128];
        // SAFETY: SYS_GET_CMDLINE writes at most the length given, NUL-terminated.
        let r = unsafe { syscall!(GET_CMDLINE, cmd.as_mut_ptr(), cmd.len() - 1) };
        if r != 0 {
            return false;
        }
        let end = cmd.iter().position(|b| *b == 0).unwrap_or(cmd.len());
        cmd.get(..end)
            .is_some_and(|c| c.split(|b| *b == b' ').any(|w| w == b"semihost"))
    }

    fn open(mode: usize) -> Option<usize> {
        let name = b":tt\0";
        // SAFETY: a NUL-terminated name and its length without the NUL.
        let fd = unsafe { syscall!(OPEN, name.as_ptr(), mode, name.len() - 1) } as isize;
        (fd >= 0).then_some(fd as usize)
    }

    impl Link {
        /// Opens QEMU's stdin and stdout.
        pub fn open() -> Option<Link> {
            Some(Link {
                fd_in: open(MODE_R)?,
                fd_out: open(MODE_W)?,
                buf: [0; RX],
                start: 0,
                end: 0,
                doorbell: false,
            })
        }

        /// The next byte of a frame's start, or `None` when `timer0`'s timeout fired before
        /// the doorbell.
        pub fn read_or_timeout(&mut self) -> Option<u8> {
            if self.start >= self.end && self.doorbell {
                super::uart::read_or_timeout()?;
            }
            Some(self.read_after_doorbell())
        }

        /// The next byte (waits for it).
        pub fn read(&mut self) -> u8 {
            if self.start >= self.end && self.doorbell {
                super::uart::read();
            }
            self.read_after_doorbell()
        }

        /// The next byte: `SYS_READ` when the buffer is empty (it waits for the host). The end
        /// of the host's stream (the simulator is gone) ends the run.
        fn read_after_doorbell(&mut self) -> u8 {
            if self.start >= self.end {
                // SAFETY: SYS_READ writes at most `RX` bytes into the buffer and returns the
                // number of bytes it did not read.
                let left = unsafe { syscall!(READ, self.fd_in, self.buf.as_mut_ptr(), RX) };
                if left >= RX {
                    super::out::exit(false)
                }
                self.start = 0;
                self.end = RX - left;
                // Doorbells of writes this read also returned (a resend that came while a frame
                // was incomplete) are dropped, so each later read waits for its own.
                if self.doorbell {
                    while super::uart::try_read().is_some() {}
                }
            }
            let b = self.buf.get(self.start).copied().unwrap_or(0);
            self.start += 1;
            b
        }

        /// Sends bytes (one `SYS_WRITE`).
        pub fn write(&mut self, bytes: &[u8]) {
            // SAFETY: SYS_WRITE reads `bytes.len()` bytes from `bytes`.
            let _ = unsafe { syscall!(WRITE, self.fd_out, bytes.as_ptr(), bytes.len()) };
        }
    }
}

/// The link the firmware talks over: UART0, or semihosting (with UART0 as its doorbell). One
/// instance, in the link's state (no boxing on this target).
#[allow(clippy::large_enum_variant)]
enum Port {
    Uart,
    Semihost(semihost::Link),
}

impl Port {
    /// The next byte of a frame's start, or `None` when `timer0`'s timeout fired first.
    fn read_or_timeout(&mut self) -> Option<u8> {
        match self {
            Port::Uart => uart::read_or_timeout(),
            Port::Semihost(l) => l.read_or_timeout(),
        }
    }

    /// The next byte (waits for it).
    fn read(&mut self) -> u8 {
        match self {
            Port::Uart => uart::read(),
            Port::Semihost(l) => l.read(),
        }
    }

    /// Sends bytes.
    fn write(&mut self, bytes: &[u8]) {
        match self {
            Port::Uart => uart::write(bytes),
            Port::Semihost(l) => l.write(bytes),
        }
    }

    /// From `PIL_READY` on, with a timeout: the semihosting link waits for the host's doorbell.
    fn set_doorbell(&mut self, on: bool) {
        if let Port::Semihost(l) = self {
            l.doorbell = on;
        }
    }
}

/// The firmware-side timeout for missing frames: CMSDK APB timer 0 of mps2-an386 (0x4000_0000,
/// IRQ 8, counting down at the 25 MHz system clock; QEMU hw/arm/mps2.c). Armed after each reply
/// with the timeout `PIL_INIT` asked for, stopped when the next frame is complete, so it never
/// runs (nor interrupts) while a step is computed and timed. Its interrupt wakes `wfi`; the
/// handler stops it and records that it fired.
mod timer0 {
    use super::{read_volatile, write_volatile};
    use core::sync::atomic::{AtomicBool, Ordering};
    const BASE: usize = 0x4000_0000;
    const CTRL: *mut u32 = BASE as *mut u32;
    const VALUE: *mut u32 = (BASE + 0x04) as *mut u32;
    const RELOAD: *mut u32 = (BASE + 0x08) as *mut u32;
    const INTCLEAR: *mut u32 = (BASE + 0x0C) as *mut u32;
    const NVIC_ISER0: *mut u32 = 0xE000_E100 as *mut u32;
    /// Its IRQ.
    pub const IRQ: i16 = 8;
    /// Timer ticks per microsecond (25 MHz).
    pub const TICKS_PER_US: u32 = 25;
    static FIRED: AtomicBool = AtomicBool::new(false);

    /// Enables its interrupt in the NVIC (the timer itself stays off).
    pub fn init() {
        // SAFETY: timer 0's and the NVIC's registers; nothing else uses them.
        unsafe {
            write_volatile(CTRL, 0);
            write_volatile(NVIC_ISER0, read_volatile(NVIC_ISER0) | (1 << IRQ));
        }
    }

    /// Fires once after `us` microseconds of (virtual) time; 0: stays off.
    pub fn arm(us: u32) {
        FIRED.store(false, Ordering::SeqCst);
        if us == 0 {
            return;
        }
        let ticks = us.saturating_mul(TICKS_PER_US);
        // SAFETY: as in `init`.
        unsafe {
            write_volatile(CTRL, 0);
            write_volatile(INTCLEAR, 1);
            write_volatile(RELOAD, ticks);
            write_volatile(VALUE, ticks);
            write_volatile(CTRL, 0b1001); // enable, interrupt enable
        }
    }

    /// Stops it (and forgets a firing).
    pub fn stop() {
        // SAFETY: as in `init`.
        unsafe {
            write_volatile(CTRL, 0);
            write_volatile(INTCLEAR, 1);
        }
        FIRED.store(false, Ordering::SeqCst);
    }

    /// The interrupt: stop, clear, record.
    pub fn on_interrupt() {
        // SAFETY: as in `init`.
        unsafe {
            write_volatile(CTRL, 0);
            write_volatile(INTCLEAR, 1);
        }
        FIRED.store(true, Ordering::SeqCst);
    }

    /// Whether it fired since it was armed.
    pub fn fired() -> bool {
        FIRED.load(Ordering::SeqCst)
    }
}

/// Every interrupt (UART0 RX and timer 0 are enabled): timer 0 records its timeout, the UART's
/// is cleared (`uart::read` does the rest).
#[cortex_m_rt::exception]
unsafe fn DefaultHandler(irqn: i16) {
    if irqn == timer0::IRQ {
        timer0::on_interrupt();
    } else {
        uart::clear_interrupt();
    }
}

/// The port and the counters of the link.
struct Link {
    port: Port,
    seq: u8,
    frame_errors: u32,
    held: u32,
    duplicates: u32,
    bytes_in: u32,
    /// Steps answered held because no frame came within the timeout.
    timeouts: u32,
    /// The timeout `PIL_INIT` asked for, microseconds (0: none).
    timeout_us: u32,
}

/// One received frame (a PIL frame is 256 bytes, held on the stack once per read: no boxing on
/// this target).
#[allow(clippy::large_enum_variant)]
enum Frame {
    /// A PIL frame (`V2_EXTENSION` of our `message_type`).
    Array(wire::Frame),
    /// A `PARAM_SET`.
    Param(PARAM_SET_DATA),
    /// A `HIL_SENSOR` (the IMU sample of a step with real sensors).
    Sensor(HIL_SENSOR_DATA),
    /// Bad checksum, unknown message or malformed header.
    Corrupt,
    /// No frame began within the timeout after the last reply.
    Timeout,
}

const STX: u8 = 0xFD;
const HEADER: usize = 9;

impl Link {
    /// Reads up to the next complete MAVLink 2 frame (skipping bytes before its start marker).
    fn read_frame(&mut self, raw: &mut MAVLinkV2MessageRaw) -> Frame {
        let buf = raw.as_mut_slice();
        loop {
            let Some(b) = self.port.read_or_timeout() else {
                timer0::stop();
                return Frame::Timeout;
            };
            self.bytes_in = self.bytes_in.wrapping_add(1);
            if b == STX {
                break;
            }
        }
        buf[0] = STX;
        for b in buf[1..=HEADER].iter_mut() {
            *b = self.port.read();
        }
        let len = usize::from(buf[1]);
        let end = 1 + HEADER + len + 2;
        for b in buf[1 + HEADER..end].iter_mut() {
            *b = self.port.read();
        }
        // A whole frame: no timeout until the next reply re-arms it.
        timer0::stop();
        self.bytes_in = self.bytes_in.wrapping_add(end as u32 - 1);
        // We never sign nor use 32-bit system ids: any incompatibility flag is corruption.
        if buf[2] != 0 {
            return Frame::Corrupt;
        }
        let msgid = u32::from_le_bytes([buf[7], buf[8], buf[9], 0]);
        let payload = &buf[1 + HEADER..1 + HEADER + len];
        let crc = u16::from_le_bytes([buf[end - 2], buf[end - 1]]);
        let valid = |extra: u8| mavlink::calculate_crc(&buf[1..1 + HEADER + len], extra) == crc;
        match msgid {
            V2_EXTENSION_DATA::ID if valid(V2_EXTENSION_DATA::EXTRA_CRC) => {
                match V2_EXTENSION_DATA::deser(MavlinkVersion::V2, payload)
                    .ok()
                    .as_ref()
                    .and_then(wire::parse_frame)
                {
                    Some(m) => Frame::Array(m),
                    None => Frame::Corrupt,
                }
            }
            HIL_SENSOR_DATA::ID if valid(HIL_SENSOR_DATA::EXTRA_CRC) => {
                match HIL_SENSOR_DATA::deser(MavlinkVersion::V2, payload) {
                    Ok(m) => Frame::Sensor(m),
                    Err(_) => Frame::Corrupt,
                }
            }
            PARAM_SET_DATA::ID if valid(PARAM_SET_DATA::EXTRA_CRC) => {
                match PARAM_SET_DATA::deser(MavlinkVersion::V2, payload) {
                    Ok(m) => Frame::Param(m),
                    Err(_) => Frame::Corrupt,
                }
            }
            _ => Frame::Corrupt,
        }
    }

    /// Frames `m` as MAVLink 2 (unsigned, 8-bit system id) and sends it. The frame is built
    /// here, not by `MAVLinkV2MessageRaw::serialize_message_data`: its slicing by the payload
    /// length `ser` returns links bounds checks (a panic path) the compiler cannot remove.
    fn send<D: MessageData>(&mut self, m: &D) {
        let mut buf = [0u8; 1 + HEADER + 255 + 2];
        let (head, rest) = buf.split_at_mut(1 + HEADER);
        let (payload, _) = rest.split_at_mut(255);
        let len = m.ser(MavlinkVersion::V2, payload).min(255);
        let id = D::ID.to_le_bytes();
        head.copy_from_slice(&[
            STX,
            len as u8,
            0,
            0,
            self.seq,
            wire::FW_SYSTEM,
            wire::COMPONENT,
            id[0],
            id[1],
            id[2],
        ]);
        self.seq = self.seq.wrapping_add(1);
        let end = 1 + HEADER + len;
        let Some(body) = buf.get(1..end) else {
            return;
        };
        let crc = mavlink::calculate_crc(body, D::EXTRA_CRC).to_le_bytes();
        if let Some(c) = buf.get_mut(end..end + 2) {
            c.copy_from_slice(&crc);
        }
        if let Some(bytes) = buf.get(..end + 2) {
            self.port.write(bytes);
        }
    }

    fn send_step(&mut self, step: u64, c: &Command, rep: &wire::StepReport) {
        let (hil, out) = wire::step_out(step, c, rep);
        self.send(&hil);
        self.send(&out);
        // The next step's frame is due: wait for it at most the timeout.
        timer0::arm(self.timeout_us);
    }
}

/// What the loop keeps between frames.
struct State {
    params: Params,
    ctrl: Option<Controller>,
    /// The last good command, its step and report (answered again for a repeated step).
    last: Option<(u64, Command, wire::StepReport)>,
    /// `PIL_EST_INIT`'s configuration and initial state, until `PIL_INIT` builds the estimator.
    est_init: Option<(EstimatorConfig, Measurement)>,
    /// The estimator (real sensors), built by `PIL_INIT` after a `PIL_EST_INIT`.
    est: Option<Estimator>,
    /// The last `HIL_SENSOR`: its step and sample.
    imu: Option<(u64, Option<ImuSample>)>,
}

/// Parameters received before `PIL_INIT`.
const MAX_PARAMS: usize = 128;

struct Params {
    names: [[u8; 16]; MAX_PARAMS],
    values: [f32; MAX_PARAMS],
    len: usize,
    overflow: bool,
}

impl Params {
    fn name(&self, i: usize) -> &str {
        let Some(n) = self.names.get(i) else {
            return "";
        };
        let end = n.iter().position(|b| *b == 0).unwrap_or(16);
        n.get(..end)
            .and_then(|b| core::str::from_utf8(b).ok())
            .unwrap_or("")
    }
}

/// Stack painting (no interrupt but UART0 RX is enabled, and its handler is a register write).
/// The stack starts at the top of RAM (`_stack_start`, cortex-m-rt); figures are bytes from there
/// down to the deepest word ever written: the whole stack the firmware needs.
mod paint {
    use super::{read_volatile, write_volatile};
    const PAINT: u32 = 0xC0FF_EE55;
    /// Bytes painted below the stack pointer.
    pub const DEPTH: usize = 64 * 1024;
    const MARGIN: usize = 256;

    extern "C" {
        static _stack_start: u32;
    }

    /// The top of the stack.
    fn top() -> usize {
        // Only the symbol's address is taken (cortex-m-rt's link.x defines it).
        core::ptr::addr_of!(_stack_start) as usize
    }

    /// Paints [`DEPTH`] bytes below the caller's stack; returns the bottom of the painted area.
    #[inline(never)]
    pub fn paint() -> usize {
        let sp = cortex_m::register::msp::read() as usize & !3;
        let end = sp - MARGIN;
        let bottom = end - DEPTH;
        let mut a = bottom;
        while a < end {
            // SAFETY: [bottom, end) lies in RAM below the live stack and is not in use.
            unsafe { write_volatile(a as *mut u32, PAINT) };
            a += 4;
        }
        bottom
    }

    /// Bytes of stack used since [`paint`] returned `bottom`, counted from the top of the stack
    /// (None: the whole painted area was used).
    pub fn high_water(bottom: usize) -> Option<usize> {
        let mut a = bottom;
        let top = top();
        while a < top {
            // SAFETY: as in `paint` (reads only).
            if unsafe { read_volatile(a as *const u32) } != PAINT {
                break;
            }
            a += 4;
        }
        if a == bottom {
            None
        } else {
            Some(top - a)
        }
    }
}

#[entry]
fn main() -> ! {
    let Some(mut cp) = cortex_m::Peripherals::take() else {
        out::exit(false)
    };
    let mut timer = Timer::new(&mut cp.SYST);
    let cal = timer.calibrate();
    uart::init();
    timer0::init();
    let painted = paint::paint();
    run(&timer, &cal, painted)
}

/// The link's state machine: parameters, `PIL_INIT`, steps, `PIL_END`.
#[inline(never)]
fn run(timer: &Timer, cal: &measure::Calibration, painted: usize) -> ! {
    // The controller, the parameter table and the last reply live in a static, not in this
    // loop's frame (LLVM gives each match arm's moves of a 3.9 KB controller their own slots).
    let Some(state) = cortex_m::singleton!(: State = State {
        params: Params {
            names: [[0; 16]; MAX_PARAMS],
            values: [0.0; MAX_PARAMS],
            len: 0,
            overflow: false,
        },
        ctrl: None,
        last: None,
        est_init: None,
        est: None,
        imu: None,
    }) else {
        out::exit(false)
    };
    let State {
        params,
        ctrl,
        last,
        est_init,
        est,
        imu,
    } = state;
    let mut painted = painted;
    let mut init_high_water: Option<usize> = None;
    // The link the host started QEMU for (its semihosting command line).
    let port = if semihost::requested() {
        match semihost::Link::open() {
            Some(l) => Port::Semihost(l),
            None => out::exit(false),
        }
    } else {
        Port::Uart
    };
    let mut link = Link {
        port,
        seq: 0,
        frame_errors: 0,
        held: 0,
        duplicates: 0,
        bytes_in: 0,
        timeouts: 0,
        timeout_us: 0,
    };
    let mut steps: u32 = 0;
    let mut raw = MAVLinkV2MessageRaw::new();
    link.send(&wire::frame(wire::ID_HELLO, 0, &[]));
    loop {
        match link.read_frame(&mut raw) {
            Frame::Param(p) => {
                let i = params.len;
                match (params.names.get_mut(i), params.values.get_mut(i)) {
                    (Some(name), Some(value)) => {
                        *name = p.param_id.into();
                        *value = p.param_value;
                        params.len += 1;
                    }
                    _ => params.overflow = true,
                }
            }
            Frame::Sensor(h) => *imu = Some(wire::parse_hil_sensor(&h)),
            Frame::Array(m) if m.kind == wire::ID_EST_INIT => *est_init = wire::parse_est_init(&m),
            Frame::Array(m) if m.kind == wire::ID_INIT => {
                let mut code = init(&m, params, ctrl);
                link.timeout_us = wire::as_int(m.data[4]).unwrap_or(0);
                *est = None;
                if let Some((cfg, m0)) = est_init.take() {
                    match Estimator::new(&cfg) {
                        Ok(mut e) => {
                            e.initialise(&m0);
                            *est = Some(e);
                        }
                        Err(_) => {
                            *ctrl = None;
                            if code == wire::READY_OK {
                                code = wire::READY_BAD_ESTIMATOR;
                            }
                        }
                    }
                }
                *imu = None;
                // The set-up's peak (parameters, `Controller::new`), then paint again for the
                // flight's.
                init_high_water = paint::high_water(painted);
                painted = paint::paint();
                let hash = ctrl
                    .as_ref()
                    .map_or(0, |c: &Controller| wire::config_hash(c.config()));
                let h = wire::hash_words(hash);
                let ok = ctrl.is_some();
                *last = None;
                steps = 0;
                let words = [
                    wire::int(u32::from(ok)),
                    wire::int(params.len as u32),
                    h[0],
                    h[1],
                    wire::int(if params.overflow {
                        wire::READY_TOO_MANY
                    } else {
                        code
                    }),
                    wire::int(cal.ticks_for_block),
                    wire::int(cal.instructions_per_tick),
                    wire::int(cal.overhead_ticks),
                    wire::int(u32::from(est.is_some())),
                ];
                params.len = 0;
                params.overflow = false;
                link.send(&wire::frame(wire::ID_READY, 0, &words));
                link.port.set_doorbell(link.timeout_us > 0);
            }
            Frame::Array(m) if m.kind == wire::ID_IN => {
                let (Some(c), Some(s)) = (ctrl.as_mut(), wire::parse_step_in(&m)) else {
                    hold(&mut link, ctrl.as_ref(), last);
                    continue;
                };
                if answer_repeat(&mut link, last, s.step) {
                    continue;
                }
                let (cmd, rep) = step(timer, c, &s, link.frame_errors);
                steps += 1;
                link.send_step(s.step, &cmd, &rep);
                *last = Some((s.step, cmd, rep));
            }
            Frame::Array(m) if m.kind == wire::ID_SENS => {
                let (Some(c), Some(e), Some(s)) =
                    (ctrl.as_mut(), est.as_mut(), wire::parse_sens_in(&m))
                else {
                    hold(&mut link, ctrl.as_ref(), last);
                    continue;
                };
                if answer_repeat(&mut link, last, s.step) {
                    continue;
                }
                // The IMU sample of this step, if its HIL_SENSOR came (else the estimator
                // propagates on its last good sample and says IMU_MISSING).
                let sample = match *imu {
                    Some((k, x)) if k == s.step => x,
                    _ => None,
                };
                let (cmd, rep) = step_sens(timer, c, e, &s, sample, link.frame_errors);
                steps += 1;
                link.send_step(s.step, &cmd, &rep);
                *last = Some((s.step, cmd, rep));
            }
            Frame::Array(m) if m.kind == wire::ID_END => {
                let hw = paint::high_water(painted);
                let words = [
                    hw.map_or(-1.0, |b| wire::int(b as u32)),
                    wire::int(link.frame_errors),
                    wire::int(link.held),
                    wire::int(steps),
                    wire::int(link.duplicates),
                    wire::int(link.bytes_in & 0x00FF_FFFF),
                    wire::int(paint::DEPTH as u32),
                    init_high_water.map_or(-1.0, |b| wire::int(b as u32)),
                    wire::int(core::mem::size_of::<Controller>() as u32),
                    wire::int(link.timeouts),
                ];
                link.send(&wire::frame(wire::ID_STATS, 0, &words));
                out::print(format_args!(
                    "{{\"item\":\"pil\",\"steps\":{},\"frame_errors\":{},\"held\":{},\"duplicates\":{},\"stack_high_water_bytes\":{}}}\n",
                    steps,
                    link.frame_errors,
                    link.held,
                    link.duplicates,
                    hw.unwrap_or(paint::DEPTH)
                ));
                out::exit(true)
            }
            Frame::Array(_) => {}
            Frame::Corrupt => {
                link.frame_errors += 1;
                if ctrl.is_some() {
                    hold(&mut link, ctrl.as_ref(), last);
                }
            }
            Frame::Timeout => {
                // The step's frame is missing: hold the last good command, flagged, counted.
                link.timeouts += 1;
                if ctrl.is_some() {
                    hold_flagged(&mut link, ctrl.as_ref(), last, wire::OUT_TIMEOUT);
                }
            }
        }
    }
}

/// The step whose `Controller::step` a profiling build brackets with the markers of
/// [`m4_window`] (`M4_WINDOW_STEP=<n> cargo build --release --bin pil`, the host's step index;
/// then a QEMU with m4-profile's plugin, benches/mcu/README.md). Unset (every other build), no
/// marker is called; a value that is not a step number fails the build.
const WINDOW_STEP: Option<u64> = step_number(option_env!("M4_WINDOW_STEP"));

/// `s` as a decimal step number, evaluated at compile time (a bad value is a build error).
const fn step_number(s: Option<&str>) -> Option<u64> {
    let Some(s) = s else { return None };
    let b = s.as_bytes();
    assert!(!b.is_empty(), "M4_WINDOW_STEP is not a step number");
    let (mut n, mut i) = (0u64, 0usize);
    while i < b.len() {
        assert!(b[i].is_ascii_digit(), "M4_WINDOW_STEP is not a step number");
        n = n * 10 + (b[i] - b'0') as u64;
        i += 1;
    }
    Some(n)
}

/// One control step: reset and told rotor effectiveness as the host asks, then `Controller::step`,
/// timed. Not inlined, so the stack it needs is below the loop's frame.
#[inline(never)]
fn step(
    timer: &Timer,
    c: &mut Controller,
    s: &wire::StepIn,
    frame_errors: u32,
) -> (Command, wire::StepReport) {
    if s.flags & wire::IN_RESET != 0 {
        c.reset();
    }
    if s.flags & wire::IN_EFFECTIVENESS != 0 {
        c.set_rotor_effectiveness(s.effectiveness);
    }
    let (n, cmd) = if WINDOW_STEP.is_some() {
        let open = WINDOW_STEP == Some(s.step);
        m4_window::bracket(open, || {
            timer.time(|| c.step(s.dt, &s.measurement, &s.reference))
        })
    } else {
        timer.time(|| c.step(s.dt, &s.measurement, &s.reference))
    };
    let rep = wire::StepReport {
        flags: 0,
        instructions: n,
        frame_errors,
        last_good: Some(s.step as u32),
        detection: c.rotor_monitor().last_detection(),
        estimate: None,
    };
    (cmd, rep)
}

/// One control step with real sensors: `Estimator::step` on the step's samples, then (armed)
/// reset and told rotor effectiveness as the host asks and `Controller::step` on the estimate,
/// each timed. Disarmed the command is the controller's safe command (the host flies zero).
#[inline(never)]
fn step_sens(
    timer: &Timer,
    c: &mut Controller,
    est: &mut Estimator,
    s: &wire::SensIn,
    imu: Option<ImuSample>,
    frame_errors: u32,
) -> (Command, wire::StepReport) {
    let frame = SensorFrame {
        imu,
        fix: s.fix,
        encoders: s.encoders,
    };
    let (ne, e) = timer.time(|| est.step(s.dt, &frame));
    if s.flags & wire::IN_RESET != 0 {
        c.reset();
    }
    if s.flags & wire::IN_EFFECTIVENESS != 0 {
        c.set_rotor_effectiveness(s.effectiveness);
    }
    let (n, cmd) = if s.flags & wire::IN_ARMED != 0 {
        timer.time(|| c.step(s.dt, &e.measurement, &s.reference))
    } else {
        (0, c.safe_command(Status::INVALID_MEASUREMENT))
    };
    let rep = wire::StepReport {
        flags: 0,
        instructions: n,
        frame_errors,
        last_good: Some(s.step as u32),
        detection: c.rotor_monitor().last_detection(),
        estimate: Some((e, ne)),
    };
    (cmd, rep)
}

/// A step frame the firmware already answered (the host resent it after a lost reply): sends
/// the stored reply again, counted as a duplicate, and says so (the step is not computed twice).
fn answer_repeat(
    link: &mut Link,
    last: &Option<(u64, Command, wire::StepReport)>,
    step: u64,
) -> bool {
    match last {
        Some((k, cmd, rep)) if *k == step => {
            link.duplicates += 1;
            link.send_step(*k, cmd, rep);
            true
        }
        _ => false,
    }
}

/// Answers a step that could not be computed with the last good command (or, before the
/// first, the controller's safe command), flagged [`wire::OUT_HELD`].
fn hold(
    link: &mut Link,
    ctrl: Option<&Controller>,
    last: &Option<(u64, Command, wire::StepReport)>,
) {
    hold_flagged(link, ctrl, last, 0);
}

/// [`hold`] with `extra` flags besides [`wire::OUT_HELD`] (the timeout's).
fn hold_flagged(
    link: &mut Link,
    ctrl: Option<&Controller>,
    last: &Option<(u64, Command, wire::StepReport)>,
    extra: u32,
) {
    link.held += 1;
    let (step, cmd, last_good, detection, estimate) = match last {
        Some((k, c, r)) => (*k + 1, *c, Some(*k as u32), r.detection, r.estimate),
        None => match ctrl {
            Some(c) => (
                0,
                c.safe_command(Status::INVALID_MEASUREMENT),
                None,
                None,
                None,
            ),
            None => return,
        },
    };
    let rep = wire::StepReport {
        flags: wire::OUT_HELD | extra,
        instructions: 0,
        frame_errors: link.frame_errors,
        last_good,
        detection,
        estimate,
    };
    link.send_step(step, &cmd, &rep);
}

/// Builds the controller of `PIL_INIT` from the parameters received into `slot`; returns the
/// error code. Not inlined:
/// its temporaries (configurations, the fuzzy systems being built) stay out of the loop's frame.
#[inline(never)]
fn init(m: &wire::Frame, params: &Params, slot: &mut Option<Controller>) -> u32 {
    *slot = None;
    let variant = wire::as_int(m.data[0])
        .and_then(|i| Variant::ALL.get(i as usize))
        .copied();
    let Some(variant) = variant else {
        return wire::READY_BAD_VARIANT;
    };
    if wire::as_int(m.data[1]) != Some(params.len as u32) {
        return wire::READY_PARAM_COUNT;
    }
    let list = (0..params.len).map(|i| {
        (
            params.name(i),
            params.values.get(i).copied().unwrap_or(f32::NAN),
        )
    });
    let Ok(cfg) = wire::apply_params(list) else {
        return wire::READY_BAD_PARAM;
    };
    match Controller::new(variant, &cfg) {
        Ok(c) => {
            *slot = Some(c);
            wire::READY_OK
        }
        Err(_) => wire::READY_BAD_CONFIG,
    }
}
