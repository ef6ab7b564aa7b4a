//! SysTick timing under `qemu-system-arm -icount shift=0`, and min/median/max statistics.
//!
//! SysTick counts down from `0x00FF_FFFF` at the core clock (mps2-an386: 25 MHz). With
//! `-icount shift=0` QEMU's virtual clock advances 2^0 = 1 ns per instruction, so one SysTick
//! tick is 1e9 / 25e6 = 40 instructions. [`Timer::calibrate`] measures that ratio on a block of
//! [`CAL_NOPS`] `nop`s instead of assuming it, and [`Timer::time`] subtracts the cost of an empty
//! measurement. The resolution is one tick (about 40 instructions).
use core::sync::atomic::{compiler_fence, Ordering};
use cortex_m::peripheral::{syst::SystClkSource, SYST};

/// Length of the calibration block (instructions).
pub const CAL_NOPS: u32 = 4_000;
const RELOAD: u32 = 0x00FF_FFFF;

/// The measured conversion from SysTick ticks to instructions.
#[derive(Debug, Clone, Copy)]
pub struct Calibration {
    /// Ticks counted over [`CAL_NOPS`] `nop`s.
    pub ticks_for_block: u32,
    /// Instructions per tick, rounded: CAL_NOPS / ticks_for_block.
    pub instructions_per_tick: u32,
    /// Ticks of an empty measurement (subtracted from every sample).
    pub overhead_ticks: u32,
}

/// SysTick as a free-running down-counter.
pub struct Timer {
    cal: Calibration,
}

#[inline(always)]
fn now() -> u32 {
    compiler_fence(Ordering::SeqCst);
    let v = SYST::get_current();
    compiler_fence(Ordering::SeqCst);
    v
}

#[inline(always)]
fn elapsed(start: u32, end: u32) -> u32 {
    start.wrapping_sub(end) & RELOAD
}

#[inline(never)]
fn nop_block() {
    // SAFETY-free asm: 4 000 `nop`s, nothing else (no memory, no registers).
    unsafe {
        core::arch::asm!(".rept 4000", "nop", ".endr", options(nomem, nostack, preserves_flags));
    }
}

impl Timer {
    /// Starts SysTick on the core clock, free running over its full 24-bit range.
    pub fn new(syst: &mut SYST) -> Self {
        syst.set_clock_source(SystClkSource::Core);
        syst.set_reload(RELOAD);
        syst.clear_current();
        syst.enable_counter();
        Timer {
            cal: Calibration { ticks_for_block: 0, instructions_per_tick: 1, overhead_ticks: 0 },
        }
    }

    /// Measures instructions per tick and the overhead of an empty measurement.
    pub fn calibrate(&mut self) -> Calibration {
        let mut best = u32::MAX;
        for _ in 0..5 {
            let s = now();
            nop_block();
            let e = now();
            best = best.min(elapsed(s, e));
        }
        let mut over = u32::MAX;
        for _ in 0..16 {
            let s = now();
            let e = now();
            over = over.min(elapsed(s, e));
        }
        let per = if best == 0 { 1 } else { (CAL_NOPS + best / 2) / best };
        self.cal = Calibration { ticks_for_block: best, instructions_per_tick: per, overhead_ticks: over };
        self.cal
    }

    /// Runs `f` once and returns (instructions, result).
    #[inline(always)]
    pub fn time<R>(&self, f: impl FnOnce() -> R) -> (u32, R) {
        let s = now();
        let r = core::hint::black_box(f());
        let e = now();
        let t = elapsed(s, e).saturating_sub(self.cal.overhead_ticks);
        (t.saturating_mul(self.cal.instructions_per_tick), r)
    }
}

/// Instruction counts of one measured item (at most CAP samples kept, all counted in min/max).
pub struct Samples<const CAP: usize> {
    v: [u32; CAP],
    len: usize,
    count: u32,
    min: u32,
    max: u32,
}

/// min/median/max of a [`Samples`].
#[derive(Debug, Clone, Copy)]
pub struct Stats {
    /// Fewest instructions of one call.
    pub min: u32,
    /// Median over the kept samples.
    pub median: u32,
    /// Most instructions of one call.
    pub max: u32,
    /// Number of calls measured.
    pub count: u32,
}

impl<const CAP: usize> Samples<CAP> {
    /// No samples yet.
    pub const fn new() -> Self {
        Samples { v: [0; CAP], len: 0, count: 0, min: u32::MAX, max: 0 }
    }

    /// Adds one sample.
    pub fn push(&mut self, x: u32) {
        if let Some(slot) = self.v.get_mut(self.len) {
            *slot = x;
            self.len += 1;
        }
        self.count += 1;
        self.min = self.min.min(x);
        self.max = self.max.max(x);
    }

    /// Sorts the kept samples (insertion sort: no panic path) and returns the statistics.
    pub fn stats(&mut self) -> Stats {
        let n = self.len.min(CAP);
        let v = &mut self.v[..n];
        for i in 1..v.len() {
            let mut j = i;
            while j > 0 && v[j - 1] > v[j] {
                v.swap(j - 1, j);
                j -= 1;
            }
        }
        let median = v.get(v.len() / 2).copied().unwrap_or(0);
        Stats { min: if self.count == 0 { 0 } else { self.min }, median, max: self.max, count: self.count }
    }
}
