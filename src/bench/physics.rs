//! `nuri bench aero` and `nuri bench step`: timings of the physics libraries from the command line.
//!
//! Method (the same as criterion's): calls are timed in batches, so the clock's own cost (~20 ns a read)
//! is spread over the batch; the per-call time of each batch is its mean, and the report gives the median
//! and spread over batches. Inputs vary call to call, so no result can be reused.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use nalgebra::Vector3;
use serde::Serialize;

use super::sysinfo::Machine;

/// Per-call time over batches, in nanoseconds.
#[derive(Clone, Debug, Serialize)]
pub struct Timing {
    pub name: String,
    pub calls_per_batch: u32,
    pub batches: usize,
    pub median_ns: f64,
    pub p10_ns: f64,
    pub p90_ns: f64,
    pub min_ns: f64,
    pub mean_ns: f64,
}

impl Timing {
    /// Summary of per-call times (one per batch).
    pub fn from_batches(name: &str, calls_per_batch: u32, per_call_ns: &[f64]) -> Self {
        let mut v = per_call_ns.to_vec();
        v.sort_by(f64::total_cmp);
        // Nearest-rank quantile of the sorted batch means.
        let q = |p: f64| {
            if v.is_empty() {
                f64::NAN
            } else {
                v[((p * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1]
            }
        };
        Timing {
            name: name.into(),
            calls_per_batch,
            batches: v.len(),
            median_ns: super::histogram::median(&v).unwrap_or(f64::NAN),
            p10_ns: q(0.10),
            p90_ns: q(0.90),
            min_ns: v.first().copied().unwrap_or(f64::NAN),
            mean_ns: if v.is_empty() {
                f64::NAN
            } else {
                v.iter().sum::<f64>() / v.len() as f64
            },
        }
    }
}

fn time_batch(calls: u32, mut f: impl FnMut(u32)) -> f64 {
    let t = Instant::now();
    for i in 0..calls {
        f(i);
    }
    t.elapsed().as_nanos() as f64 / calls as f64
}

fn print_timings(title: &str, lines: &[String], timings: &[Timing]) {
    println!("{title}");
    for l in lines {
        println!("  {l}");
    }
    println!(
        "  {:<28} {:>12} {:>12} {:>12} {:>12} {:>10}",
        "", "median", "p10", "p90", "min", "batches"
    );
    let f = |ns: f64| {
        if ns >= 1e5 {
            format!("{:.1} us", ns / 1e3)
        } else if ns >= 1e3 {
            format!("{:.2} us", ns / 1e3)
        } else {
            format!("{ns:.0} ns")
        }
    };
    for t in timings {
        println!(
            "  {:<28} {:>12} {:>12} {:>12} {:>12} {:>6} x {}",
            t.name,
            f(t.median_ns),
            f(t.p10_ns),
            f(t.p90_ns),
            f(t.min_ns),
            t.batches,
            t.calls_per_batch
        );
    }
}

/// Arguments of `nuri bench aero`.
#[derive(clap::Args, Debug)]
pub struct AeroArgs {
    /// Wing file.
    #[arg(default_value = "configs/wings/unstable.toml")]
    pub wing: PathBuf,
    /// Number of timed batches (interleaved between the two solvers).
    #[arg(long, default_value_t = 200)]
    pub batches: u32,
    /// Calls per batch.
    #[arg(long, default_value_t = 50)]
    pub batch: u32,
    /// Airspeed of the evaluated conditions, m/s.
    #[arg(long, default_value_t = 7.0)]
    pub airspeed: f64,
    /// Print JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct AeroReport {
    machine: Machine,
    wing: PathBuf,
    panels: usize,
    surfaces: Vec<String>,
    conditions: usize,
    /// Largest |F_fast - F_lu| / |F_lu| over the conditions (the two paths must agree).
    max_rel_force_difference: f64,
    timings: Vec<Timing>,
}

pub fn aero(a: AeroArgs) -> Result<i32> {
    if a.batches == 0 || a.batch == 0 {
        bail!("--batches and --batch must be positive");
    }
    if !(a.airspeed.is_finite() && a.airspeed > 0.0) {
        bail!("--airspeed {}: must be a positive speed in m/s", a.airspeed);
    }
    let model = aero::AeroModel::load(&a.wing, &aero::LoadOptions::default())
        .with_context(|| format!("loading {}", a.wing.display()))?;
    let mut ws = model.workspace();
    let n_flaps = model.surfaces().len();
    // 32 conditions: alpha -2..8 deg, sideslip +-3 deg, small rates; flaps +-4 deg, antisymmetric.
    let conds: Vec<(aero::FlightCondition, Vec<f64>)> = (0..32)
        .map(|k| {
            let s = k as f64 / 31.0;
            let alpha = (-2.0 + 10.0 * s).to_radians();
            let beta = (3.0 * (2.0 * s - 1.0)).to_radians();
            let rates = Vector3::new(0.3 * (s - 0.5), 0.2 * (0.5 - s), 0.1 * s);
            let c = aero::FlightCondition::from_angles(a.airspeed, alpha, beta, rates, 1.225);
            let flaps = (0..n_flaps)
                .map(|f| (4.0 * (2.0 * s - 1.0) * if f % 2 == 0 { 1.0 } else { -1.0 }).to_radians())
                .collect();
            (c, flaps)
        })
        .collect();
    let mut max_rel = 0.0f64;
    for (c, f) in &conds {
        let fast = model.evaluate(c, f, &mut ws)?;
        let lu = model.evaluate_lu(c, f, &mut ws)?;
        max_rel =
            max_rel.max((fast.force_body - lu.force_body).norm() / lu.force_body.norm().max(1e-12));
    }
    let (mut t_fast, mut t_lu) = (Vec::new(), Vec::new());
    let mut err: Option<aero::AeroError> = None;
    for _ in 0..a.batches {
        t_fast.push(time_batch(a.batch, |i| {
            let (c, f) = &conds[i as usize % conds.len()];
            match model.evaluate(black_box(c), black_box(f), &mut ws) {
                Ok(l) => {
                    black_box(l);
                }
                Err(e) => err = Some(e),
            }
        }));
        t_lu.push(time_batch(a.batch, |i| {
            let (c, f) = &conds[i as usize % conds.len()];
            match model.evaluate_lu(black_box(c), black_box(f), &mut ws) {
                Ok(l) => {
                    black_box(l);
                }
                Err(e) => err = Some(e),
            }
        }));
    }
    if let Some(e) = err {
        return Err(e).context("aero evaluation failed");
    }
    let report = AeroReport {
        machine: Machine::detect(),
        wing: a.wing.clone(),
        panels: model.panel_count(),
        surfaces: model.surfaces().to_vec(),
        conditions: conds.len(),
        max_rel_force_difference: max_rel,
        timings: vec![
            Timing::from_batches("evaluate (fast path)", a.batch, &t_fast),
            Timing::from_batches("evaluate_lu (full LU solve)", a.batch, &t_lu),
        ],
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let m = &report.machine;
        print_timings(
            &format!(
                "nuri bench aero: {} ({} panels, {} control surfaces)",
                a.wing.display(),
                report.panels,
                report.surfaces.len()
            ),
            &[
                format!("{} | {} CPUs | {}", m.cpu_model, m.logical_cpus, m.kernel),
                format!(
                    "{} conditions cycled (alpha -2..8 deg, beta +-3 deg, rates, flaps +-4 deg) at {} m/s; fast vs LU |dF|/|F| <= {:.1e}",
                    conds.len(),
                    a.airspeed,
                    max_rel
                ),
            ],
            &report.timings,
        );
    }
    Ok(0)
}

/// Arguments of `nuri bench step`.
#[derive(clap::Args, Debug)]
pub struct StepArgs {
    /// Number of timed batches.
    #[arg(long, default_value_t = 200)]
    pub batches: u32,
    /// Steps per batch.
    #[arg(long, default_value_t = 10_000)]
    pub batch: u32,
    /// Time step, s.
    #[arg(long, default_value_t = 1e-3)]
    pub dt: f64,
    /// Print JSON on stdout instead of the table.
    #[arg(long)]
    pub json: bool,
}

#[derive(Serialize)]
struct StepReport {
    machine: Machine,
    dt_s: f64,
    timings: Vec<Timing>,
}

/// The RK4 step with a held wrench, and the air-data evaluation: the state, wind and wrench of
/// dynamics-service/benches/step.rs, with a flying wing's mass (0.81 kg) and a physically possible inertia.
pub fn step(a: StepArgs) -> Result<i32> {
    use dynamics::{
        Environment, IntegratorConfig, MassProperties, RigidBody, RigidBodyState, Wrench,
    };
    if a.batches == 0 || a.batch == 0 {
        bail!("--batches and --batch must be positive");
    }
    if !(a.dt.is_finite() && a.dt > 0.0 && a.dt <= 1.0) {
        bail!("--dt {}: give a time step in (0, 1] s", a.dt);
    }
    let mass = MassProperties::from_moments(0.81, 0.045, 0.012, 0.055, 0.0, 0.001, 0.0)?;
    let env = Environment {
        wind_ned: Vector3::new(1.0, 2.0, 0.0),
        ..Environment::default()
    };
    let mut sim = RigidBody::new(mass, env, IntegratorConfig::default())?;
    let start = RigidBodyState {
        pos_ned: Vector3::new(0.0, 0.0, -100.0),
        vel_body: Vector3::new(9.0, 0.2, 0.8),
        ned_from_body: dynamics::quat_from_euler(0.1, -0.05, 0.3),
        omega_body: Vector3::new(0.1, -0.2, 0.05),
    };
    let wrench = Wrench {
        force_body: Vector3::new(-0.5, 0.1, -11.5),
        moment_body: Vector3::new(0.01, -0.02, 0.003),
    };
    let (mut t_step, mut t_air, mut t_va) = (Vec::new(), Vec::new(), Vec::new());
    let mut err = None;
    for _ in 0..a.batches {
        // Restart each batch so the state stays in the benchmark's regime.
        let mut state = start;
        t_step.push(time_batch(a.batch, |_| {
            if let Err(e) = sim.step(black_box(&mut state), black_box(&wrench), black_box(a.dt)) {
                err = Some(e);
            }
        }));
        t_air.push(time_batch(a.batch, |_| {
            black_box(dynamics::air_data(black_box(&state), black_box(&env)));
        }));
        t_va.push(time_batch(a.batch, |_| {
            black_box(dynamics::velocity_air_body(black_box(&state), black_box(&env)));
        }));
    }
    if let Some(e) = err {
        return Err(e).context("RK4 step failed");
    }
    let report = StepReport {
        machine: Machine::detect(),
        dt_s: a.dt,
        timings: vec![
            Timing::from_batches("rk4 step (held wrench)", a.batch, &t_step),
            Timing::from_batches("air_data", a.batch, &t_air),
            Timing::from_batches("velocity_air_body", a.batch, &t_va),
        ],
    };
    if a.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        let m = &report.machine;
        print_timings(
            &format!("nuri bench step: 6-DOF RK4, dt = {} s", a.dt),
            &[format!(
                "{} | {} CPUs | {}",
                m.cpu_model, m.logical_cpus, m.kernel
            )],
            &report.timings,
        );
    }
    Ok(0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn batch_summary_of_known_values() {
        let v: Vec<f64> = (1..=100).map(f64::from).collect();
        let t = Timing::from_batches("x", 10, &v);
        assert_eq!(t.batches, 100);
        assert_eq!(t.median_ns, 50.5);
        assert_eq!(t.p10_ns, 10.0);
        assert_eq!(t.p90_ns, 90.0);
        assert_eq!(t.min_ns, 1.0);
        assert_eq!(t.mean_ns, 50.5);
    }
}
