//! The dynamics shell's core: the rigid body, its state and the held wrench; copies the state and the library's
//! air data into `State` and `Forces` into the wrench. No arithmetic: the in-process runner compiles this same
//! file.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector3};
use nuri_protocol::lockstep::{CoreError, DynamicsCore};
use nuri_protocol::plan::{InitialState, RunPlan};
use nuri_protocol::{Forces, Scenario, State};

/// The rigid body, seen from the schedule.
pub struct DynamicsAdapter {
    body: dynamics::RigidBody,
    state: dynamics::RigidBodyState,
    env: dynamics::Environment,
    wrench: dynamics::Wrench,
}

fn section(scenario: &Scenario, name: &str) -> toml::Table {
    scenario.section(name).cloned().unwrap_or_default()
}

fn err(scenario: &Scenario) -> impl Fn(dynamics::DynamicsError) -> String + '_ {
    move |e| format!("scenario {}: {e}", scenario.path.display())
}

impl DynamicsAdapter {
    /// Environment and integrator from the scenario, mass properties and initial state from the plan.
    pub fn new(scenario: &Scenario, plan: &RunPlan) -> Result<DynamicsAdapter, String> {
        let e = err(scenario);
        let env = dynamics::config::parse_environment(&section(scenario, "environment"))
            .and_then(|c| c.environment())
            .map_err(&e)?;
        let integrator = dynamics::config::parse_integrator(&section(scenario, "integrator"))
            .and_then(|c| c.integrator_config())
            .map_err(&e)?;
        let i = &plan.inertia_body;
        let inertia = Matrix3::new(i[0][0], i[0][1], i[0][2], i[1][0], i[1][1], i[1][2], i[2][0], i[2][1], i[2][2]);
        let mass = dynamics::MassProperties::new(plan.mass_kg, inertia).map_err(&e)?;
        let body = dynamics::RigidBody::new(mass, env, integrator).map_err(&e)?;
        Ok(DynamicsAdapter { body, state: rigid_state(&plan.initial), env, wrench: dynamics::Wrench::default() })
    }

    /// A plan from the scenario alone, for a start by hand without `--plan`: needs an explicit inertia and an
    /// explicit (untrimmed) initial state, since estimates and trims need the wing's aero model.
    pub fn plan_without_aero(scenario: &Scenario, surfaces: Vec<String>) -> Result<RunPlan, String> {
        let e = err(scenario);
        let hint = "needs the wing's aero model; start the run with `nuri run`, or write a plan with \
                    `nuri services SCENARIO --write-plan FILE` and pass --plan FILE";
        let mass_cfg = dynamics::config::parse_mass(&section(scenario, "mass")).map_err(&e)?;
        if mass_cfg.needs_panels() {
            return Err(format!("scenario {}: the inertia estimate ([mass] without inertia_kgm2) {hint}", scenario.path.display()));
        }
        let mass = mass_cfg.mass_properties(None).map_err(&e)?;
        let env = dynamics::config::parse_environment(&section(scenario, "environment"))
            .and_then(|c| c.environment())
            .map_err(&e)?;
        let initial = dynamics::config::parse_initial(&section(scenario, "initial")).map_err(&e)?;
        if initial.needs_aero() {
            return Err(format!("scenario {}: a trimmed start ([initial] trim) {hint}", scenario.path.display()));
        }
        type NoAero = fn(&Vector3<f64>, &Vector3<f64>, f64) -> dynamics::Wrench;
        let ic = initial.resolve::<NoAero>(&mass, &env, None).map_err(&e)?;
        let m = &mass.inertia_body;
        Ok(RunPlan {
            scenario: scenario.path.clone(),
            surfaces,
            cg_vlm: mass_cfg.cg_vlm_m.unwrap_or([f64::NAN; 3]),
            mass_kg: mass.mass,
            inertia_body: [[m[(0, 0)], m[(0, 1)], m[(0, 2)]], [m[(1, 0)], m[(1, 1)], m[(1, 2)]], [m[(2, 0)], m[(2, 1)], m[(2, 2)]]],
            inertia_estimated: false,
            initial: initial_state(&ic.state),
            trim_flap_rad: ic.flap,
            output_dir: scenario.output_dir(),
        })
    }
}

/// The plan's initial state as the library's type (the quaternion's bits are kept as written).
pub fn rigid_state(s: &InitialState) -> dynamics::RigidBodyState {
    let [w, x, y, z] = s.ned_from_body;
    dynamics::RigidBodyState {
        pos_ned: Vector3::from(s.pos_ned),
        vel_body: Vector3::from(s.vel_body),
        ned_from_body: UnitQuaternion::new_unchecked(Quaternion::new(w, x, y, z)),
        omega_body: Vector3::from(s.omega_body),
    }
}

/// The library's state as the plan's type.
pub fn initial_state(s: &dynamics::RigidBodyState) -> InitialState {
    let q = s.ned_from_body.quaternion();
    InitialState {
        pos_ned: s.pos_ned.into(),
        vel_body: s.vel_body.into(),
        ned_from_body: [q.w, q.i, q.j, q.k],
        omega_body: s.omega_body.into(),
    }
}

impl DynamicsCore for DynamicsAdapter {
    fn fill_state(&mut self, out: &mut State) {
        self.fill_state_for_aero(out);
        let a = dynamics::air_data(&self.state, &self.env);
        out.airspeed = a.airspeed;
        out.alpha = a.alpha;
        out.beta = a.beta;
        out.euler = [a.euler.0, a.euler.1, a.euler.2];
        out.flight_path = a.flight_path;
        out.altitude = a.altitude;
    }

    /// The state and the air-relative velocity, not the angles: what aero reads (`fill_state` adds the rest).
    fn fill_state_for_aero(&mut self, out: &mut State) {
        let s = initial_state(&self.state);
        (out.pos_ned, out.vel_body, out.ned_from_body, out.omega_body) = (s.pos_ned, s.vel_body, s.ned_from_body, s.omega_body);
        out.velocity_air_body = dynamics::velocity_air_body(&self.state, &self.env).into();
        out.density = self.env.density;
    }

    fn apply_forces(&mut self, f: &Forces) -> Result<(), CoreError> {
        self.wrench = dynamics::Wrench { force_body: Vector3::from(f.force_body), moment_body: Vector3::from(f.moment_body) };
        Ok(())
    }

    fn integrate(&mut self, dt_s: f64) -> Result<(), CoreError> {
        self.body.step(&mut self.state, &self.wrench, dt_s)?;
        Ok(())
    }
}
