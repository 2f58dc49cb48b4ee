//! The aero shell's core: copies `State` and `FlapCommand` fields into the aero library's inputs and its loads
//! into `Forces`. No arithmetic: the in-process runner (`nuri run --in-process`) compiles this same file.

use nalgebra::Vector3;
use nuri_protocol::lockstep::{AeroCore, CoreError};
use nuri_protocol::plan::RunPlan;
use nuri_protocol::{FlapCommand, Forces, MAX_SURFACES, Scenario, State};

/// The aero model and its workspace, seen from the schedule.
pub struct AeroAdapter {
    model: aero::AeroModel,
    ws: aero::Workspace,
    n: usize,
}

impl AeroAdapter {
    pub fn new(model: aero::AeroModel) -> Result<AeroAdapter, String> {
        let n = model.surfaces().len();
        if n > MAX_SURFACES {
            return Err(format!(
                "wing {} has {n} control surfaces; the messages carry at most {MAX_SURFACES}",
                model.path().display()
            ));
        }
        let ws = model.workspace();
        Ok(AeroAdapter { model, ws, n })
    }

    /// Load the scenario's wing with the plan's CG, or else the scenario's `[mass] cg_vlm_m`, or else the wing
    /// file's own reference point.
    pub fn load(scenario: &Scenario, plan: Option<&RunPlan>) -> Result<AeroAdapter, String> {
        let cg_vlm = match plan {
            Some(p) => Some(p.cg_vlm),
            None => scenario_cg(scenario)?,
        };
        let opts = aero::LoadOptions::from_table(scenario.section("aero"), &scenario.path)
            .map_err(|e| e.to_string())?
            .with_cg(cg_vlm);
        let model = aero::AeroModel::load(&scenario.wing, &opts).map_err(|e| e.to_string())?;
        AeroAdapter::new(model)
    }

    #[allow(dead_code)] // used by the in-process runner, which compiles this file too
    pub fn model(&self) -> &aero::AeroModel {
        &self.model
    }
}

/// `[mass] cg_vlm_m = [x, y, z]` of a scenario, if given (the dynamics library validates the rest of `[mass]`).
fn scenario_cg(scenario: &Scenario) -> Result<Option<[f64; 3]>, String> {
    let Some(v) = scenario.section("mass").and_then(|m| m.get("cg_vlm_m")) else {
        return Ok(None);
    };
    let bad = || {
        format!(
            "scenario {}: `mass.cg_vlm_m` must be an array of 3 numbers (m)",
            scenario.path.display()
        )
    };
    let a = v.as_array().ok_or_else(bad)?;
    if a.len() != 3 {
        return Err(bad());
    }
    let mut cg = [0.0; 3];
    for (c, x) in cg.iter_mut().zip(a) {
        *c = x.as_float().or_else(|| x.as_integer().map(|i| i as f64)).ok_or_else(bad)?;
    }
    Ok(Some(cg))
}

impl AeroCore for AeroAdapter {
    /// A command must carry exactly the wing's surfaces, each within the 90 deg physical bound.
    fn flap_limits(&self) -> nuri_protocol::validate::Limits {
        nuri_protocol::validate::Limits { surface_count: Some(self.n as u32), ..Default::default() }
    }

    fn evaluate(&mut self, s: &State, flaps: &FlapCommand, out: &mut Forces) -> Result<(), CoreError> {
        if flaps.flap_count as usize != self.n {
            return Err(format!(
                "FlapCommand carries {} deflections, the wing has {} control surfaces ({})",
                flaps.flap_count,
                self.n,
                self.model.surfaces().join(", ")
            )
            .into());
        }
        let cond = aero::FlightCondition {
            velocity_air_body: Vector3::from(s.velocity_air_body),
            rates_body: Vector3::from(s.omega_body),
            density: s.density,
        };
        let loads = self.model.evaluate(&cond, &flaps.flaps_rad[..self.n], &mut self.ws)?;
        out.force_body = loads.force_body.into();
        out.moment_body = loads.moment_body.into();
        out.cl = loads.cl;
        out.cd = loads.cd;
        out.cy = loads.cy;
        out.alpha = loads.alpha;
        out.beta = loads.beta;
        out.stalled_strips = loads.stalled_strips;
        out.flap_count = self.n as u32;
        out.flaps_rad = flaps.flaps_rad;
        Ok(())
    }
}
