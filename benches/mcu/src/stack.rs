//! Peak stack of a call by stack painting: fill the free stack below the current stack pointer
//! with a pattern, run the call, and find the deepest word that changed.
//!
//! No interrupt is enabled in this firmware (SysTick runs without its exception), so only the
//! measured call writes below the stack pointer while it runs.
use core::ptr::{read_volatile, write_volatile};

const PAINT: u32 = 0xC0FF_EE55;
/// Bytes painted below the stack pointer (RAM is 4 MiB; the stack starts at its top).
const DEPTH: usize = 64 * 1024;
/// Words left unpainted just below the stack pointer of this function.
const MARGIN: usize = 64;

/// Runs `f` and returns (peak stack in bytes used by the call, including the closure's frame, and
/// its result). Returns `None` for the bytes if the whole painted area was overwritten.
#[inline(never)]
pub fn peak<R>(f: impl FnOnce() -> R) -> (Option<usize>, R) {
    let sp = cortex_m::register::msp::read() as usize & !3;
    let top = sp - MARGIN;
    let bottom = top - DEPTH;
    let mut a = bottom;
    while a < top {
        // SAFETY: [bottom, top) lies in RAM below the live stack and nothing else uses it.
        unsafe { write_volatile(a as *mut u32, PAINT) };
        a += 4;
    }
    let r = core::hint::black_box(f());
    let mut a = bottom;
    while a < top {
        // SAFETY: as above.
        if unsafe { read_volatile(a as *const u32) } != PAINT {
            break;
        }
        a += 4;
    }
    let used = if a == bottom { None } else { Some(sp - a) };
    (used, r)
}
