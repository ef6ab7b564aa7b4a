//! `export-trajectory`: records the inputs of a closed-loop run as the table the MCU firmware
//! replays.
//!
//! Runs the scenario (default Scenario 2 with its faults) in closed loop with one controller and
//! keeps the inputs that controller saw at every `every`-th control step: `dt * every`, the
//! measurement and the reference. Writes them in the layout of `benches/mcu/src/trajectory.rs`
//! (shared with the firmware through `#[path]`) and reads the file back with the firmware's own
//! reader. The firmware's build script replays these inputs through the host build of the core
//! to get the commands the target must reproduce (see benches/mcu/build.rs).

use std::path::PathBuf;

use mmuav_core::controller::Variant;
use mmuav_sim::scenario::Scenario;
use mmuav_sim::sim::Simulation;

#[allow(dead_code)]
#[path = "../../benches/mcu/src/trajectory.rs"]
mod trajectory;

use trajectory::{header, input_words, word_bytes, Input, Trajectory, INPUT_WORDS, MAGIC_INPUTS};

/// Arguments of `mmuav-sim export-trajectory`.
#[derive(Debug, clap::Args)]
pub struct ExportArgs {
    /// Scenario of the closed-loop run (TOML).
    #[arg(long, default_value = "scenarios/scenario2.toml")]
    pub scenario: PathBuf,
    /// Controller flying the closed-loop run: csmc, adaptive-t2, pt2fasmc, pt2fasmc-type1.
    #[arg(long, default_value = "pt2fasmc")]
    pub controller: String,
    /// Keep every N-th control step (the stored dt is N control periods).
    #[arg(long, default_value_t = 10)]
    pub every: usize,
    /// Number of stored steps.
    #[arg(long, default_value_t = 2500)]
    pub steps: usize,
    /// Output file.
    #[arg(long, default_value = "benches/mcu/data/trajectory.bin")]
    pub out: PathBuf,
}

/// Runs the closed loop and keeps the controller's inputs at every `every`-th step.
fn closed_loop_inputs(
    scenario: &Scenario,
    variant: Variant,
    every: usize,
    steps: usize,
) -> Result<Vec<Input>, String> {
    let mut sim = Simulation::new(scenario, variant).map_err(|e| e.to_string())?;
    let dt = (sim.dt() * every as f64) as f32;
    let mut inputs = Vec::with_capacity(steps);
    let mut k = 0usize;
    while inputs.len() < steps {
        // The state the controller measures at this step (without the scenario's sensor noise,
        // which the simulator draws inside `step`).
        let measurement = sim.measurement();
        let rec = sim.step();
        if k % every == 0 {
            inputs.push(Input {
                dt,
                measurement,
                reference: rec.reference.to_core(),
            });
        }
        k += 1;
        if let Some(why) = sim.diverged() {
            return Err(format!(
                "closed-loop run diverged at t = {:.3} s after {} stored steps: {why}",
                sim.time(),
                inputs.len()
            ));
        }
    }
    Ok(inputs)
}

/// The inputs table: header, then one record per step.
fn encode(inputs: &[Input]) -> Result<Vec<u8>, String> {
    let steps = u32::try_from(inputs.len()).map_err(|_| "too many steps".to_string())?;
    let mut out = header(&MAGIC_INPUTS, steps, 0).to_vec();
    for i in inputs {
        out.extend_from_slice(&word_bytes::<INPUT_WORDS, { INPUT_WORDS * 4 }>(
            &input_words(i),
        ));
    }
    Ok(out)
}

/// `mmuav-sim export-trajectory`.
pub fn export(a: ExportArgs) -> Result<(), String> {
    if a.every == 0 || a.steps < 2 {
        return Err("--every must be at least 1 and --steps at least 2".into());
    }
    let variant: Variant = a
        .controller
        .parse()
        .map_err(|_| format!("unknown controller {:?}", a.controller))?;
    let scenario =
        Scenario::load(&a.scenario).map_err(|e| format!("{}: {e}", a.scenario.display()))?;
    let inputs = closed_loop_inputs(&scenario, variant, a.every, a.steps)?;
    let bytes = encode(&inputs)?;
    let t =
        Trajectory::parse(&bytes).map_err(|e| format!("written table does not read back: {e}"))?;
    if t.len() != inputs.len() || t.step(t.len() - 1).is_none() {
        return Err("written table does not read back".into());
    }
    if let Some(dir) = a.out.parent() {
        std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    }
    std::fs::write(&a.out, &bytes).map_err(|e| format!("{}: {e}", a.out.display()))?;
    println!(
        "wrote {} steps ({} bytes, dt = {} s) of {} on {} to {}",
        t.len(),
        bytes.len(),
        inputs[0].dt,
        variant.name(),
        a.scenario.display(),
        a.out.display()
    );
    Ok(())
}
