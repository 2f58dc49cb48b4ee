//! Resolve a scenario into a [`RunPlan`] with all three libraries at hand, validating every library section by
//! calling its library's parser, before any process starts.

use std::path::Path;

use anyhow::{Context, Result, bail};
use nalgebra::Vector3;
use nuri_protocol::Scenario;
use nuri_protocol::plan::RunPlan;

use super::cores::{controller_adapter::ControllerAdapter, dynamics_adapter::initial_state};

fn section(scenario: &Scenario, name: &str) -> toml::Table {
    scenario.section(name).cloned().unwrap_or_default()
}

/// The wing file's `[mass]` (`total`, `thickness`) as the scenario's `[mass]` keys, for scenarios without one.
fn wing_mass(model: &aero::AeroModel) -> toml::Table {
    let mut t = toml::Table::new();
    for (k, v) in model.mass_table() {
        let key = match k.as_str() {
            "total" => "mass_kg",
            "thickness" => "plate_thickness_m",
            other => other,
        };
        t.insert(key.to_string(), v.clone());
    }
    t
}

/// Everything a run needs that more than one library takes part in; errors name the file and the field.
pub fn resolve(scenario: &Scenario, output_dir: &Path) -> Result<RunPlan> {
    let file = scenario.path.display().to_string();
    let dyn_err = |e: dynamics::DynamicsError| anyhow::anyhow!("scenario {file}: {e}");
    // [mass]: the scenario's, else the wing file's.
    let scenario_mass = match scenario.section("mass") {
        Some(t) => Some(dynamics::config::parse_mass(t).map_err(dyn_err)?),
        None => None,
    };
    let cg = scenario_mass.as_ref().and_then(|m| m.cg_vlm_m);
    let opts = aero::LoadOptions::from_table(scenario.section("aero"), &scenario.path)
        .map_err(|e| anyhow::anyhow!("{e}"))?
        .with_cg(cg);
    let model = aero::AeroModel::load(&scenario.wing, &opts).map_err(|e| anyhow::anyhow!("{e}"))?;
    let mass_cfg = match scenario_mass {
        Some(m) => m,
        None => dynamics::config::parse_mass(&wing_mass(&model)).map_err(|e| {
            anyhow::anyhow!(
                "scenario {file} has no [mass], and the wing file {}'s [mass] is not usable: {e}",
                scenario.wing.display()
            )
        })?,
    };
    let quads = model.panel_quads_body();
    let mass = mass_cfg.mass_properties(Some(&quads)).map_err(dyn_err)?;
    let env = dynamics::config::parse_environment(&section(scenario, "environment"))
        .and_then(|c| c.environment())
        .map_err(dyn_err)?;
    dynamics::config::parse_integrator(&section(scenario, "integrator"))
        .and_then(|c| c.integrator_config())
        .map_err(dyn_err)?;
    let Some(initial) = scenario.section("initial") else {
        bail!("scenario {file}: `[initial]` is missing (the initial condition, explicit or trimmed)");
    };
    let initial = dynamics::config::parse_initial(initial).map_err(dyn_err)?;
    let n = model.surfaces().len();
    let mut ws = model.workspace();
    let mut flaps = vec![0.0; n];
    // The trim's aero model: symmetric deflection of every control surface.
    let aero_fn = |v_air: &Vector3<f64>, rates: &Vector3<f64>, flap: f64| -> dynamics::Wrench {
        flaps.iter_mut().for_each(|f| *f = flap);
        let cond = aero::FlightCondition { velocity_air_body: *v_air, rates_body: *rates, density: env.density };
        match model.evaluate(&cond, &flaps, &mut ws) {
            Ok(l) => dynamics::Wrench { force_body: l.force_body, moment_body: l.moment_body },
            Err(_) => dynamics::Wrench {
                force_body: Vector3::repeat(f64::NAN),
                moment_body: Vector3::repeat(f64::NAN),
            },
        }
    };
    let area = model.reference().area;
    let ic = initial
        .resolve(&mass, &env, Some(dynamics::config::TrimAero { model: aero_fn, area }))
        .map_err(dyn_err)?;
    let surfaces = model.surfaces().to_vec();
    ControllerAdapter::new(scenario, &surfaces, scenario.rates.controller_hz as f64)
        .map_err(anyhow::Error::msg)?;
    let m = &mass.inertia_body;
    Ok(RunPlan {
        scenario: scenario.path.clone(),
        surfaces,
        cg_vlm: model.reference().cg_vlm,
        mass_kg: mass.mass,
        inertia_body: [
            [m[(0, 0)], m[(0, 1)], m[(0, 2)]],
            [m[(1, 0)], m[(1, 1)], m[(1, 2)]],
            [m[(2, 0)], m[(2, 1)], m[(2, 2)]],
        ],
        inertia_estimated: mass_cfg.needs_panels(),
        initial: initial_state(&ic.state),
        trim_flap_rad: ic.flap,
        output_dir: output_dir.to_path_buf(),
    })
}

/// Resolve and write the plan to `path`; read it back, so every consumer (services and the in-process runner)
/// starts from the bits in the file.
pub fn write_and_reload(plan: &RunPlan, path: &Path) -> Result<RunPlan> {
    plan.write(path).with_context(|| format!("writing the run plan {}", path.display()))?;
    Ok(RunPlan::read(path)?)
}
