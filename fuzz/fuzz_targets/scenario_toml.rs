//! The scenario and campaign TOML parsers on arbitrary text: no panic, no hang; an accepted
//! scenario builds a simulation that takes a few steps, an accepted campaign spec draws runs.
#![no_main]

use libfuzzer_sys::fuzz_target;
use mmuav_core::controller::Variant;
use mmuav_sim::campaign::CampaignSpec;
use mmuav_sim::scenario::Scenario;
use mmuav_sim::sim::Simulation;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    if let Ok(s) = Scenario::from_toml_str(text) {
        if let Ok(mut sim) = Simulation::new(&s, Variant::Pt2fasmc) {
            for _ in 0..5 {
                sim.step();
            }
        }
    }
    if let Ok(c) = CampaignSpec::from_toml_str(text) {
        if c.validate().is_ok() {
            for i in 0..3 {
                let _ = c.draw(i);
            }
        }
    }
});
