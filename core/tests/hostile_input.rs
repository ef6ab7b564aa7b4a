//! Hostile input, in bulk (issue 12): over a million `Controller::step` calls, spread over every
//! variant, with measurements, references, `dt` and rotor effectiveness drawn from the values a
//! broken sensor, a confused caller or an attacker sends: NaN, +-inf, subnormals, +-1e30,
//! `f32::MAX`, sign flips, zeros, negative, zero and huge `dt`, mixed with plausible values.
//!
//! Every step: no panic, every command field finite, rotor forces in `[0, F_max]` and zero on a
//! rotor marked failed, and the input flags exactly right (`INVALID_DT` iff `dt` is not finite
//! and positive, `INVALID_MEASUREMENT` / `INVALID_REFERENCE` iff a component is not finite,
//! `ROTOR_FAILED` iff some effectiveness is 0, negative or not finite). After each hostile
//! sequence, with the rotors healthy again, sane hover steps are accepted: input flags clear at
//! once, no numeric fault from the third sane step on. (Whether the vehicle then flies again,
//! with the plant answering, is `host-sim/tests/hostile_recovery.rs`.)
//!
//! The draws come from a fixed SplitMix64 stream, so a failure names a reproducible step.

use mmuav_core::controller::{Controller, ControllerConfig, Variant};
use mmuav_core::signals::{Measurement, Reference, Status};

/// Total steps over all variants (the issue asks for at least 10^6).
const TOTAL_STEPS: usize = 1_048_576;
/// Steps of one hostile sequence before the recovery check.
const SEQUENCE: usize = 4096;
/// Sane steps of each recovery check.
const RECOVERY: usize = 200;

struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn unit(&mut self) -> f32 {
        (self.next() >> 40) as f32 / (1u64 << 24) as f32
    }
    fn plausible(&mut self, scale: f32) -> f32 {
        (2.0 * self.unit() - 1.0) * scale
    }
    /// A value from the hostile menu, or a plausible one of size `scale`.
    fn hostile(&mut self, scale: f32) -> f32 {
        match self.below(16) {
            0 => f32::NAN,
            1 => f32::INFINITY,
            2 => f32::NEG_INFINITY,
            3 => 1e-40,                    // subnormal
            4 => -f32::MIN_POSITIVE / 4.0, // negative subnormal
            5 => 1e30,
            6 => -1e30,
            7 => f32::MAX,
            8 => f32::MIN,
            9 => 0.0,
            10 => -0.0,
            11 => -self.plausible(scale) * 1e3, // sign flip, far off
            12 => f32::from_bits(self.next() as u32), // any bit pattern
            _ => self.plausible(scale),
        }
    }
    /// Per field: hostile with probability 1/`rarity`, else plausible.
    fn field(&mut self, scale: f32, rarity: u64) -> f32 {
        if self.below(rarity) == 0 {
            self.hostile(scale)
        } else {
            self.plausible(scale)
        }
    }
}

fn measurement(rng: &mut Rng, rarity: u64) -> Measurement {
    let mut f = |s: f32| rng.field(s, rarity);
    Measurement {
        attitude: [f(0.5), f(0.5), f(3.0)],
        attitude_rate: [f(2.0), f(2.0), f(2.0)],
        position: [f(5.0), f(5.0), f(5.0) + 5.0],
        velocity: [f(2.0), f(2.0), f(2.0)],
        joint: [f(1.0), f(1.0)],
        joint_rate: [f(1.0), f(1.0)],
    }
}

fn reference(rng: &mut Rng, rarity: u64) -> Reference {
    let mut f = |s: f32| rng.field(s, rarity);
    Reference {
        position: [f(5.0), f(5.0), f(5.0) + 5.0],
        velocity: [f(1.0), f(1.0), f(1.0)],
        acceleration: [f(1.0), f(1.0), f(1.0)],
        yaw: f(3.0),
        yaw_rate: f(1.0),
        yaw_acceleration: f(1.0),
        joint: [f(1.0), f(1.0)],
        joint_rate: [f(1.0), f(1.0)],
        joint_acceleration: [f(1.0), f(1.0)],
    }
}

fn dt(rng: &mut Rng) -> f32 {
    match rng.below(12) {
        0 => 0.0,
        1 => -0.001,
        2 => -1e30,
        3 => f32::NAN,
        4 => f32::INFINITY,
        5 => 1e10,     // huge but valid
        6 => f32::MAX, // huge but valid
        7 => 1e-45,    // smallest subnormal
        8 => 3.0,      // a stalled loop
        _ => 1e-4 + rng.unit() * 0.02,
    }
}

fn effectiveness(rng: &mut Rng) -> [f32; 6] {
    let mut e = [1.0f32; 6];
    for v in &mut e {
        *v = match rng.below(10) {
            0 => f32::NAN,
            1 => 0.0,
            2 => -1.0,
            3 => 7.0,
            4 => 1e-40,
            5 => f32::NEG_INFINITY,
            6 => rng.unit(),
            _ => 1.0,
        };
    }
    e
}

