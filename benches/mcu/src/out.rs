//! Semihosting output without panic paths: a `fmt::Write` over the host's stdout that ignores
//! errors, JSON lines, and the exit call.
use core::fmt::{self, Write};
use cortex_m_semihosting::{debug, hio};

use crate::measure::{Calibration, Stats};

/// The host's stdout; write errors are dropped (there is nowhere to report them).
pub struct Host(Option<hio::HostStream>);

impl Host {
    /// Opens the host's stdout.
    pub fn stdout() -> Self {
        Host(hio::hstdout().ok())
    }
}

impl Write for Host {
    fn write_str(&mut self, s: &str) -> fmt::Result {
        if let Some(h) = self.0.as_mut() {
            let _ = h.write_all(s.as_bytes());
        }
        Ok(())
    }
}

/// Writes a string as it is.
pub fn raw(s: &str) {
    let _ = Host::stdout().write_str(s);
}

/// Writes formatted text.
pub fn print(args: fmt::Arguments) {
    let _ = Host::stdout().write_fmt(args);
}

/// Ends the QEMU run with exit status 0 (`ok`) or 1.
pub fn exit(ok: bool) -> ! {
    debug::exit(if ok { debug::EXIT_SUCCESS } else { debug::EXIT_FAILURE });
    #[allow(clippy::empty_loop)]
    loop {}
}

/// `{"item":"calibration",...}`.
pub fn json_calibration(c: &Calibration) {
    print(format_args!(
        "{{\"item\":\"calibration\",\"block_instructions\":{},\"block_ticks\":{},\"instructions_per_tick\":{},\"overhead_ticks\":{},\"note\":\"-icount shift=0: 1 instruction = 1 ns virtual; SysTick at 25 MHz core clock; instructions = (ticks - overhead) * instructions_per_tick; QEMU is not cycle-accurate\"}}\n",
        crate::measure::CAL_NOPS,
        c.ticks_for_block,
        c.instructions_per_tick,
        c.overhead_ticks
    ));
}

/// `{"item":NAME,"instructions":{"min":..,"median":..,"max":..},"steps":..}` plus extra fields.
pub fn json_item(name: &str, s: &Stats, extra: &str) {
    print(format_args!(
        "{{\"item\":\"{}\",\"instructions\":{{\"min\":{},\"median\":{},\"max\":{}}},\"steps\":{}{}}}\n",
        name, s.min, s.median, s.max, s.count, extra
    ));
}

/// An `f32` printed as `d.ddde±x` with integer arithmetic only (core's float formatting has
/// panic paths; this does not).
#[derive(Debug, Clone, Copy)]
pub struct Sci(pub f32);

impl fmt::Display for Sci {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let x = self.0;
        if x.is_nan() {
            return f.write_str("\"NaN\"");
        }
        if x.is_infinite() {
            return f.write_str(if x > 0.0 { "\"inf\"" } else { "\"-inf\"" });
        }
        if x == 0.0 {
            return f.write_str("0");
        }
        let neg = x < 0.0;
        let mut m = libm::fabs(f64::from(x));
        let mut e: i32 = 0;
        while m >= 10.0 {
            m /= 10.0;
            e += 1;
        }
        while m < 1.0 {
            m *= 10.0;
            e -= 1;
        }
        let mut digits = libm::round(m * 1000.0) as u32; // 1000..=10000
        if digits >= 10_000 {
            digits /= 10;
            e += 1;
        }
        let sign = if neg { "-" } else { "" };
        write!(f, "{}{}.{:03}e{}", sign, digits / 1000, digits % 1000, e)
    }
}
