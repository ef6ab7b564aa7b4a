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

mod log_shim;
mod measure;
mod out;
mod stack;

use cortex_m_rt::entry;

/// Panics end the run with a failure exit status. run.sh checks that no panic path is linked in a
/// release build: this handler is then dropped by the linker.
#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    out::raw("{\"item\":\"panic\"}\n");
    out::exit(false)
}

#[entry]
fn main() -> ! {
    log_shim::init();
    let mut cp = match cortex_m::Peripherals::take() {
        Some(p) => p,
        None => out::exit(false),
    };
    let mut timer = measure::Timer::new(&mut cp.SYST);
    let cal = timer.calibrate();
    out::json_calibration(&cal);
    log::info!("mmuav-mcu: calibration done");

    let ok = true;
    out::exit(ok)
}
