//! The SITL run loop: receive, step the vehicle to keep pace with the wall clock, stream.
//!
//! Pacing: simulation time follows `speed x wall time` from an anchor. The loop never lets a
//! flood of datagrams starve the simulation: it reads at most [`MAX_DATAGRAMS_PER_TICK`] per link
//! per tick (about 1 ms), the rest waits in the socket buffer (or is dropped by the OS). If the
//! simulation falls behind by more than [`MAX_LAG`] of wall time (a slow machine, a stop in a
//! debugger), the backlog is dropped and the anchor moves (counted as a lag reset) instead of
//! racing to catch up.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use crate::gateway::Gateway;
use crate::link::Link;
use crate::tlog::Tlog;
use crate::vehicle::Vehicle;

/// Datagrams read per link per loop tick.
pub const MAX_DATAGRAMS_PER_TICK: usize = 64;
/// Wall-clock lag after which the pacing re-anchors.
pub const MAX_LAG: Duration = Duration::from_millis(250);
/// Wall time spent stepping per tick at `--speed max`.
const MAX_SPEED_SLICE: Duration = Duration::from_millis(2);

/// How fast simulation time runs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Speed {
    /// `x` times real time.
    Factor(f64),
    /// As fast as the machine steps (streams keep their wall-clock rates).
    Max,
}

impl Speed {
    /// Parses `X` (a positive number, at most 1000) or `max`.
    pub fn parse(s: &str) -> Result<Self, String> {
        if s.eq_ignore_ascii_case("max") {
            return Ok(Self::Max);
        }
        match s.parse::<f64>() {
            Ok(x) if x.is_finite() && x > 0.0 && x <= 1000.0 => Ok(Self::Factor(x)),
            _ => Err(format!(
                "speed `{s}`: expected a number in (0, 1000] or `max`"
            )),
        }
    }
}

/// What a run did.
#[derive(Debug, Clone, Copy, Default)]
pub struct RunReport {
    /// Simulation time at the end, s.
    pub sim_time: f64,
    /// Wall time, s.
    pub wall_time: f64,
    /// Control steps taken.
    pub steps: u64,
    /// Times the pacing dropped a backlog.
    pub lag_resets: u64,
    /// Datagrams sent.
    pub sent: u64,
    /// Control steps run more than [`DEADLINE_PERIODS`] control periods after their real-time
    /// due time (paced runs only).
    pub deadline_misses: u64,
    /// The latest a control step ran after its due time, s (paced runs only).
    pub max_lateness_s: f64,
}

/// A paced control step that runs more than this many control periods after its due time
/// counts as a missed deadline. The loop sleeps up to 1 ms between ticks and then catches up
/// in a batch, so one period of lateness is the pacing itself, not a miss.
pub const DEADLINE_PERIODS: f64 = 2.0;

/// Runs until `stop` is set or `until` seconds of simulation time have passed.
pub fn run<V: Vehicle>(
    v: &mut V,
    gw: &mut Gateway,
    links: &mut [Link],
    speed: Speed,
    until: Option<f64>,
    stop: &AtomicBool,
) -> RunReport {
    run_logged(v, gw, links, speed, until, stop, None)
}

/// [`run`], also writing every frame sent to `log`.
pub fn run_logged<V: Vehicle>(
    v: &mut V,
    gw: &mut Gateway,
    links: &mut [Link],
    speed: Speed,
    until: Option<f64>,
    stop: &AtomicBool,
    mut log: Option<&mut Tlog>,
) -> RunReport {
    let start = Instant::now();
    let mut report = RunReport::default();
    let dt = v.dt();
    let mut anchor_wall = Duration::ZERO;
    let mut anchor_sim = v.state().time;
    let mut buf = vec![0u8; 65_536];
    let mut halted = v.halted().is_some();
    let mut broadcast = |links: &mut [Link], frames: Vec<Vec<u8>>, now, report: &mut RunReport| {
        for f in &frames {
            for l in links.iter_mut() {
                l.send(f, now);
            }
            if let Some(log) = log.as_deref_mut() {
                log.write(f);
            }
            report.sent += 1;
        }
    };
    while !stop.load(Ordering::Relaxed) {
        let now = start.elapsed();
        for i in 0..links.len() {
            for _ in 0..MAX_DATAGRAMS_PER_TICK {
                let Some(n) = links[i].try_recv(&mut buf, now) else {
                    break;
                };
                let frames = gw.handle_datagram(v, &buf[..n], now);
                broadcast(links, frames, now, &mut report);
            }
        }
        let mut time = v.state().time;
        match speed {
            Speed::Factor(x) => {
                let target = anchor_sim + (now - anchor_wall).as_secs_f64() * x;
                let deadline = Instant::now() + Duration::from_millis(20);
                while time + 0.5 * dt <= target && Instant::now() < deadline && !halted {
                    // due at the wall time where the pacing line reaches this step's start
                    let late = (now - anchor_wall).as_secs_f64() - (time - anchor_sim) / x;
                    if late > DEADLINE_PERIODS * dt / x {
                        report.deadline_misses += 1;
                    }
                    report.max_lateness_s = report.max_lateness_s.max(late);
                    v.step();
                    report.steps += 1;
                    time = v.state().time;
                    halted = v.halted().is_some();
                }
                if halted {
                    // Time stands still; keep serving the links.
                    anchor_sim = time;
                    anchor_wall = now;
                } else if (target - time) / x > MAX_LAG.as_secs_f64() {
                    report.lag_resets += 1;
                    log::warn!(
                        "simulation {:.3} s behind the wall clock: dropping the backlog",
                        (target - time) / x
                    );
                    anchor_sim = time;
                    anchor_wall = now;
                }
            }
            Speed::Max => {
                let slice_end = Instant::now() + MAX_SPEED_SLICE;
                while Instant::now() < slice_end && !halted {
                    halted = v.halted().is_some();
                    for _ in 0..8 {
                        v.step();
                        report.steps += 1;
                    }
                }
                time = v.state().time;
            }
        }
        let frames = gw.poll(v, now);
        broadcast(links, frames, now, &mut report);
        if until.is_some_and(|u| time >= u) {
            break;
        }
        if halted {
            std::thread::sleep(Duration::from_millis(1));
        } else if let Speed::Factor(x) = speed {
            let next_step =
                anchor_wall + Duration::from_secs_f64(((time + dt - anchor_sim) / x).max(0.0));
            let next = gw.next_due().map_or(next_step, |d| d.min(next_step));
            let wait = next
                .saturating_sub(start.elapsed())
                .min(Duration::from_millis(1));
            if !wait.is_zero() {
                std::thread::sleep(wait);
            }
        }
    }
    report.sim_time = v.state().time;
    report.wall_time = start.elapsed().as_secs_f64();
    report
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn speed_parsing() {
        assert_eq!(Speed::parse("max").unwrap(), Speed::Max);
        assert_eq!(Speed::parse("2.5").unwrap(), Speed::Factor(2.5));
        for bad in ["0", "-1", "nan", "inf", "fast", "1e9"] {
            assert!(Speed::parse(bad).is_err(), "{bad}");
        }
    }
}
