//! The core alone, for its flash and RAM figures: a firmware that builds one controller of each
//! variant and steps them forever on opaque inputs (`black_box`), with nothing else (no
//! semihosting, no logger, no trajectory). `llvm-size` of this ELF minus that of
//! `footprint_baseline` (the same skeleton without the core) is the core's footprint.
#![no_std]
#![no_main]

use core::hint::black_box;

use cortex_m_rt::entry;
use mmuav_core::controller::{Controller, Variant};
use mmuav_core::params::ControllerConfig;
use mmuav_core::signals::{Measurement, Reference};

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    loop {
        cortex_m::asm::nop();
    }
}

#[entry]
fn main() -> ! {
    let cfg = black_box(ControllerConfig::default());
    let mut ctrls = Variant::ORIGINAL.map(|v| Controller::new(v, &cfg).ok());
    loop {
        let dt = black_box(0.001f32);
        let m = black_box(Measurement::default());
        let r = black_box(Reference::default());
        for c in ctrls.iter_mut().flatten() {
            black_box(c.step(dt, &m, &r));
        }
    }
}