fn failed(e: &[f32; 6]) -> bool {
    e.iter().any(|v| !(v.is_finite() && *v > 0.0))
}

const INPUT_FLAGS: u16 =
    Status::INVALID_DT.0 | Status::INVALID_MEASUREMENT.0 | Status::INVALID_REFERENCE.0;

#[test]
fn a_million_hostile_steps_never_break_the_controller() {
    let cfg = ControllerConfig::default();
    let f_max = cfg.physical.f_max;
    let mut rng = Rng(0x6d6d_7561_7631_3200);
    let per_variant = TOTAL_STEPS / Variant::ALL.len();
    let mut steps = 0usize;
    let mut flagged = [0usize; 4];
    for v in Variant::ALL {
        let mut c = Controller::new(v, &cfg).unwrap();
        let mut done = 0;
        let mut seq = 0;
        while done < per_variant {
            // a sequence: mostly broken (rarity 2..8 per field), effectiveness redrawn now and then
            let mut eff = effectiveness(&mut rng);
            c.set_rotor_effectiveness(eff);
            for k in 0..SEQUENCE {
                if rng.below(512) == 0 {
                    eff = effectiveness(&mut rng);
                    c.set_rotor_effectiveness(eff);
                }
                let rarity = 2 + rng.below(7);
                let d = dt(&mut rng);
                let m = measurement(&mut rng, rarity);
                let r = reference(&mut rng, rarity);
                let cmd = c.step(d, &m, &r);
                let at = format!("{v} sequence {seq} step {k}");
                assert!(cmd.is_finite(), "{at}: non-finite command {cmd:?}");
                for (i, f) in cmd.rotor_forces.iter().enumerate() {
                    assert!((0.0..=f_max).contains(f), "{at}: rotor {i} force {f}");
                    if !(eff[i].is_finite() && eff[i] > 0.0) {
                        assert_eq!(*f, 0.0, "{at}: failed rotor {i} got {f}");
                    }
                }
                let s = cmd.status;
                assert_eq!(
                    s.contains(Status::INVALID_DT),
                    !(d.is_finite() && d > 0.0),
                    "{at}: dt {d}: {s}"
                );
                assert_eq!(
                    s.contains(Status::INVALID_MEASUREMENT),
                    !m.is_finite(),
                    "{at}: {m:?}: {s}"
                );
                assert_eq!(
                    s.contains(Status::INVALID_REFERENCE),
                    !r.is_finite(),
                    "{at}: {r:?}: {s}"
                );
                // the rotor monitor may declare a rotor failed by itself: the flag follows the
                // allocator's marks (the caller's and the monitor's); a caller's mark is flagged
                assert_eq!(
                    s.contains(Status::ROTOR_FAILED),
                    c.allocator().has_failed_rotor(),
                    "{at}: {eff:?}: {s}"
                );
                if failed(&eff) {
                    assert!(s.contains(Status::ROTOR_FAILED), "{at}: {eff:?}: {s}");
                }
                for (j, flag) in [
                    Status::INVALID_DT,
                    Status::INVALID_MEASUREMENT,
                    Status::INVALID_REFERENCE,
                    Status::NUMERIC_FAULT,
                ]
                .iter()
                .enumerate()
                {
                    flagged[j] += s.contains(*flag) as usize;
                }
            }
            // recovery: healthy rotors, a steady hover measured exactly
            c.set_rotor_effectiveness([1.0; 6]);
            let m = Measurement {
                position: [0.0, 0.0, 2.0],
                ..Measurement::default()
            };
            let r = Reference {
                position: [0.0, 0.0, 2.0],
                ..Reference::default()
            };
            for k in 0..RECOVERY {
                let cmd = c.step(0.001, &m, &r);
                let at = format!("{v} recovery after sequence {seq}, step {k}");
                assert!(cmd.is_finite(), "{at}: {cmd:?}");
                assert_eq!(cmd.status.0 & INPUT_FLAGS, 0, "{at}: {}", cmd.status);
                // The first two sane steps may still overflow on the state the garbage left (an
                // observer estimate grown to ~1e38 by f32::MAX rates is used once, overflows in its
                // update, and the fault restarts the filters and observers); from the third on,
                // none may.
                if k >= 2 {
                    assert!(
                        !cmd.status.contains(Status::NUMERIC_FAULT),
                        "{at}: {}",
                        cmd.status
                    );
                }
                assert!(
                    !cmd.status.contains(Status::ROTOR_FAILED),
                    "{at}: {}",
                    cmd.status
                );
            }
            done += SEQUENCE + RECOVERY;
            steps += SEQUENCE + RECOVERY;
            seq += 1;
        }
    }
    assert!(steps >= 1_000_000, "{steps} steps");
    // the draws did exercise every input check
    for (j, n) in flagged.iter().enumerate().take(3) {
        assert!(*n > 10_000, "flag {j} raised only {n} times");
    }
    eprintln!(
        "{steps} steps; flagged: dt {}, measurement {}, reference {}, numeric fault {}",
        flagged[0], flagged[1], flagged[2], flagged[3]
    );
}
