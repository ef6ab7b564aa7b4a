//! The skeleton of `footprint` without the core: its `llvm-size` is subtracted from
//! footprint's to give the core's flash and RAM.
#![no_std]
#![no_main]

use core::hint::black_box;

use cortex_m_rt::entry;

#[panic_handler]
fn panic(_info: &core::panic::PanicInfo) -> ! {
    loop {
        cortex_m::asm::nop();
    }
}

#[entry]
fn main() -> ! {
    loop {
        black_box(0.001f32);
    }
}
