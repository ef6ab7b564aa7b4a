//! After hostile input, does the vehicle fly again? (issue 12; the open-loop half is
//! `core/tests/hostile_input.rs`.) Each variant holds a hover in the closed loop, then its
//! controller gets 2 000 steps of garbage (NaN, infinities, 1e30, f32::MAX, bad dt: the plant is
//! not stepped meanwhile, as if the sensor bus had frozen), then the loop runs on for 10 s with
//! good measurements: the run must not diverge and must be back within 0.5 m of the hover point.

use mmuav_core::controller::Variant;
use mmuav_core::signals::{Measurement, Reference};
use mmuav_sim::scenario::Scenario;
use mmuav_sim::sim::{HoldTarget, ReferenceSource, Simulation};

fn garbage(k: u64) -> (f32, Measurement, Reference) {
    let menu = [
        f32::NAN,
        f32::INFINITY,
        -1e30,
        f32::MAX,
        0.0,
        -3.0,
        1e-40,
        7.0,
    ];
    let v = |i: u64| menu[((k * 7 + i * 13) % menu.len() as u64) as usize];
    let dt = [0.001, -1.0, f32::NAN, 1e10, 0.0][(k % 5) as usize];
    let m = Measurement {
        attitude: [v(0), v(1), v(2)],
        attitude_rate: [v(3), v(4), v(5)],
        position: [v(6), v(7), v(8)],
        velocity: [v(9), v(10), v(11)],
        joint: [v(12), v(13)],
        joint_rate: [v(14), v(15)],
    };
    let r = Reference {
        position: [v(16), v(17), v(18)],
        yaw: v(19),
        ..Reference::default()
    };
    (dt, m, r)
}

#[test]
fn every_variant_flies_again_after_garbage() {
    let sc = Scenario::load(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../scenarios/scenario2-nominal.toml"
    ))
    .unwrap();
    let mut report = Vec::new();
    for v in Variant::ALL {
        let mut sim = Simulation::new(&sc, v).unwrap();
        let p0 = sim.plant().position;
        sim.set_reference(ReferenceSource::Hold(HoldTarget {
            position: p0,
            yaw: 0.0,
            joint: [0.0, 0.0],
        }));
        for _ in 0..2000 {
            sim.step();
        }
        for k in 0..2000 {
            let (dt, m, r) = garbage(k);
            let cmd = sim.controller_mut().step(dt, &m, &r);
            assert!(cmd.is_finite(), "{v}: garbage step {k}: {cmd:?}");
        }
        for _ in 0..10_000 {
            sim.step();
        }
        let p = sim.plant().position;
        let err = (0..3).map(|i| (p[i] - p0[i]).powi(2)).sum::<f64>().sqrt();
        report.push(format!(
            "{v}: diverged {:?}, error {err:.3} m",
            sim.diverged()
        ));
        assert!(sim.diverged().is_none(), "{v}: {:?}", sim.diverged());
        assert!(err < 0.5, "{v}: {err:.3} m from the hover point after 10 s");
    }
    eprintln!("{}", report.join("\n"));
}
