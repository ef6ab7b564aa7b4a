//! Property tests of the core's promise to its callers: whatever comes in (NaN, infinities,
//! absurd magnitudes, a bad `dt`, failed or NaN rotor effectiveness) `Controller::step` returns
//! a finite command with rotor forces inside `[0, F_max]`, flags what was wrong, and a good step
//! after any sequence of bad ones is again finite and unflagged on the input side. The rotor
//! allocation alone: any finite `U` gives bounded forces whose forward map is what it reports.

use mmuav_core::allocation::RotorAllocator;
use mmuav_core::controller::{Controller, ControllerConfig, Variant};
use mmuav_core::params::PhysicalParams;
use mmuav_core::signals::{Measurement, Reference, Status};
use proptest::prelude::*;

/// A scalar a sensor or a caller might send: mostly plausible, sometimes absurd or non-finite.
///
/// Boxed, like [`measurement`] and [`reference`]: unboxed, the nested strategy types build
/// their value trees in stack frames that overflow a test thread's 2 MiB in the unoptimised
/// (dev) profile, inside proptest, before the controller runs at all.
fn scalar() -> BoxedStrategy<f32> {
    prop_oneof![
        6 => -3.0f32..3.0,
        2 => -1e4f32..1e4,
        1 => prop_oneof![Just(1e30f32), Just(-1e30), Just(f32::MAX), Just(f32::MIN)],
        1 => prop_oneof![Just(f32::NAN), Just(f32::INFINITY), Just(f32::NEG_INFINITY)],
        1 => prop_oneof![Just(0.0f32), Just(-0.0), Just(f32::MIN_POSITIVE), Just(1e-38)],
    ]
    .boxed()
}

fn arr<const N: usize>() -> BoxedStrategy<[f32; N]> {
    proptest::array::uniform(scalar()).boxed()
}

fn measurement() -> BoxedStrategy<Measurement> {
    (
        arr::<3>(),
        arr::<3>(),
        arr::<3>(),
        arr::<3>(),
        arr::<2>(),
        arr::<2>(),
    )
        .prop_map(
            |(attitude, attitude_rate, position, velocity, joint, joint_rate)| Measurement {
                attitude,
                attitude_rate,
                position,
                velocity,
                joint,
                joint_rate,
            },
        )
        .boxed()
}

fn reference() -> BoxedStrategy<Reference> {
    (
        (arr::<3>(), arr::<3>(), arr::<3>()),
        (scalar(), scalar(), scalar()),
        (arr::<2>(), arr::<2>(), arr::<2>()),
    )
        .prop_map(
            |(
                (position, velocity, acceleration),
                (yaw, yaw_rate, yaw_acceleration),
                (joint, joint_rate, joint_acceleration),
            )| Reference {
                position,
                velocity,
                acceleration,
                yaw,
                yaw_rate,
                yaw_acceleration,
                joint,
                joint_rate,
                joint_acceleration,
            },
        )
        .boxed()
}

fn dt() -> impl Strategy<Value = f32> {
    prop_oneof![
        8 => 1e-4f32..0.02,
        1 => prop_oneof![Just(0.0f32), Just(-0.01), Just(f32::NAN), Just(f32::INFINITY)],
        1 => prop_oneof![Just(1e-30f32), Just(10.0), Just(1e10)],
    ]
}

fn effectiveness() -> impl Strategy<Value = [f32; 6]> {
    proptest::array::uniform(prop_oneof![
        6 => Just(1.0f32),
        2 => 0.0f32..1.0,
        1 => Just(0.0f32),
        1 => prop_oneof![Just(f32::NAN), Just(-1.0f32), Just(7.0)],
    ])
}

fn variant() -> impl Strategy<Value = Variant> {
    proptest::sample::select(Variant::ALL.to_vec())
}

fn hover() -> (Measurement, Reference) {
    (
        Measurement {
            position: [0.0, 0.0, 1.0],
            ..Measurement::default()
        },
        Reference {
            position: [0.0, 0.0, 1.0],
            ..Reference::default()
        },
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    #[test]
    fn step_is_finite_bounded_and_flags_bad_input(
        v in variant(),
        eff in effectiveness(),
        steps in proptest::collection::vec((dt(), measurement(), reference()), 1..24),
    ) {
        let cfg = ControllerConfig::default();
        let f_max = cfg.physical.f_max;
        let mut c = Controller::new(v, &cfg).unwrap();
        c.set_rotor_effectiveness(eff);
        for (k, (dt, m, r)) in steps.iter().enumerate() {
            let cmd = c.step(*dt, m, r);
            prop_assert!(cmd.is_finite(), "{v} step {k}: non-finite command {cmd:?}");
            prop_assert!(
                cmd.rotor_forces.iter().all(|f| (0.0..=f_max).contains(f)),
                "{v} step {k}: rotor forces {:?} outside [0, {f_max}]", cmd.rotor_forces
            );
            if !(dt.is_finite() && *dt > 0.0) {
                prop_assert!(cmd.status.contains(Status::INVALID_DT), "{v}: dt {dt}: {}", cmd.status);
            }
            if !m.is_finite() {
                prop_assert!(cmd.status.contains(Status::INVALID_MEASUREMENT), "{v}: {}", cmd.status);
            }
            if !r.is_finite() {
                prop_assert!(cmd.status.contains(Status::INVALID_REFERENCE), "{v}: {}", cmd.status);
            }
        }
        // Whatever came before, a valid hover step is accepted and finite.
        let (m, r) = hover();
        let cmd = c.step(0.001, &m, &r);
        prop_assert!(cmd.is_finite(), "{v}: {cmd:?}");
        let input_flags = Status::INVALID_DT.0 | Status::INVALID_MEASUREMENT.0
            | Status::INVALID_REFERENCE.0;
        prop_assert_eq!(cmd.status.0 & input_flags, 0, "{}: {}", v, cmd.status);
    }

    #[test]
    fn allocation_is_bounded_and_reports_what_it_delivers(
        u in proptest::array::uniform4(-1e4f32..1e4),
        eff in effectiveness(),
    ) {
        let p = PhysicalParams::default();
        let mut al = RotorAllocator::new(&p);
        al.set_effectiveness(eff);
        let a = al.allocate(&u);
        prop_assert!(a.forces.iter().all(|f| (0.0..=p.f_max).contains(f)), "{:?}", a.forces);
        let fwd = al.forward(&a.forces);
        for r in 0..4 {
            prop_assert!(a.achieved[r].is_finite() && a.unallocated[r].is_finite());
            prop_assert!((a.achieved[r] - fwd[r]).abs() <= 1e-4 * (1.0 + fwd[r].abs()));
            prop_assert!((u[r] - a.achieved[r] - a.unallocated[r]).abs() <= 1e-3 * (1.0 + u[r].abs()));
        }
        for (i, e) in al.effectiveness().iter().enumerate() {
            if *e == 0.0 {
                prop_assert_eq!(a.forces[i], 0.0, "failed rotor {} got force", i);
            }
        }
    }
}
