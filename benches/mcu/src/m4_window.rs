//! Profiling markers for `/work/shared/tools/m4-profile --window m4_window_start,m4_window_end`:
//! a build that sets the profiling variable (`M4_WINDOW_ITEM` for the MCU table's firmware,
//! `M4_WINDOW_STEP` for the PIL firmware; benches/mcu/README.md) calls them around the code to
//! profile. Other builds do not call them, and the linker drops them. Shared by both firmwares
//! through `#[path]`.

static mut M4_WINDOW: u32 = 0;

/// Opens an `m4-profile` window. Different volatile stores keep the two markers from being
/// merged into one symbol.
#[inline(never)]
#[no_mangle]
pub extern "C" fn m4_window_start() {
    // SAFETY: a single-threaded firmware writes this static only here and in m4_window_end.
    unsafe { core::ptr::write_volatile(&raw mut M4_WINDOW, 1) }
}

/// Closes the window [`m4_window_start`] opened.
#[inline(never)]
#[no_mangle]
pub extern "C" fn m4_window_end() {
    // SAFETY: as in m4_window_start.
    unsafe { core::ptr::write_volatile(&raw mut M4_WINDOW, 0) }
}

/// `f()` between the two markers when `open`, with compiler fences so no work moves across
/// them; `f()` alone otherwise.
#[inline(always)]
pub fn bracket<R>(open: bool, f: impl FnOnce() -> R) -> R {
    use core::sync::atomic::{compiler_fence, Ordering};
    if open {
        m4_window_start();
    }
    compiler_fence(Ordering::SeqCst);
    let r = f();
    compiler_fence(Ordering::SeqCst);
    if open {
        m4_window_end();
    }
    r
}
