//! `Controller::step` on a byte-driven sequence of inputs: the bytes choose the variant, then
//! each step's `dt`, measurement, reference and (now and then) rotor effectiveness, every f32
//! either a raw bit pattern (NaN payloads, subnormals, infinities, anything) or a plausible value.
//! Checked: no panic, every command finite, rotor forces in [0, F_max], the input flags right,
//! and sane steps afterwards are accepted (at most one numeric fault among them, which restarts
//! the state the garbage left).
#![no_main]

use arbitrary::Unstructured;
use libfuzzer_sys::fuzz_target;
use mmuav_core::controller::{Controller, ControllerConfig, Variant};
use mmuav_core::signals::{Measurement, Reference, Status};

fn scalar(u: &mut Unstructured) -> f32 {
    match u.int_in_range(0u8..=3).unwrap_or(0) {
        0 => f32::from_bits(u.arbitrary().unwrap_or(0)),
        _ => u.int_in_range(-3000i32..=3000).unwrap_or(0) as f32 * 1e-3,
    }
}

fn arr<const N: usize>(u: &mut Unstructured) -> [f32; N] {
    core::array::from_fn(|_| scalar(u))
}

fuzz_target!(|data: &[u8]| {
    let mut u = Unstructured::new(data);
    let v = Variant::ALL[u.choose_index(Variant::ALL.len()).unwrap_or(0)];
    let cfg = ControllerConfig::default();
    let f_max = cfg.physical.f_max;
    let Ok(mut c) = Controller::new(v, &cfg) else {
        return;
    };
    let mut failed = false;
    for _ in 0..64 {
        if u.is_empty() {
            break;
        }
        if u.ratio(1u8, 16).unwrap_or(false) {
            let e: [f32; 6] = arr(&mut u);
            failed = e.iter().any(|x| !(x.is_finite() && *x > 0.0));
            c.set_rotor_effectiveness(e);
        }
        let dt = scalar(&mut u);
        let m = Measurement {
            attitude: arr(&mut u),
            attitude_rate: arr(&mut u),
            position: arr(&mut u),
            velocity: arr(&mut u),
            joint: arr(&mut u),
            joint_rate: arr(&mut u),
        };
        let r = Reference {
            position: arr(&mut u),
            velocity: arr(&mut u),
            acceleration: arr(&mut u),
            yaw: scalar(&mut u),
            yaw_rate: scalar(&mut u),
            yaw_acceleration: scalar(&mut u),
            joint: arr(&mut u),
            joint_rate: arr(&mut u),
            joint_acceleration: arr(&mut u),
        };
        // the rotor monitor (issue 10) may declare a rotor failed by itself at the start of a
        // step: the flag follows the allocator's marks, the caller's and the monitor's
        let cmd = c.step(dt, &m, &r);
        let marked = c.allocator().has_failed_rotor();
        assert!(cmd.is_finite(), "{v}: non-finite command {cmd:?}");
        assert!(
            cmd.rotor_forces.iter().all(|f| (0.0..=f_max).contains(f)),
            "{v}: {:?}",
            cmd.rotor_forces
        );
        let s = cmd.status;
        assert_eq!(s.contains(Status::INVALID_DT), !(dt.is_finite() && dt > 0.0));
        assert_eq!(s.contains(Status::INVALID_MEASUREMENT), !m.is_finite());
        assert_eq!(s.contains(Status::INVALID_REFERENCE), !r.is_finite());
        assert_eq!(s.contains(Status::ROTOR_FAILED), marked);
        if failed {
            assert!(marked, "{v}: a rotor the caller marked failed is not flagged");
        }
    }
    c.set_rotor_effectiveness([1.0; 6]);
    let m = Measurement {
        position: [0.0, 0.0, 2.0],
        ..Measurement::default()
    };
    let r = Reference {
        position: [0.0, 0.0, 2.0],
        ..Reference::default()
    };
    // Recovery: a state grown huge by the garbage may overflow once more (it is then
    // restarted); after that numeric fault, none again.
    let mut faults = 0;
    for k in 0..8 {
        let cmd = c.step(0.001, &m, &r);
        assert!(cmd.is_finite());
        let input = Status::INVALID_DT.0 | Status::INVALID_MEASUREMENT.0 | Status::INVALID_REFERENCE.0;
        assert_eq!(cmd.status.0 & input, 0, "{v}: {}", cmd.status);
        if cmd.status.contains(Status::NUMERIC_FAULT) {
            faults += 1;
            assert!(faults <= 1, "{v}: a second numeric fault at sane step {k}");
        }
    }
});
