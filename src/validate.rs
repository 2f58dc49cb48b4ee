//! `nuri validate`: fly every thesis scenario (issue 7) and write `docs/validation.md`, a table of the thesis's
//! number, Nuri's number and pass/fail per row, with the plots of each flight.
//!
//! Each scenario is flown by this same executable (`nuri run`, lockstep, three processes unless `--in-process`)
//! from a copy of its file whose `wing` is made absolute and whose `output` points into `--work`, so the
//! committed scenario files stay as they are. The rows are computed from `trajectory.csv` by [`crate::flight`],
//! never from the simulator's own opinion of itself. The best glide ratios come from an alpha sweep of each wing
//! with the aero library (what `nuri analyze` computes).
//!
//! What the thesis (Gohl 2009) reports, and so what the rows compare with: Table 4 and 6 (phugoid periods),
//! sections 6.1/6.2/6.4 and 7 (best glide ratios 23, 24, 26), 6.1.1 (FG-WingX-02 stable in pitch, spiral
//! unstable), 6.2.1 (settles in about 50 s), 6.4 (pitch unstable without a controller), Figure 33 (PID holds
//! pitch), Figures 34-36 (curve flight: sideslip bounded, speed 6.4-7.2 m/s).

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use anyhow::{Context, Result, bail};

use crate::flight::lateral::{self, LateralDerivatives, LateralModes, LateralReference};
use crate::flight::longitudinal::{self, LongitudinalDerivatives, LongitudinalModes, LongitudinalReference};
use crate::flight::{self, FlightResults, Stability, Trajectory, Turn};

const DEG: f64 = std::f64::consts::PI / 180.0;

/// Arguments of `nuri validate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Folder of the thesis scenarios.
    #[arg(long, default_value = "configs/scenarios")]
    pub scenarios: PathBuf,
    /// The report to write; its plots go to a folder of the same name without `.md`.
    #[arg(long, default_value = "docs/validation.md")]
    pub report: PathBuf,
    /// Where each flight's output (trajectory.csv, summary.json, plots) is written.
    #[arg(long, default_value = "target/validation")]
    pub work: PathBuf,
    /// Fly each scenario for at most this many seconds (a quick check; rows that need the whole flight may fail).
    #[arg(long)]
    pub max_duration: Option<f64>,
    /// Only these scenarios (file stems; repeatable).
    #[arg(long)]
    pub only: Vec<String>,
    /// Fly all three cores in one process (same schedule and bytes as three processes, faster).
    #[arg(long)]
    pub in_process: bool,
    /// Do not run anything: re-analyse the trajectories already in `--work`.
    #[arg(long)]
    pub reuse: bool,
}

/// One scenario of the thesis and the wing it flies.
struct ScenarioSpec {
    /// Name of the flight (output folder, plot, `--only`).
    name: &'static str,
    /// Scenario file stem in `--scenarios`.
    file: &'static str,
    /// Replaces the scenario's `[aero] force_velocity` (the same flight with the other Kutta-Joukowski velocity).
    force_velocity: Option<&'static str>,
    /// What it reproduces.
    what: &'static str,
    /// Which wing's best glide ratio it stands for (and the thesis's value), with the sweep's flap and speed.
    best_glide: Option<GlideRef>,
}

#[derive(Clone, Copy)]
struct GlideRef {
    wing: &'static str,
    /// The thesis's best glide ratio: XFLR's VLM with Xfoil polars, all three wings.
    thesis: f64,
    /// Where the thesis gives it.
    section: &'static str,
    flap_deg: f64,
    speed_mps: f64,
    /// The thesis's own simulation's equilibrium point: (alpha deg, glide angle deg, where).
    equilibrium: Option<(f64, f64, &'static str)>,
}

const SCENARIOS: &[ScenarioSpec] = &[
    ScenarioSpec {
        name: "phugoid-flight-test",
        file: "phugoid-flight-test",
        force_velocity: None,
        what: "FG-WingX-02 phugoid from theta -85 deg (Tables 4-6)",
        best_glide: None,
    },
    ScenarioSpec {
        name: "fg-wingx-02-stability",
        file: "fg-wingx-02-stability",
        force_velocity: None,
        what: "FG-WingX-02 from Table 7: stable in pitch, slow spiral (6.1.1)",
        // 6.1: "With flap deflections of -3 degrees ... the best glide ratio is about 23"; Table 7 speed.
        best_glide: Some(GlideRef { wing: "FG-WingX-02", thesis: 23.0, section: "6.1", flap_deg: -3.0, speed_mps: 7.0, equilibrium: None }),
    },
    ScenarioSpec {
        name: "fg-wingx-02-spiral",
        file: "fg-wingx-02-spiral",
        force_velocity: None,
        what: "FG-WingX-02 from Table 7 with 1 deg of sideslip for the thesis's numerical noise: the spiral mode over \
               300 s (6.1.1)",
        best_glide: None,
    },
    ScenarioSpec {
        name: "optimised-stable",
        file: "optimised-stable",
        force_velocity: None,
        what: "optimised stable wing from Table 8 (3 deg sideslip): settles in about 50 s (6.2.1)",
        // Table 8: equilibrium at alpha 8 deg, glide angle 2.16 deg.
        best_glide: Some(GlideRef {
            wing: "optimised stable",
            thesis: 24.0,
            section: "6.2",
            flap_deg: -2.0,
            speed_mps: 8.4437,
            equilibrium: Some((8.0, 2.16, "Table 8")),
        }),
    },
    ScenarioSpec {
        name: "unstable-open-loop",
        file: "unstable-open-loop",
        force_velocity: None,
        what: "unstable wing without its controller: diverges in pitch (6.4)",
        best_glide: None,
    },
    ScenarioSpec {
        name: "unstable-pid",
        file: "unstable-pid",
        force_velocity: None,
        what: "unstable wing from Table 9 with the PID of Algorithm 6 (Figure 33)",
        // Table 9: equilibrium "at best glide ratio" at alpha 6 deg, glide angle 2.72 deg.
        best_glide: Some(GlideRef {
            wing: "unstable",
            thesis: 26.0,
            section: "6.4.2",
            flap_deg: 0.0,
            speed_mps: 7.25,
            equilibrium: Some((6.0, 2.72, "Table 9")),
        }),
    },
    ScenarioSpec {
        name: "unstable-ziegler-nichols",
        file: "unstable-ziegler-nichols",
        force_velocity: None,
        what: "unstable wing, P-only pitch loop at Algorithm 6's kp_crit = 50: the period of its oscillation beside \
               T_crit = 0.14 s",
        best_glide: None,
    },
    ScenarioSpec {
        name: "unstable-curve-flight",
        file: "unstable-curve-flight",
        force_velocity: None,
        what: "unstable wing, left then right curve (Tables 10-11, Figures 34-36), with the thesis's force (eq. 24: \
               the rates enter the boundary condition, not the Kutta-Joukowski velocity)",
        best_glide: None,
    },
    ScenarioSpec {
        name: CURVE_LOCAL,
        file: "unstable-curve-flight",
        force_velocity: Some("local"),
        what: "the same curve flight with Nuri's default force (Kutta-Joukowski with the local velocity, omega x r \
               included): how the thesis's force changes the result",
        best_glide: None,
    },
];

/// The curve flight flown with the local velocity in the force (reported beside the thesis's).
const CURVE_LOCAL: &str = "unstable-curve-flight-local";

/// Pass, fail, a miss the row explains with a measured cause, or a number the thesis gives no criterion for.
#[derive(Debug, Clone, PartialEq)]
enum Verdict {
    Pass,
    Fail,
    Explained,
    Report,
}

impl Verdict {
    fn of(ok: bool) -> Verdict {
        if ok { Verdict::Pass } else { Verdict::Fail }
    }
    fn cell(&self) -> &'static str {
        match self {
            Verdict::Pass => "pass",
            Verdict::Fail => "**FAIL**",
            Verdict::Explained => "explained (miss with a measured cause)",
            Verdict::Report => "reported",
        }
    }
}

/// One line of the table.
#[derive(Debug, Clone)]
struct Row {
    scenario: String,
    quantity: String,
    thesis: String,
    nuri: String,
    verdict: Verdict,
}

fn row(scenario: &str, quantity: &str, thesis: &str, nuri: String, verdict: Verdict) -> Row {
    Row { scenario: scenario.into(), quantity: quantity.into(), thesis: thesis.into(), nuri, verdict }
}

fn list(v: &[f64], digits: usize) -> String {
    v.iter().map(|x| format!("{x:.digits$}")).collect::<Vec<_>>().join(", ")
}

/// Flight-test band of Table 4: 5.8, 5.5, 5.4 s, each +-0.3 s.
const PHUGOID_BAND_S: (f64, f64) = (5.4 - 0.3, 5.8 + 0.3);
/// Figure 36: speed of the curve flight.
const CURVE_SPEED_MPS: (f64, f64) = (6.4, 7.2);
/// Glide ratios within 10 % of the thesis (issue 7).
const GLIDE_TOL: f64 = 0.10;

fn glide_row(scenario: &str, r: &FlightResults, thesis: f64) -> Row {
    let q = "glide ratio of the settled glide";
    let th = format!("{thesis} (best, VLM)");
    match r.glide.as_ref().and_then(|g| g.glide_ratio.map(|e| (g, e))) {
        Some((g, e)) => row(
            scenario,
            q,
            &th,
            format!(
                "{e:.2} at alpha {:.1} deg, bank {:.0} deg, {:.2} m/s, sink {:.3} m/s ({:.0}-{:.0} s; CL/CD {:.2})",
                g.alpha_rad.unwrap_or(f64::NAN) / DEG,
                g.bank_rad.unwrap_or(f64::NAN) / DEG,
                g.airspeed_mps,
                g.sink_rate_mps,
                g.start_s,
                g.end_s,
                g.lift_to_drag.unwrap_or(f64::NAN)
            ),
            // The flight glides at its trim, not at the best point: the best-glide rows carry the criterion.
            Verdict::Report,
        ),
        None => row(scenario, q, &th, "no settled glide".into(), Verdict::Report),
    }
}

fn pitch_stable_row(scenario: &str, r: &FlightResults, thesis: &str) -> Row {
    let q = "pitch stability";
    match (&r.pitch_oscillation, &r.pitch_divergence) {
        (_, Some(g)) => row(scenario, q, thesis, format!("diverges (doubles in {:.2} s)", g.time_to_double_s), Verdict::Fail),
        (Some(o), None) => row(
            scenario,
            q,
            thesis,
            format!(
                "{:?}: amplitude x{:.3} per {:.2} s period, zeta {:.3}",
                o.stability, o.amplitude_ratio_per_period, o.mean_period_s, o.damping_ratio
            )
            .to_lowercase(),
            Verdict::of(o.stability == Stability::Damped),
        ),
        (None, None) => match r.theta_settle_time_s {
            Some(ts) => row(scenario, q, thesis, format!("settles without oscillating ({ts:.1} s)"), Verdict::Pass),
            None => row(scenario, q, thesis, "neither oscillates nor settles".into(), Verdict::Fail),
        },
    }
}

/// The rows of one flight (pure: a function of the trajectory, its analysis and the linear lateral model of its
/// wing, when one could be made).
fn rows_for(name: &str, tr: &Trajectory, r: &FlightResults, lin: Option<&Linear>) -> Vec<Row> {
    let mut rows = Vec::new();
    let t = tr.time();
    match name {
        "phugoid-flight-test" => {
            let (lo, hi) = PHUGOID_BAND_S;
            let p = &r.first_periods_s;
            rows.push(row(
                name,
                "phugoid periods 1, 2, 3 [s]",
                "flight test 5.8, 5.5, 5.4 +-0.3 (Table 4); thesis simulation 5.76, 5.88, 5.76 (Table 6)",
                if p.is_empty() { "no oscillation".into() } else { list(p, 2) },
                Verdict::of(p.len() == 3 && p.iter().all(|v| (lo..=hi).contains(v))),
            ));
            rows.push(pitch_stable_row(name, r, "stabilises on its own (5.1)"));
            rows.push(row(
                name,
                &format!("time to settle (theta within 5 %: +-{:.1} deg)", r.theta_settle_band_rad / DEG),
                "about 50 s from theta -90 deg (7)",
                r.theta_settle_time_s.map_or("not settled".into(), |ts| format!("{ts:.1} s")),
                Verdict::Report,
            ));
        }
        "fg-wingx-02-stability" => {
            rows.push(pitch_stable_row(name, r, "dynamically stable (Figure 26)"));
            rows.push(glide_row(name, r, 23.0));
        }
        "fg-wingx-02-spiral" => {
            let thesis = "spiral unstable, slow (6.1.1)";
            let fb = r.final_bank_rad.unwrap_or(f64::NAN) / DEG;
            rows.push(match &r.bank_divergence {
                Some(g) => row(
                    name,
                    "spiral mode",
                    thesis,
                    format!("bank doubles every {:.1} s, {fb:.1} deg at the end", g.time_to_double_s),
                    Verdict::Report,
                ),
                None => {
                    let peak = tr.column("phi_rad").and_then(|phi| flight::signal::max_abs(t, phi).ok());
                    let (p, tp) = peak.map_or((f64::NAN, f64::NAN), |(v, at)| (v / DEG, at));
                    row(
                        name,
                        "spiral mode",
                        thesis,
                        format!("no bank divergence: the bank the sideslip starts (largest {p:.3} deg at {tp:.1} s) decays to {fb:.4} deg at the end"),
                        Verdict::Report,
                    )
                }
            });
            if let Some(l) = lin {
                rows.push(linear_spiral_row(name, thesis, l, None));
            }
        }
        "optimised-stable" => {
            rows.push(pitch_stable_row(name, r, "stable (6.2.1)"));
            let band = r.theta_settle_band_rad / DEG;
            rows.push(match r.theta_settle_time_s {
                Some(ts) => row(name, &format!("time to settle (theta within 5 %: +-{band:.2} deg)"), "about 50 s (6.2.1)", format!("{ts:.1} s"), Verdict::Report),
                None => row(name, &format!("time to settle (theta within 5 %: +-{band:.2} deg)"), "about 50 s (6.2.1)", "not settled".into(), Verdict::Fail),
            });
            rows.push(pitch_moment_row(name, tr, 30.0));
            rows.push(glide_row(name, r, 24.0));
        }
        "unstable-open-loop" => {
            let thesis = "pitch unstable: no flight without the controller (6.4)";
            let divergent_osc = r.pitch_oscillation.as_ref().filter(|o| o.stability == Stability::Divergent);
            rows.push(match (&r.pitch_divergence, divergent_osc) {
                (Some(g), _) => row(
                    name,
                    "pitch divergence, time to double",
                    thesis,
                    format!("{:.3} s (R^2 {:.3}, fitted {:.2}-{:.2} s)", g.time_to_double_s, g.r_squared, g.fit_start_s, g.fit_end_s),
                    Verdict::Pass,
                ),
                (None, Some(o)) => row(
                    name,
                    "pitch divergence, time to double",
                    thesis,
                    format!("oscillating, {:.3} s", o.time_to_double_s.unwrap_or(f64::NAN)),
                    Verdict::Pass,
                ),
                _ => row(name, "pitch divergence, time to double", thesis, "does not diverge".into(), Verdict::Fail),
            });
        }
        "unstable-ziegler-nichols" => rows.push(critical_oscillation_row(name, tr)),
        "unstable-pid" => {
            let held = r.pitch_divergence.is_none()
                && r.pitch_oscillation.as_ref().is_none_or(|o| o.stability != Stability::Divergent)
                && r.theta_settle_time_s.is_some();
            rows.push(row(
                name,
                "pitch with the PID",
                "held (Figure 33)",
                match r.theta_settle_time_s {
                    Some(ts) => format!("settled within +-{:.1} deg at {ts:.1} s", r.theta_settle_band_rad / DEG),
                    None => "not settled".into(),
                },
                Verdict::of(held),
            ));
            rows.push(sideslip_decay_row(name, tr));
            if let Some(l) = lin {
                rows.push(linear_spiral_row(name, SPIRAL_THESIS, l, Some(r)));
            }
            rows.push(glide_row(name, r, 26.0));
        }
        "unstable-curve-flight" | CURVE_LOCAL => {
            let h = r.heading.unwrap_or(flight::HeadingChange { net_rad: 0.0, max_left_rad: 0.0, max_right_rad: 0.0 });
            rows.push(row(
                name,
                "turns",
                "left curve, then right curve (Figure 34)",
                format!("left up to {:.0} deg, right up to {:.0} deg", h.max_left_rad / DEG, h.max_right_rad / DEG),
                // A tumbling flight (theta through the vertical, bank past 90 deg) turns every way: no pass.
                Verdict::of(r.turn == Some(Turn::Both) && !tumbled(tr)),
            ));
            rows.push(curve_sideslip_row(name, tr));
            let (lo, hi) = CURVE_SPEED_MPS;
            rows.push(match r.airspeed {
                Some(v) => row(
                    name,
                    "airspeed [m/s]",
                    "6.4 .. 7.2 (Figure 36)",
                    format!("{:.2} .. {:.2}", v.min, v.max),
                    Verdict::of(v.min >= lo && v.max <= hi),
                ),
                None => row(name, "airspeed [m/s]", "6.4 .. 7.2 (Figure 36)", "no airspeed".into(), Verdict::Fail),
            });
            if let Some(l) = lin {
                rows.push(linear_spiral_row(name, SPIRAL_THESIS, l, Some(r)));
            }
            rows.push(departure_row(name, tr));
        }
        _ => {}
    }
    if let Some(s) = &r.stall
        && s.events > 0
    {
        rows.push(row(name, "stall", "-", format!("{} episode(s), {:.2} s", s.events, s.time_s), Verdict::Report));
    }
    if name == CURVE_LOCAL {
        // Nuri's own force beside the thesis's: what changes, not a second verdict on the same figure.
        for r in &mut rows {
            r.verdict = Verdict::Report;
        }
    }
    let _ = t;
    rows
}

/// Largest sideslip a curve flight may reach and still count as bounded: the small-angle range the lattice's wake
/// (legs along the body x axis) and the Table 11 inputs of 1 deg stand for. Figure 35's axis is not legible in
/// the thesis's text; the row prints the numbers.
const CURVE_BETA_BOUND_DEG: f64 = 10.0;

/// Figure 35: the sideslip stays bounded and what the inputs excite decays. The peak comes with the Table 11
/// inputs (3-9 s); afterwards a steady turn holds the sideslip its yaw damping needs (beta = -Cn_r r^ / Cn_beta,
/// winglets 0.5 m aft), so "decays" means the last quarter stays below the peak, not that beta returns to zero.
fn curve_sideslip_row(name: &str, tr: &Trajectory) -> Row {
    let (q, th) = ("max |sideslip|", "bounded, decays (Figure 35)");
    let Some(beta) = tr.column("beta_rad").filter(|b| !b.is_empty()) else {
        return row(name, q, th, "no beta".into(), Verdict::Fail);
    };
    let t = tr.time();
    let (i_peak, peak) = beta.iter().enumerate().fold((0, 0.0f64), |m, (i, v)| if v.abs() > m.1 { (i, v.abs()) } else { m });
    let last = 3 * beta.len() / 4;
    let late = beta[last..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let ok = peak < CURVE_BETA_BOUND_DEG * DEG && late < peak;
    let nuri = format!(
        "{:.2} deg at {:.1} s; last quarter up to {:.2} deg (bound {CURVE_BETA_BOUND_DEG} deg, last quarter below the peak)",
        peak / DEG,
        t[i_peak],
        late / DEG
    );
    row(name, q, th, nuri, Verdict::of(ok))
}

/// Did the flight go through the vertical or past 90 deg of bank (Euler angles then flip)?
fn tumbled(tr: &Trajectory) -> bool {
    let over = |c: &str, lim: f64| tr.column(c).is_some_and(|x| x.iter().any(|v| v.abs() > lim));
    over("theta_rad", 89.0 * DEG) || over("phi_rad", 90.0 * DEG)
}

/// Figure 33: the 3 deg of sideslip at the start of Table 9 decays. The start excites the Dutch roll, and its
/// decay is judged on the sideslip's extremes: beta(0) and the next two turning points (half a period apart) must
/// shrink, the second below a third of the start. The sideslip a spiral holds later (beta = -Cn_r r^ / Cn_beta in
/// a steady turn) is the spiral mode's, reported in the spiral row: section 7 says the thesis's wings too "tilt
/// into a curve, until an equilibrium point in the curve is reached".
fn sideslip_decay_row(name: &str, tr: &Trajectory) -> Row {
    let q = "sideslip 3 deg at start (Dutch roll)";
    let th = "decays (Figure 33)";
    let (t, Some(beta)) = (tr.time(), tr.column("beta_rad")) else { return row(name, q, th, "no beta".into(), Verdict::Fail) };
    if beta.len() < 3 {
        return row(name, q, th, "no rows".into(), Verdict::Fail);
    }
    let late = beta[4 * beta.len() / 5..].iter().fold(0.0f64, |m, v| m.max(v.abs()));
    let tp = flight::signal::turning_points(t, beta, 0.05 * DEG).unwrap_or_default();
    let b0 = beta[0];
    let [e1, e2] = match tp.as_slice() {
        [e1, e2, ..] => [e1, e2],
        _ => return row(name, q, th, format!("no Dutch roll turning points; last fifth {:.2} deg", late / DEG), Verdict::Fail),
    };
    let decays = e1.value.abs() < b0.abs() && e2.value.abs() < e1.value.abs() && e2.value.abs() < b0.abs() / 3.0;
    row(
        name,
        q,
        th,
        format!(
            "{:.2}, {:.2} ({:.1} s), {:.2} ({:.1} s) deg: x{:.2} per half period; last fifth up to {:.2} deg (the spiral's, below)",
            b0 / DEG,
            e1.value / DEG,
            e1.t,
            e2.value / DEG,
            e2.t,
            (e2.value / b0).abs().sqrt(),
            late / DEG
        ),
        Verdict::of(decays),
    )
}

/// Section 7 on every simulated wing: "the wing tilts into a curve, until an equilibrium point in the curve is
/// reached".
const SPIRAL_THESIS: &str = "tilts into a curve until an equilibrium point in the curve is reached (7)";

/// The linear lateral model of a flight's wing (aero derivatives at the flight's mean condition over `window`,
/// the run plan's mass and inertia) and the bank growth the flight shows over the same window.
#[derive(Debug, Clone)]
struct Linear {
    derivs: LateralDerivatives,
    modes: LateralModes,
    alpha: f64,
    speed: f64,
    flight_path: f64,
    /// Flight: bank growth rate fitted on ln|phi| (1/s), R^2, and the window (s).
    flight: Option<(f64, f64, f64, f64)>,
}

/// The window where the spiral grows: the first run (at least 3 s, doubling at least) of samples with 0.4 deg <= |phi| <= 10 deg and |phi|
/// increasing overall, after the first second. Returns sample indices.
fn spiral_window(tr: &Trajectory) -> Option<(usize, usize)> {
    let (t, phi) = (tr.time(), tr.column("phi_rad")?);
    let inside = |i: usize| (0.4 * DEG..=10.0 * DEG).contains(&phi[i].abs()) && t[i] >= 1.0;
    let mut i = 0;
    while i < phi.len() {
        if inside(i) {
            let j0 = i;
            while i < phi.len() && inside(i) {
                i += 1;
            }
            let j1 = i - 1;
            if t[j1] - t[j0] >= 3.0 && phi[j1].abs() > 2.0 * phi[j0].abs() {
                return Some((j0, j1));
            }
        } else {
            i += 1;
        }
    }
    None
}

/// A spiral that decays: from a fifth of the record (the dive and the Dutch roll over) to its end, when |phi| is
/// above 1e-5 rad there, falls at 95 % of the samples and at least halves.
fn spiral_decay_window(tr: &Trajectory) -> Option<(usize, usize)> {
    let phi = tr.column("phi_rad")?;
    let (i0, i1) = (phi.len() / 5, phi.len().checked_sub(1)?);
    if i1 < i0 + 10 || phi[i0].abs() < 1e-5 {
        return None;
    }
    let falling = (i0..i1).filter(|&i| phi[i + 1].abs() < phi[i].abs()).count();
    (falling as f64 >= 0.95 * (i1 - i0) as f64 && phi[i1].abs() < 0.5 * phi[i0].abs()).then_some((i0, i1))
}

/// Least-squares growth rate of ln|phi| over the window: (rate 1/s, R^2).
fn bank_growth(tr: &Trajectory, (i0, i1): (usize, usize)) -> Option<(f64, f64)> {
    let (t, phi) = (tr.time(), tr.column("phi_rad")?);
    let ys: Vec<f64> = phi[i0..=i1].iter().map(|v| v.abs().ln()).collect();
    let (_, b, r2) = flight::signal::fit_line(&t[i0..=i1], &ys)?;
    Some((b, r2))
}

/// Mean of a column over rows `i0..=i1`.
fn mean_over(tr: &Trajectory, name: &str, (i0, i1): (usize, usize)) -> Option<f64> {
    let c = tr.column(name)?;
    Some(c[i0..=i1].iter().sum::<f64>() / (i1 + 1 - i0) as f64)
}

/// The linear lateral model of the flight `out_dir` holds (summary.json's plan: CG, mass, inertia) at its mean
/// alpha, airspeed, flight path and flap over the spiral's window, or the settled glide, or the last fifth of the
/// flight; with `before_s`, over the flight before that time instead (a curve flight's trim before the pilot) and
/// without a flight fit.
fn linear_model(wing: &Path, opts: &aero::LoadOptions, out_dir: &Path, tr: &Trajectory, r: &FlightResults, before_s: Option<f64>) -> Result<Linear> {
    let plan = summary_field(out_dir, &["plan"]).context("summary.json has no plan")?;
    let num = |v: &serde_json::Value, what: &str| v.as_f64().with_context(|| format!("plan.{what} is not a number"));
    let cg = plan["cg_vlm"].as_array().context("plan.cg_vlm")?;
    let cg = [num(&cg[0], "cg_vlm")?, num(&cg[1], "cg_vlm")?, num(&cg[2], "cg_vlm")?];
    let mut inertia = nalgebra::Matrix3::zeros();
    for a in 0..3 {
        for b in 0..3 {
            inertia[(a, b)] = num(&plan["inertia_body"][a][b], "inertia_body")?;
        }
    }
    let mass = num(&plan["mass_kg"], "mass_kg")?;
    let t = tr.time();
    let spiral = if before_s.is_some() { None } else { spiral_window(tr).or_else(|| spiral_decay_window(tr)) };
    let before = before_s.and_then(|tb| {
        let i1 = t.iter().position(|&x| x >= tb)?;
        (i1 > 1).then_some((0, i1 - 1))
    });
    let window = before
        .or(spiral)
        .or_else(|| {
            let g = r.glide.as_ref()?;
            let i0 = t.iter().position(|&x| x >= g.start_s)?;
            Some((i0, t.len() - 1))
        })
        .unwrap_or((4 * t.len() / 5, t.len() - 1));
    let alpha = mean_over(tr, "alpha_rad", window).context("no alpha_rad")?;
    let speed = mean_over(tr, "airspeed_mps", window).context("no airspeed_mps")?;
    let flight_path = mean_over(tr, "flight_path_rad", window).context("no flight_path_rad")?;
    let model = aero::AeroModel::load(wing, &opts.clone().with_cg(Some(cg)))
        .with_context(|| format!("loading wing {}", wing.display()))?;
    let flaps: Vec<f64> = model
        .surfaces()
        .iter()
        .map(|s| mean_over(tr, &format!("flap_{s}_rad"), window).unwrap_or(0.0))
        .collect();
    // Symmetric part only: the derivatives of the reference flight, not of a held roll input.
    let sym = flaps.iter().sum::<f64>() / flaps.len().max(1) as f64;
    let point = aero::analysis::Point {
        speed,
        alpha,
        beta: 0.0,
        rates_hat: [0.0; 3],
        density: 1.225,
        flaps_rad: vec![sym; flaps.len()],
    };
    let mut ws = model.workspace();
    let d = aero::analysis::derivatives(&model, &point, aero::analysis::Axes::Stability, &mut ws)?;
    let derivs = LateralDerivatives {
        cy_beta: d.c_side_beta,
        cl_beta: d.c_roll_beta,
        cn_beta: d.c_yaw_beta,
        cy_p: d.c_side_p,
        cl_p: d.c_roll_p,
        cn_p: d.c_yaw_p,
        cy_r: d.c_side_r,
        cl_r: d.c_roll_r,
        cn_r: d.c_yaw_r,
    };
    let rf = model.reference();
    let density = summary_field(out_dir, &["plan", "density"]).and_then(|v| v.as_f64()).unwrap_or(1.225);
    let reference = LateralReference {
        speed,
        density,
        area: rf.area,
        span: rf.span,
        mass,
        gravity: 9.80665,
        alpha,
        flight_path,
        inertia_body: inertia,
    };
    let modes = lateral::modes(&derivs, &reference).context("the lateral roots are not roll, spiral and a Dutch roll pair")?;
    let flight = spiral.and_then(|w| bank_growth(tr, w).map(|(b, r2)| (b, r2, t[w.0], t[w.1])));
    Ok(Linear { derivs, modes, alpha, speed, flight_path, flight })
}

/// The spiral as the linear model of the aero derivatives predicts it, beside the flight's bank growth.
fn linear_spiral_row(name: &str, thesis: &str, l: &Linear, r: Option<&FlightResults>) -> Row {
    let d = &l.derivs;
    let e = d.spiral_criterion();
    let m = &l.modes;
    let mut s = format!(
        "linear model (alpha {:.1} deg, {:.2} m/s, path {:.2} deg): Cl_beta {:.4}, Cn_beta {:.4}, Cl_r {:.4}, Cn_r {:.4}: \
         Cl_beta Cn_r - Cn_beta Cl_r = {e:+.5} ({}), spiral {} in {:.1} s; roll {:.2} s; Dutch roll {}",
        l.alpha / DEG,
        l.speed,
        l.flight_path / DEG,
        d.cl_beta,
        d.cn_beta,
        d.cl_r,
        d.cn_r,
        if e > 0.0 { "level flight: stable" } else { "level flight: unstable" },
        if m.spiral > 0.0 { "doubles" } else { "halves" },
        m.spiral_time_s(),
        -1.0 / m.roll,
        m.dutch_roll.map_or("-".into(), |(re, im)| format!(
            "{:.2} s, zeta {:.2}",
            2.0 * std::f64::consts::PI / im,
            -re / (re * re + im * im).sqrt()
        )),
    );
    if let Some((rate, r2, t0, t1)) = l.flight {
        let _ = write!(
            s,
            "; flight: bank {} in {:.1} s ({t0:.0}-{t1:.0} s, R^2 {r2:.3})",
            if rate > 0.0 { "doubles" } else { "halves" },
            std::f64::consts::LN_2 / rate.abs()
        );
    }
    if let Some(r) = r {
        let _ = write!(
            s,
            "; final bank {:.0} deg, largest |sideslip| {:.1} deg",
            r.final_bank_rad.unwrap_or(f64::NAN) / DEG,
            r.max_abs_beta_rad.unwrap_or(f64::NAN) / DEG
        );
    }
    row(name, "spiral mode: linear model of the aero derivatives vs the flight", thesis, s, Verdict::Report)
}

/// The linear longitudinal model of a wing at its trimmed glide: CG, trim, derivatives, static margin, modes.
#[derive(Debug, Clone)]
struct Longitudinal {
    cg_x: f64,
    alpha: f64,
    speed: f64,
    flight_path: f64,
    derivs: LongitudinalDerivatives,
    reference: LongitudinalReference,
    static_margin: f64,
    modes: LongitudinalModes,
    /// Pitch inertia of the wing's panels as a homogeneous plate about the plate's own centroid (kg m^2): the
    /// least any CG can give that plate (parallel axes), `None` when the flight's inertia was not estimated.
    iyy_plate_min: Option<f64>,
}

impl Longitudinal {
    /// The modes with `Cm_q` and `Iyy` scaled by these factors, everything else as trimmed.
    fn modes_scaled(&self, cm_q: f64, iyy: f64) -> Option<LongitudinalModes> {
        let d = LongitudinalDerivatives { cm_q: self.derivs.cm_q * cm_q, ..self.derivs };
        longitudinal::modes(&d, &LongitudinalReference { iyy: self.reference.iyy * iyy, ..self.reference })
    }
}

/// The `x` in `[lo, hi]` where the monotonic `f(x)` equals `target` (bisection); `None` when not bracketed.
fn solve_monotonic(lo: f64, hi: f64, target: f64, f: impl Fn(f64) -> Option<f64>) -> Option<f64> {
    let (mut a, mut b) = (lo, hi);
    let fa = f(a)? - target;
    if fa * (f(b)? - target) > 0.0 {
        return None;
    }
    for _ in 0..60 {
        let m = 0.5 * (a + b);
        if (f(m)? - target) * fa > 0.0 { a = m } else { b = m }
    }
    Some(0.5 * (a + b))
}

/// The glide a wing trims to with the flap `flap_rad` held: `Cm(alpha) = 0` about the CG (bisection on a 0.25 deg
/// scan), the speed at which the lift carries the weight along the path, `V^2 = 2 m g cos(gamma) / (rho S CL)`,
/// and `tan(gamma) = -CD / CL` (iterated three times: the polars depend on Re), then the longitudinal derivatives
/// there (the aero library's central differences; `CD_alpha` and the `u` derivatives by central differences of
/// its coefficients) and Etkin & Reid's linear model.
fn longitudinal_at(
    wing: &Path,
    opts: &aero::LoadOptions,
    cg_vlm: [f64; 3],
    flap_rad: f64,
    mass: f64,
    (iyy, estimated): (f64, bool),
    density: f64,
) -> Result<Longitudinal> {
    let model = aero::AeroModel::load(wing, &opts.clone().with_cg(Some(cg_vlm)))
        .with_context(|| format!("loading wing {}", wing.display()))?;
    let mut ws = model.workspace();
    let rf = model.reference();
    let n = model.surfaces().len();
    let g = 9.80665;
    let point = |speed: f64, alpha: f64| aero::analysis::Point {
        speed,
        alpha,
        beta: 0.0,
        rates_hat: [0.0; 3],
        density,
        flaps_rad: vec![flap_rad; n],
    };
    let mut coef = |speed: f64, alpha: f64| aero::analysis::coefficients(&model, &point(speed, alpha), aero::analysis::Axes::Stability, &mut ws);
    let (mut speed, mut alpha, mut gamma) = (8.0, 0.0, 0.0);
    for _ in 0..3 {
        let mut bracket = None;
        let mut prev = (-2.0 * DEG, coef(speed, -2.0 * DEG)?.c_pitch);
        for i in 1..=64 {
            let a = (-2.0 + 0.25 * i as f64) * DEG;
            let cm = coef(speed, a)?.c_pitch;
            if prev.1 > 0.0 && cm <= 0.0 {
                bracket = Some((prev.0, a));
                break;
            }
            prev = (a, cm);
        }
        let (mut lo, mut hi) = bracket.with_context(|| format!("{}: no trim (Cm = 0, falling) between -2 and 14 deg at flap {:.1} deg", wing.display(), flap_rad / DEG))?;
        for _ in 0..40 {
            let mid = 0.5 * (lo + hi);
            if coef(speed, mid)?.c_pitch > 0.0 { lo = mid } else { hi = mid }
        }
        alpha = 0.5 * (lo + hi);
        let c = coef(speed, alpha)?;
        gamma = (-c.c_drag / c.c_lift).atan();
        speed = (2.0 * mass * g * gamma.cos() / (density * rf.area * c.c_lift)).sqrt();
    }
    let c0 = coef(speed, alpha)?;
    let (ha, hu) = (1e-4, 1e-3);
    let (cp, cm) = (coef(speed, alpha + ha)?, coef(speed, alpha - ha)?);
    let (up, um) = (coef(speed * (1.0 + hu), alpha)?, coef(speed * (1.0 - hu), alpha)?);
    let d = aero::analysis::derivatives(&model, &point(speed, alpha), aero::analysis::Axes::Stability, &mut ws)?;
    let derivs = LongitudinalDerivatives {
        cl: c0.c_lift,
        cd: c0.c_drag,
        cm: c0.c_pitch,
        cl_alpha: d.c_lift_alpha,
        cd_alpha: (cp.c_drag - cm.c_drag) / (2.0 * ha),
        cm_alpha: d.c_pitch_alpha,
        cl_q: d.c_lift_q,
        cm_q: d.c_pitch_q,
        cl_u: (up.c_lift - um.c_lift) / (2.0 * hu),
        cd_u: (up.c_drag - um.c_drag) / (2.0 * hu),
        cm_u: (up.c_pitch - um.c_pitch) / (2.0 * hu),
    };
    let reference = LongitudinalReference { speed, density, area: rf.area, chord: rf.chord, mass, gravity: g, flight_path: gamma, iyy };
    let modes = longitudinal::modes(&derivs, &reference).context("the longitudinal roots do not split into two pairs")?;
    let iyy_plate_min = if estimated {
        let c = dynamics::mass::MassProperties::estimate_from_plates(mass, &model.panel_quads_body(), 0.0)?.centroid_body;
        Some(iyy - mass * (c.x * c.x + c.z * c.z))
    } else {
        None
    };
    Ok(Longitudinal {
        cg_x: cg_vlm[0],
        alpha,
        speed,
        flight_path: gamma,
        derivs,
        reference,
        static_margin: aero::analysis::static_margin(&model, &d),
        modes,
        iyy_plate_min,
    })
}

/// The linear longitudinal model of the flight `out_dir` holds (summary.json's plan: CG, mass, Iyy; the flight's
/// mean symmetric flap), at the plan's CG and, for `cg_sweep`, at other CG positions (same mass and Iyy).
fn longitudinal_models(wing: &Path, opts: &aero::LoadOptions, out_dir: &Path, tr: &Trajectory, cg_sweep: &[f64]) -> Result<Vec<Longitudinal>> {
    let plan = summary_field(out_dir, &["plan"]).context("summary.json has no plan")?;
    let num = |v: &serde_json::Value, what: &str| v.as_f64().with_context(|| format!("plan.{what} is not a number"));
    let cg = plan["cg_vlm"].as_array().context("plan.cg_vlm")?;
    let cg = [num(&cg[0], "cg_vlm")?, num(&cg[1], "cg_vlm")?, num(&cg[2], "cg_vlm")?];
    let mass = num(&plan["mass_kg"], "mass_kg")?;
    let iyy = (num(&plan["inertia_body"][1][1], "inertia_body")?, plan["inertia_estimated"].as_bool().unwrap_or(false));
    let density = summary_field(out_dir, &["plan", "density"]).and_then(|v| v.as_f64()).unwrap_or(1.225);
    let all = (0, tr.len().saturating_sub(1));
    let flaps: Vec<f64> = tr.names().iter().filter(|n| n.starts_with("flap_")).filter_map(|n| mean_over(tr, n, all)).collect();
    let flap = flaps.iter().sum::<f64>() / flaps.len().max(1) as f64;
    let mut out = vec![longitudinal_at(wing, opts, cg, flap, mass, iyy, density)?];
    for &x in cg_sweep {
        out.push(longitudinal_at(wing, opts, [x, cg[1], cg[2]], flap, mass, iyy, density)?);
    }
    Ok(out)
}

/// The phugoid and short period of the linear longitudinal model beside the flight's pitch oscillation, and the
/// model at other CG positions.
fn linear_pitch_row(name: &str, thesis: &str, models: &[Longitudinal], r: &FlightResults) -> Row {
    let m = &models[0];
    let d = &m.derivs;
    let mut s = format!(
        "linear model at the trimmed glide (cg {:.4} m: alpha {:.2} deg, {:.2} m/s, path {:.2} deg; CL {:.3}, CD {:.4}, \
         CL_alpha {:.2}, CD_alpha {:.3}, Cm_alpha {:.3}, CL_q {:.2}, Cm_q {:.2}, CL_u {:.3}, CD_u {:.4}, Cm_u {:.4}): \
         static margin {:.1} % MAC, phugoid {}, short period {}; Lanchester pi sqrt2 V/g {:.2} s, CD/(sqrt2 CL) {:.3}",
        m.cg_x,
        m.alpha / DEG,
        m.speed,
        m.flight_path / DEG,
        d.cl,
        d.cd,
        d.cl_alpha,
        d.cd_alpha,
        d.cm_alpha,
        d.cl_q,
        d.cm_q,
        d.cl_u,
        d.cd_u,
        d.cm_u,
        100.0 * m.static_margin,
        m.modes.phugoid.describe(),
        m.modes.short_period.describe(),
        std::f64::consts::PI * std::f64::consts::SQRT_2 * m.speed / 9.80665,
        d.cd / (std::f64::consts::SQRT_2 * d.cl),
    );
    match &r.pitch_oscillation {
        Some(o) => {
            let _ = write!(s, "; flight: {:.2} s, zeta {:.3}", o.mean_period_s, o.damping_ratio);
        }
        None => s.push_str("; flight: no pitch oscillation"),
    }
    if models.len() > 1 {
        let sweep: Vec<String> = models[1..]
            .iter()
            .map(|k| format!("cg {:.4} m: margin {:.1} %, phugoid {}", k.cg_x, 100.0 * k.static_margin, k.modes.phugoid.describe()))
            .collect();
        let _ = write!(s, "; same wing, flap and inertia at other CGs: {}", sweep.join("; "));
    }
    row(name, "phugoid: linear model of the aero derivatives vs the flight", thesis, s, Verdict::Report)
}

/// The measured cause of a weakly damped phugoid, when the linear model at the flight's CG agrees with the flight
/// (damping ratio within 0.01): the static margin, the short period's frequency against the phugoid's, and where
/// the CG sweep's phugoid damping passes through zero (linear interpolation between the sweep's CGs).
fn pitch_cause(models: &[Longitudinal], r: &FlightResults) -> Option<String> {
    let m = &models[0];
    let (zl, o) = (m.modes.phugoid.damping_ratio()?, r.pitch_oscillation.as_ref()?);
    if (zl - o.damping_ratio).abs() > 0.01 {
        return None;
    }
    let ratio = m.modes.short_period.natural_frequency()? / m.modes.phugoid.natural_frequency()?;
    let mut s = format!(
        "measured cause: the linear model of the aero derivatives gives the same phugoid ({}) at static margin \
         {:.1} % MAC, where the phugoid couples with the short period (natural frequencies {ratio:.1}:1)",
        m.modes.phugoid.describe(),
        100.0 * m.static_margin
    );
    let mut pts: Vec<(f64, f64, f64)> =
        models.iter().filter_map(|k| Some((k.cg_x, k.static_margin, k.modes.phugoid.damping_ratio()?))).collect();
    pts.sort_by(|a, b| a.0.total_cmp(&b.0));
    if let Some(w) = pts.windows(2).find(|w| w[0].2 > 0.0 && w[1].2 <= 0.0) {
        let f = w[0].2 / (w[0].2 - w[1].2);
        let _ = write!(
            s,
            "; its damping falls as the CG moves aft ({}) and is zero at cg {:.3} m (margin {:.1} %)",
            pts.iter().map(|p| format!("{:.3} m: {:.3}", p.0, p.2)).collect::<Vec<_>>().join(", "),
            w[0].0 + f * (w[1].0 - w[0].0),
            100.0 * (w[0].1 + f * (w[1].1 - w[0].1))
        );
    }
    Some(s)
}

/// What the thesis's "the time the wing needs to balance itself is about 50 seconds" (6.2.1) asks of the optimised
/// wing's linear model, and whether the thesis's other numbers leave room for it. The phugoid needs
/// `zeta = ln 20 / (50 s w_n)` (5 % left after 50 s). Two inputs raise it: the pitch damping `Cm_q` and a smaller
/// `Iyy` (measured sensitivities, docs/thesis-wings.md). Each is bounded by the thesis: `Cm_q` by FG-WingX-02's
/// flight-test phugoid (same outline, same VLM: its period lengthens with `Cm_q` and must stay in Table 4's band),
/// `Iyy` by its inertia model (4.3: a homogeneous plate, whose least `Iyy` about any CG is the one about its own
/// centroid). Returns the text and whether the damping at both bounds together still falls short.
fn settling_cause(fg: &Longitudinal, opt: &Longitudinal) -> Option<(String, bool)> {
    let w = opt.modes.phugoid.natural_frequency()?;
    let need = 20f64.ln() / (50.0 * w);
    let zeta = |cm_q: f64, iyy: f64| opt.modes_scaled(cm_q, iyy)?.phugoid.damping_ratio();
    let fg_period = |cm_q: f64| fg.modes_scaled(cm_q, 1.0)?.phugoid.period_s();
    let (lo, hi) = PHUGOID_BAND_S;
    let cm_q_need = solve_monotonic(1.0, 5.0, need, |k| zeta(k, 1.0))?;
    let fg_at_need = fg_period(cm_q_need)?;
    let cm_q_max = solve_monotonic(1.0, 5.0, hi, fg_period)?;
    let iyy_need = solve_monotonic(0.01, 1.0, need, |k| zeta(1.0, k))?;
    let iyy_min = opt.iyy_plate_min? / opt.reference.iyy;
    let bound = zeta(cm_q_max, iyy_min)?;
    let text = format!(
        "what \"balances itself in about 50 s\" needs: phugoid zeta {need:.3} (5 % left after 50 s); the linear model \
         reaches it with Cm_q x{cm_q_need:.2}, but FG-WingX-02's flight-test phugoid (same outline and VLM) then runs \
         {fg_at_need:.2} s, outside Table 4's {lo:.1}-{hi:.1} s (Cm_q x{cm_q_max:.2} at most); or with Iyy x{iyy_need:.2}, \
         below the x{iyy_min:.2} a homogeneous plate of these panels has about its own centroid (4.3: the least Iyy of \
         any CG); at both bounds together zeta {bound:.3}, 5 % left after {:.0} s",
        20f64.ln() / (bound * w)
    );
    Some((text, bound < need && fg_at_need > hi && iyy_need < iyy_min))
}

/// Algorithm 6's Ziegler-Nichols numbers against a P-only loop at `kp_crit`: the pitch rate's oscillation from the
/// start until an elevon first reaches its 15 deg limit (the linear part). Its period is set by the loop's
/// stiffness `kp |M_delta| / Iyy`, so `(T_crit / T)^2` is the `Iyy / |M_delta|` the thesis's period implies, as a
/// multiple of Nuri's, at this flight's speed.
fn critical_oscillation_row(name: &str, tr: &Trajectory) -> Row {
    let (q, th) = ("P-only pitch loop at kp_crit = 50: oscillation", "T_crit 0.14 s, neither growing nor decaying (Algorithm 6)");
    let t = tr.time();
    let flaps: Vec<&[f64]> = tr.names().iter().filter(|n| n.starts_with("flap_")).filter_map(|n| tr.column(n)).collect();
    let (Some(rate), Some(v)) = (tr.column("q_radps"), tr.column("airspeed_mps")) else {
        return row(name, q, th, "no q or airspeed".into(), Verdict::Report);
    };
    let end = (0..t.len()).find(|&i| flaps.iter().any(|f| f[i].abs() >= 14.9 * DEG)).unwrap_or(t.len());
    match flight::signal::oscillation(&t[..end], &rate[..end], 1e-5, 0.02) {
        Ok(o) => row(
            name,
            q,
            th,
            format!(
                "period {:.3} s (periods {}) before an elevon reaches 15 deg at {:.2} s, amplitude x{:.2} per period \
                 ({:?}); at {:.2} m/s the thesis's 0.14 s implies Iyy / |M_delta| x{:.2} of Nuri's",
                o.mean_period_s,
                list(&o.periods_s, 3),
                t.get(end).copied().unwrap_or(f64::NAN),
                o.amplitude_ratio_per_period,
                o.stability,
                v[0],
                (0.14 / o.mean_period_s).powi(2)
            )
            .replace("Divergent", "grows")
            .replace("Damped", "decays")
            .replace("Neutral", "sustained"),
            Verdict::Report,
        ),
        Err(e) => row(name, q, th, format!("no oscillation before the elevons saturate: {e}"), Verdict::Report),
    }
}

/// How a curve flight leaves controlled flight: the first time a flap reaches the actuator limit (15 deg), the
/// bank and airspeed then, and the period of the flap oscillation that grew into it (turning points over the
/// 1.5 s before). The PID holds the Euler pitch angle, and `theta' = q cos(phi) - r sin(phi)`: in a steep turn
/// the loop it closes is not the one it was tuned on (thesis: Ziegler-Nichols at wings level).
fn departure_row(name: &str, tr: &Trajectory) -> Row {
    let q = "departure";
    let th = "none: 60 s of controlled flight (Figures 34-36)";
    let t = tr.time();
    let flaps: Vec<&[f64]> = tr.names().iter().filter(|n| n.starts_with("flap_")).filter_map(|n| tr.column(n)).collect();
    let Some(phi) = tr.column("phi_rad") else { return row(name, q, th, "no phi".into(), Verdict::Report) };
    let sat = (0..t.len()).find(|&i| flaps.iter().any(|f| f[i].abs() >= 14.9 * DEG));
    match sat {
        Some(i) => {
            let before = phi[..=i].iter().fold(0.0f64, |m, v| m.max(v.abs())) / DEG;
            let i0 = t.iter().position(|&x| x >= t[i] - 1.5).unwrap_or(0);
            let period = flight::signal::turning_points(&t[i0..=i], &flaps[0][i0..=i], 0.2 * DEG)
                .ok()
                .filter(|tp| tp.len() >= 3)
                .map_or("-".into(), |tp| format!("{:.2} s", 2.0 * (tp[tp.len() - 1].t - tp[0].t) / (tp.len() - 1) as f64));
            let v = tr.column("airspeed_mps").map_or(f64::NAN, |v| v[i]);
            row(
                name,
                q,
                th,
                format!(
                    "the spiral banks the wing to {before:.0} deg; at {:.2} s (bank {:.0} deg, {v:.2} m/s) the theta-hold's \
                     flap oscillation (period {period}) has grown to the 15 deg limit, then the wing tumbles",
                    t[i],
                    phi[i] / DEG
                ),
                Verdict::Report,
            )
        }
        None => row(name, q, th, "no flap reached the 15 deg limit".into(), Verdict::Report),
    }
}

/// Section 6.2.1's own measure of settling: "The dimension of the momentum in y-axis after 30 seconds is
/// 1e-4 Nm". Nuri's largest |My| over the phugoid period that follows `t0`.
fn pitch_moment_row(name: &str, tr: &Trajectory, t0: f64) -> Row {
    let q = "pitching moment |My| after 30 s";
    let th = "1e-4 N m (6.2.1)";
    let (t, Some(my)) = (tr.time(), tr.column("my_nm")) else { return row(name, q, th, "no my_nm".into(), Verdict::Report) };
    let w: Vec<f64> = (0..t.len()).filter(|&i| t[i] >= t0 && t[i] <= t0 + 5.0).map(|i| my[i].abs()).collect();
    if w.is_empty() {
        return row(name, q, th, format!("the flight ends before {t0} s"), Verdict::Report);
    }
    let at = my[t.iter().position(|&x| x >= t0).unwrap_or(0)].abs();
    row(name, q, th, format!("{at:.1e} N m at {t0:.0} s, up to {:.1e} N m over {t0:.0}-{:.0} s", w.iter().cloned().fold(0.0, f64::max), t0 + 5.0), Verdict::Report)
}

/// Best lift-to-drag ratio of a wing over an alpha sweep (-2..14 deg, 0.1 deg) at the reference's flap and
/// speed, no sideslip, and the factors on the induced drag alone and on the viscous drag alone that would move
/// the best ratio to the thesis's: how far each drag share is from what the thesis's number implies.
fn best_glide(wing: &Path, opts: &aero::LoadOptions, g: &GlideRef) -> Result<BestGlide> {
    let model = aero::AeroModel::load(wing, opts).with_context(|| format!("loading wing {}", wing.display()))?;
    let mut ws = model.workspace();
    let flaps = vec![g.flap_deg * DEG; model.surfaces().len()];
    let rf = model.reference();
    let ar = rf.span * rf.span / rf.area;
    let mut best: Option<BestGlide> = None;
    let mut at_equilibrium = None;
    // (CL, CDi, CDv) of every unstalled point.
    let mut sweep = Vec::new();
    for i in 0..=160 {
        let alpha_deg = -2.0 + 0.1 * i as f64;
        let alpha = alpha_deg * DEG;
        let point = aero::analysis::Point {
            speed: g.speed_mps,
            alpha,
            beta: 0.0,
            rates_hat: [0.0; 3],
            density: 1.225,
            flaps_rad: flaps.clone(),
        };
        let Ok(c) = aero::analysis::coefficients(&model, &point, aero::analysis::Axes::Stability, &mut ws) else { continue };
        if c.loads.stalled_strips == 0 && c.lift_to_drag.is_finite() {
            sweep.push((c.c_lift, c.c_drag_induced, c.c_drag - c.c_drag_induced));
            if g.equilibrium.is_some_and(|(a, _, _)| (a - alpha_deg).abs() < 0.05) {
                at_equilibrium = Some(c.lift_to_drag);
            }
            if best.as_ref().is_none_or(|b| c.lift_to_drag > b.ratio) {
                best = Some(BestGlide {
                    ratio: c.lift_to_drag,
                    alpha,
                    c_lift: c.c_lift,
                    induced_share: c.c_drag_induced / c.c_drag,
                    span_efficiency: c.c_lift * c.c_lift / (std::f64::consts::PI * ar * c.c_drag_induced),
                    k_induced: f64::NAN,
                    k_viscous: f64::NAN,
                    at_equilibrium: None,
                });
            }
        }
    }
    let Some(mut best) = best else { bail!("{}: no unstalled point in the alpha sweep", wing.display()) };
    // max over alpha of CL / (k_v CDv + k_i CDi) falls as either factor grows: bisect for the target.
    let target = g.thesis;
    let best_with = |ki: f64, kv: f64| sweep.iter().map(|&(cl, cdi, cdv)| cl / (ki * cdi + kv * cdv)).fold(f64::NEG_INFINITY, f64::max);
    let solve = |f: &dyn Fn(f64) -> f64| {
        let (mut lo, mut hi) = (0.0f64, 4.0f64);
        if f(lo) < target || f(hi) > target {
            return f64::NAN;
        }
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if f(mid) > target { lo = mid } else { hi = mid }
        }
        0.5 * (lo + hi)
    };
    best.k_induced = solve(&|k| best_with(k, 1.0));
    best.k_viscous = solve(&|k| best_with(1.0, k));
    best.at_equilibrium = at_equilibrium;
    Ok(best)
}

/// What [`best_glide`] measures.
#[derive(Debug, Clone)]
struct BestGlide {
    ratio: f64,
    alpha: f64,
    c_lift: f64,
    /// Induced share of CD at the best point.
    induced_share: f64,
    /// `e = CL^2 / (pi AR CDi)`, `AR = b^2 / S` of the wing's reference.
    span_efficiency: f64,
    /// Factor on CDi alone, and on CDv alone, that moves the best ratio to the thesis's.
    k_induced: f64,
    k_viscous: f64,
    /// L/D at the thesis's equilibrium alpha (`GlideRef::equilibrium`), same flap and speed.
    at_equilibrium: Option<f64>,
}

/// Copy a scenario with an absolute wing path, the output folder set, the duration capped and, if given, its
/// `[aero] force_velocity` replaced.
fn prepare(scenario: &Path, out_dir: &Path, max_duration: Option<f64>, force_velocity: Option<&str>) -> Result<PathBuf> {
    let text = std::fs::read_to_string(scenario).with_context(|| format!("reading {}", scenario.display()))?;
    let mut table: toml::Table = text.parse().with_context(|| format!("{} is not valid TOML", scenario.display()))?;
    let base = scenario.parent().unwrap_or(Path::new("."));
    if let Some(toml::Value::String(w)) = table.get("wing") {
        let abs = std::path::absolute(base.join(w)).with_context(|| format!("{}: wing `{w}`", scenario.display()))?;
        table.insert("wing".into(), toml::Value::String(abs.display().to_string()));
    }
    table.insert("output".into(), toml::Value::String(std::path::absolute(out_dir)?.display().to_string()));
    if let Some(cap) = max_duration
        && let Some(d) = table.get("duration").and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64)))
        && d > cap
    {
        table.insert("duration".into(), toml::Value::Float(cap));
    }
    if let Some(fv) = force_velocity {
        let aero = table.entry("aero").or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let Some(aero) = aero.as_table_mut() else { bail!("{}: `aero` is not a table", scenario.display()) };
        aero.insert("force_velocity".into(), toml::Value::String(fv.into()));
    }
    std::fs::create_dir_all(out_dir).with_context(|| format!("creating {}", out_dir.display()))?;
    let copy = out_dir.join("scenario.toml");
    std::fs::write(&copy, toml::to_string(&table)?).with_context(|| format!("writing {}", copy.display()))?;
    Ok(copy)
}

/// Fly one scenario with this executable's `nuri run`; returns the wall time and, when the run failed but left
/// a trajectory (a flight that blew up or hit a limit keeps what it recorded), the failure.
fn fly(scenario: &Path, out_dir: &Path, force_velocity: Option<&str>, args: &Args) -> Result<(f64, Option<String>)> {
    let copy = prepare(scenario, out_dir, args.max_duration, force_velocity)?;
    let exe = std::env::current_exe().context("finding the nuri executable")?;
    let mut cmd = Command::new(exe);
    // Plots are drawn here (the report needs them even with --reuse), not twice.
    cmd.arg("run").arg(&copy).arg("--quiet").arg("--no-plots");
    if args.in_process {
        cmd.arg("--in-process");
    }
    let start = Instant::now();
    let out = cmd.output().with_context(|| format!("starting `nuri run {}`", copy.display()))?;
    let wall = start.elapsed().as_secs_f64();
    if !out.status.success() {
        // `--quiet` keeps the terminal empty; summary.json's `end` says how the run ended.
        let text = format!("{}\n{}", String::from_utf8_lossy(&out.stderr), String::from_utf8_lossy(&out.stdout));
        let msg = match summary_field(out_dir, &["end"]).and_then(|v| v.as_str().map(String::from)) {
            Some(end) => end,
            None => text.trim().to_string(),
        };
        let what = format!("`nuri run {}` failed ({}): {msg}", scenario.display(), out.status);
        if out_dir.join("trajectory.csv").is_file() {
            return Ok((wall, Some(what)));
        }
        bail!(what);
    }
    Ok((wall, None))
}

/// A field of the run's summary.json (written by `nuri run`), if there.
fn summary_field(out_dir: &Path, path: &[&str]) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(out_dir.join("summary.json")).ok()?;
    let mut v: serde_json::Value = serde_json::from_str(&text).ok()?;
    for k in path {
        v = v.get(*k)?.clone();
    }
    Some(v)
}

/// A flown (or failed) scenario.
struct Flown {
    spec: &'static ScenarioSpec,
    wall_s: Option<f64>,
    /// The run failed after recording part of the flight.
    run_error: Option<String>,
    result: Result<(Trajectory, FlightResults)>,
    plot: Option<PathBuf>,
    /// The linear lateral model of the flight's wing, for the flights with a spiral row.
    linear: Option<Linear>,
    /// The linear longitudinal model of the flight's wing (at its CG, then the CG sweep), for the pitch rows.
    longitudinal: Option<Vec<Longitudinal>>,
}

/// Flights whose rows put the linear longitudinal model beside the flight, and the other CG positions (VLM x, m)
/// it is evaluated at: the optimised wing on FG-WingX-02's CG and between; FG-WingX-02 further forward, where its
/// margin is what the optimised wing's damped phugoid would need 3.61 cm further aft (the same outline and neutral
/// point), to show what that does to the flight-test period (docs/thesis-wings.md).
const LONGITUDINAL_ROWS: &[(&str, &[f64])] =
    &[("phugoid-flight-test", &[0.19, 0.2]), ("fg-wingx-02-stability", &[]), ("optimised-stable", &[0.21, 0.22, 0.23, 0.24, 0.25])];

/// Flights whose rows put the linear lateral model beside the flight.
const LINEAR_ROWS: &[&str] = &["fg-wingx-02-spiral", "unstable-pid", "unstable-curve-flight"];

pub fn run(args: Args) -> Result<i32> {
    let specs: Vec<&'static ScenarioSpec> =
        SCENARIOS.iter().filter(|s| args.only.is_empty() || args.only.iter().any(|o| o == s.name)).collect();
    if specs.is_empty() {
        let names: Vec<&str> = SCENARIOS.iter().map(|s| s.name).collect();
        bail!("--only matches no scenario (known: {})", names.join(", "));
    }
    let plot_dir = args.report.with_extension("");
    std::fs::create_dir_all(&plot_dir).with_context(|| format!("creating {}", plot_dir.display()))?;
    let mut flown = Vec::new();
    let mut glide_best: Vec<(GlideRef, Result<BestGlide>)> = Vec::new();
    for spec in specs {
        let scenario = args.scenarios.join(format!("{}.toml", spec.file));
        let out_dir = args.work.join(spec.name);
        // The models beside the flight load the wing as the flight did: from the copy `prepare` wrote.
        let flown_scenario = out_dir.join("scenario.toml");
        eprintln!("validate: {}", spec.name);
        let (mut wall_s, mut run_error) = (None, None);
        let result = (|| -> Result<(Trajectory, FlightResults)> {
            if !args.reuse {
                let (w, e) = fly(&scenario, &out_dir, spec.force_velocity, &args)?;
                (wall_s, run_error) = (Some(w), e);
            }
            let tr = Trajectory::read_csv(&out_dir.join("trajectory.csv"))?;
            let r = flight::analyze(&tr);
            Ok((tr, r))
        })();
        let mut plot = None;
        if let Ok((tr, _)) = &result
            && !tr.is_empty()
        {
            // A plot that cannot be drawn loses the picture, not the row.
            match crate::plot::run_plots(tr, &out_dir.join("plots")) {
                Ok(files) => {
                    if let Some(ov) = files.iter().find(|p| p.ends_with("overview.png")) {
                        let dest = plot_dir.join(format!("{}.png", spec.name));
                        std::fs::copy(ov, &dest)
                            .with_context(|| format!("copying {} to {}", ov.display(), dest.display()))?;
                        plot = Some(dest);
                    }
                }
                Err(e) => eprintln!("validate: {}: plots: {e:#}", spec.name),
            }
        }
        if let Some(g) = spec.best_glide {
            let aero = scenario_aero(&scenario);
            glide_best.push((g, aero.and_then(|(w, o)| best_glide(&w, &o, &g))));
        }
        let mut linear = None;
        if LINEAR_ROWS.contains(&spec.name)
            && let Ok((tr, r)) = &result
        {
            // The curve flight's reference is its trim before Table 11's first aileron input at 3 s.
            let before = (spec.name == "unstable-curve-flight").then_some(3.0);
            match scenario_aero(&flown_scenario).and_then(|(w, o)| linear_model(&w, &o, &out_dir, tr, r, before)) {
                Ok(l) => linear = Some(l),
                Err(e) => eprintln!("validate: {}: linear lateral model: {e:#}", spec.name),
            }
        }
        let mut longitudinal = None;
        if let Some(&(_, sweep)) = LONGITUDINAL_ROWS.iter().find(|(n, _)| *n == spec.name)
            && let Ok((tr, _)) = &result
        {
            match scenario_aero(&flown_scenario).and_then(|(w, o)| longitudinal_models(&w, &o, &out_dir, tr, sweep)) {
                Ok(l) => longitudinal = Some(l),
                Err(e) => eprintln!("validate: {}: linear longitudinal model: {e:#}", spec.name),
            }
        }
        flown.push(Flown { spec, wall_s, run_error, result, plot, linear, longitudinal });
    }
    let rows = assemble(&flown, &glide_best);
    let md = report(&args, &flown, &rows, &plot_dir);
    std::fs::write(&args.report, md).with_context(|| format!("writing {}", args.report.display()))?;
    let failed = rows.iter().filter(|r| r.verdict == Verdict::Fail).count();
    eprintln!("validate: {} rows, {failed} failed; wrote {}", rows.len(), args.report.display());
    Ok(if failed == 0 { 0 } else { 1 })
}

/// The wing file a scenario names, resolved like `nuri run` resolves it, and its `[aero]` options.
fn scenario_aero(scenario: &Path) -> Result<(PathBuf, aero::LoadOptions)> {
    let s = nuri_protocol::scenario::Scenario::load(scenario)?;
    let opts = aero::LoadOptions::from_table(s.section("aero"), &s.path)?;
    Ok((s.wing, opts))
}

/// The optimised wing's failed pitch rows become explained misses when [`settling_cause`] shows, from the flight
/// test's and the optimised wing's linear models, that the thesis leaves no room for its 50 s.
fn explain_settling(flown: &[Flown], rows: &mut [Row]) {
    let model = |name: &str| flown.iter().find(|f| f.spec.name == name)?.longitudinal.as_deref()?.first();
    let (Some(fg), Some(opt)) = (model("phugoid-flight-test"), model("optimised-stable")) else { return };
    let Some((text, explained)) = settling_cause(fg, opt) else { return };
    for r in rows.iter_mut().filter(|r| r.scenario == "optimised-stable") {
        if r.quantity == "pitch stability" || r.quantity.starts_with("time to settle") {
            let miss = explained && r.verdict == Verdict::Fail;
            let _ = write!(r.nuri, "; {}{text}", if miss { "the thesis's other numbers exclude it (measured): " } else { "" });
            if miss {
                r.verdict = Verdict::Explained;
            }
        }
    }
}

fn assemble(flown: &[Flown], glide_best: &[(GlideRef, Result<BestGlide>)]) -> Vec<Row> {
    let mut rows = Vec::new();
    for f in flown {
        if let Some(e) = &f.run_error {
            let end = f.result.as_ref().map_or(f64::NAN, |(_, r)| r.end_s);
            rows.push(row(f.spec.name, "flight", f.spec.what, format!("ended at {end:.2} s: {e}"), Verdict::Fail));
        }
        match &f.result {
            Ok((tr, r)) => {
                let mut rs = rows_for(f.spec.name, tr, r, f.linear.as_ref());
                if let Some(l) = f.longitudinal.as_deref().filter(|l| !l.is_empty()) {
                    let at = rs.iter().position(|x| x.quantity == "pitch stability");
                    let thesis = at.map_or(String::new(), |i| rs[i].thesis.clone());
                    if let Some(i) = at
                        && rs[i].verdict == Verdict::Fail
                        && let Some(cause) = pitch_cause(l, r)
                    {
                        let _ = write!(rs[i].nuri, "; {cause}");
                    }
                    rs.insert(at.map_or(rs.len(), |i| i + 1), linear_pitch_row(f.spec.name, &thesis, l, r));
                }
                rows.extend(rs)
            }
            Err(e) => rows.push(row(f.spec.name, "flight", f.spec.what, format!("failed: {e:#}"), Verdict::Fail)),
        }
    }
    explain_settling(flown, &mut rows);
    let mut got = Vec::new();
    for (g, res) in glide_best {
        let q = format!("best glide ratio, {} (alpha sweep, flap {} deg)", g.wing, g.flap_deg);
        match res {
            Ok(b) => {
                got.push((g.thesis, b.ratio));
                let e = b.ratio;
                let mut nuri = format!(
                    "{e:.2} at alpha {:.1} deg (CL {:.3}; induced drag {:.0} % of CD, span efficiency {:.2}); \
                     {} needs CDi x{:.2} (span efficiency {:.2}) or CDv x{:.2}: the thesis's VLM gives \
                     \"too high [glide numbers] caused by too small induced drag values\" (4.2.8, Figure 19)",
                    b.alpha / DEG,
                    b.c_lift,
                    100.0 * b.induced_share,
                    b.span_efficiency,
                    g.thesis,
                    b.k_induced,
                    b.span_efficiency / b.k_induced,
                    b.k_viscous,
                );
                let mut verdict = Verdict::of((e - g.thesis).abs() <= GLIDE_TOL * g.thesis);
                if let Some((alpha_eq, gamma_deg, table)) = g.equilibrium {
                    // The thesis's own Simulink model at its equilibrium "at best glide ratio" (Tables 8, 9).
                    let sim = 1.0 / (gamma_deg * DEG).tan();
                    if verdict == Verdict::Fail && (e - sim).abs() <= GLIDE_TOL * sim {
                        verdict = Verdict::Explained;
                        let _ = write!(
                            nuri,
                            "; measured cause: the thesis's {} is XFLR's VLM ({}), while its own simulation \
                             glides at {gamma_deg} deg at its best-glide equilibrium ({table}), a glide ratio of \
                             {sim:.1}: Nuri's {e:.2} lies {:+.1} % from that",
                            g.thesis,
                            g.section,
                            100.0 * (e / sim - 1.0)
                        );
                    }
                    let eq = b.at_equilibrium.map_or("not in the sweep (stalled)".into(), |x| {
                        format!("{x:.2} ({:+.1} %)", 100.0 * (x / sim - 1.0))
                    });
                    rows.push(row(
                        "wings",
                        &format!(
                            "glide ratio at the thesis's equilibrium point, {} ({table}: alpha {alpha_eq} deg, flap {} deg, {} m/s)",
                            g.wing, g.flap_deg, g.speed_mps
                        ),
                        &format!("{sim:.1} (glide angle {gamma_deg} deg, the thesis's own simulation)"),
                        eq,
                        Verdict::Report,
                    ));
                }
                rows.push(row("wings", &q, &format!("{} (XFLR's VLM, {})", g.thesis, g.section), nuri, verdict));
            }
            Err(e) => rows.push(row("wings", &q, &format!("{}", g.thesis), format!("failed: {e:#}"), Verdict::Fail)),
        }
    }
    if got.len() >= 2 {
        // Same order as the thesis: sort by the thesis value, Nuri's must increase too.
        got.sort_by(|a, b| a.0.total_cmp(&b.0));
        let kept = got.windows(2).all(|w| w[1].1 > w[0].1);
        rows.push(row(
            "wings",
            "order of the best glide ratios",
            "FG-WingX-02 < optimised < unstable (7)",
            list(&got.iter().map(|g| g.1).collect::<Vec<_>>(), 2),
            Verdict::of(kept),
        ));
    }
    rows
}

fn report(args: &Args, flown: &[Flown], rows: &[Row], plot_dir: &Path) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Validation against the thesis\n");
    let _ = writeln!(
        s,
        "Written by `nuri validate{}{}` (do not edit by hand). Every number on the Nuri side is measured from the \
         flight's `trajectory.csv` by `src/flight` (periods from interpolated turning points of theta, glide ratio \
         from the path over ground and the altitude lost in the settled part, see `flight::SettleCriteria`).\n",
        if args.in_process { " --in-process" } else { "" },
        args.max_duration.map_or(String::new(), |d| format!(" --max-duration {d}"))
    );
    if let Ok(o) = Command::new("git").args(["describe", "--always", "--dirty"]).output()
        && o.status.success()
    {
        let _ = writeln!(s, "Source: commit `{}`.\n", String::from_utf8_lossy(&o.stdout).trim());
    }
    let pass = rows.iter().filter(|r| r.verdict == Verdict::Pass).count();
    let fail = rows.iter().filter(|r| r.verdict == Verdict::Fail).count();
    let explained = rows.iter().filter(|r| r.verdict == Verdict::Explained).count();
    let _ = writeln!(
        s,
        "{pass} pass, {fail} fail, {explained} explained (missed, with a measured cause), {} reported without a criterion.\n",
        rows.len() - pass - fail - explained
    );
    let _ = writeln!(s, "| scenario | quantity | thesis | Nuri | result |\n| --- | --- | --- | --- | --- |");
    for r in rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} |",
            r.scenario,
            r.quantity.replace('|', "\\|"),
            r.thesis.replace('|', "\\|"),
            r.nuri.replace('|', "\\|").replace('\n', " "),
            r.verdict.cell()
        );
    }
    let _ = writeln!(s, "\n## Flights\n");
    let rel = plot_dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    for f in flown {
        let _ = writeln!(s, "### {}\n\n{}.", f.spec.name, f.spec.what);
        if let Some(w) = f.wall_s {
            let rtf = summary_field(&args.work.join(f.spec.name), &["timing", "real_time_factor"])
                .and_then(|v| v.as_f64())
                .map_or(String::new(), |x| format!(", {x:.0}x real time (summary.json)"));
            let _ = writeln!(s, "Wall time of `nuri run` {w:.2} s{rtf}.");
        }
        if let Some(e) = &f.run_error {
            let _ = writeln!(s, "\nThe run failed after recording part of the flight: {e}");
        }
        match &f.result {
            Ok((_, r)) => {
                let _ = writeln!(s, "\n```\n{}```\n", r);
            }
            Err(e) => {
                let _ = writeln!(s, "\nFailed: {e:#}\n");
            }
        }
        if f.plot.is_some() {
            let _ = writeln!(s, "![{}]({rel}/{}.png)\n", f.spec.name, f.spec.name);
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flight::synthetic::{Sample, flight};

    fn rows_of(name: &str, tr: &Trajectory) -> Vec<Row> {
        rows_for(name, tr, &flight::analyze(tr), None)
    }

    /// A phugoid about a glide: gamma = g0 + A e^{-st} sin(2 pi t / T).
    fn phugoid(period: f64) -> Trajectory {
        flight(40.0, 0.01, 200.0, |t| {
            let w = 2.0 * std::f64::consts::PI / period;
            let mut x = Sample::glide(7.0, -(1.0f64 / 22.0).atan() + 0.1 * (-0.1 * t).exp() * (w * t).sin(), 4.0 * DEG);
            x.beta = 3.0 * DEG * (-0.3 * t).exp();
            x
        })
    }

    #[test]
    fn phugoid_rows_pass_inside_the_band_and_fail_outside() {
        let rows = rows_of("phugoid-flight-test", &phugoid(5.6));
        assert_eq!(rows[0].verdict, Verdict::Pass, "{rows:?}");
        assert!(rows[0].nuri.starts_with("5.60, 5.60, 5.60"), "{}", rows[0].nuri);
        assert_eq!(rows[1].verdict, Verdict::Pass);
        let rows = rows_of("phugoid-flight-test", &phugoid(6.3));
        assert_eq!(rows[0].verdict, Verdict::Fail, "6.3 s is outside 5.1-6.1: {rows:?}");
    }

    #[test]
    fn settled_glide_row_is_reported_and_sideslip_decay_judged() {
        let rows = rows_of("optimised-stable", &phugoid(5.6));
        let g = rows.iter().find(|r| r.quantity.starts_with("glide ratio")).unwrap();
        // Reported beside the thesis's best value (the flight glides at its trim, not at the best point).
        assert_eq!(g.verdict, Verdict::Report, "{g:?}");
        let e: f64 = g.nuri.split(' ').next().unwrap().parse().unwrap();
        assert!((e - 22.0).abs() < 0.005 * 22.0, "{g:?}");
        // The Dutch roll of the 3 deg start: damped (x0.5 per half period) passes, growing fails.
        let dutch = |sigma: f64| {
            flight(20.0, 0.01, 100.0, move |t| {
                let mut x = Sample::glide(7.25, -(1.0f64 / 22.0).atan(), 4.0 * DEG);
                x.beta = 3.0 * DEG * (sigma * t).exp() * (2.0 * std::f64::consts::PI * t / 3.0).cos();
                x
            })
        };
        let sideslip = |tr: &Trajectory| rows_of("unstable-pid", tr).into_iter().find(|r| r.quantity.starts_with("sideslip")).unwrap();
        let s = sideslip(&dutch(-0.46));
        assert_eq!(s.verdict, Verdict::Pass, "{s:?}");
        assert!(s.nuri.contains(" x0.5"), "e^(-0.46 t) over 1.5 s is x0.50: {s:?}");
        assert_eq!(sideslip(&dutch(0.05)).verdict, Verdict::Fail);
    }

    #[test]
    fn open_loop_row_needs_a_divergence() {
        let lam = std::f64::consts::LN_2 / 0.5;
        let div = flight(6.0, 0.01, 100.0, |t| {
            let mut x = Sample::glide(7.25, 0.0, 4.0 * DEG);
            x.theta = Some(0.1 * DEG * (lam * t).exp());
            x
        });
        let rows = rows_of("unstable-open-loop", &div);
        assert_eq!(rows[0].verdict, Verdict::Pass, "{rows:?}");
        assert!(rows[0].nuri.starts_with("0.50"), "{rows:?}");
        let rows = rows_of("unstable-open-loop", &phugoid(5.6));
        assert_eq!(rows[0].verdict, Verdict::Fail, "{rows:?}");
    }

    #[test]
    fn glide_order_and_report_table() {
        let g = |wing, thesis| GlideRef { wing, thesis, section: "6", flap_deg: 0.0, speed_mps: 7.0, equilibrium: None };
        let p = |e| Ok(best(e, None));
        let best = vec![(g("a", 23.0), p(21.0)), (g("b", 24.0), p(23.5)), (g("c", 26.0), p(23.0))];
        let rows = assemble(&[], &best);
        assert_eq!(rows.len(), 4);
        assert_eq!(rows[0].verdict, Verdict::Pass);
        assert_eq!(rows[2].verdict, Verdict::Fail, "23 vs 26 is 11.5 % off");
        assert_eq!(rows[3].verdict, Verdict::Fail, "23.5 > 23: order broken");
        let args = Args {
            scenarios: "s".into(),
            report: "r.md".into(),
            work: "w".into(),
            max_duration: None,
            only: vec![],
            in_process: false,
            reuse: false,
        };
        let md = report(&args, &[], &rows, Path::new("r"));
        assert!(md.contains("| wings | order of the best glide ratios |"), "{md}");
        assert!(md.contains("2 pass, 2 fail, 0 explained"), "{md}");
    }

    fn best(ratio: f64, at_equilibrium: Option<f64>) -> BestGlide {
        BestGlide {
            ratio,
            alpha: 0.1,
            c_lift: 0.5,
            induced_share: 0.3,
            span_efficiency: 0.9,
            k_induced: 0.7,
            k_viscous: 0.8,
            at_equilibrium,
        }
    }

    #[test]
    fn a_best_glide_miss_is_explained_only_within_ten_percent_of_the_thesis_simulation() {
        // Table 9: 2.72 deg is a glide ratio of 21.04.
        let g = GlideRef { wing: "u", thesis: 26.0, section: "6.4.2", flap_deg: 0.0, speed_mps: 7.25, equilibrium: Some((6.0, 2.72, "Table 9")) };
        let rows = assemble(&[], &[(g, Ok(best(22.54, Some(22.3))))]);
        assert_eq!(rows.len(), 2);
        assert!(rows[0].quantity.starts_with("glide ratio at the thesis's equilibrium point"), "{:?}", rows[0]);
        assert!(rows[0].thesis.starts_with("21.0 ") && rows[0].nuri.starts_with("22.30 (+5.9 %)"), "{:?}", rows[0]);
        assert_eq!(rows[1].verdict, Verdict::Explained, "{:?}", rows[1]);
        assert!(rows[1].nuri.contains("+7.1 % from that"), "{}", rows[1].nuri);
        let rows = assemble(&[], &[(g, Ok(best(23.5, None)))]);
        assert_eq!(rows[1].verdict, Verdict::Pass, "within 10 % of 26 itself");
        let rows = assemble(&[], &[(g, Ok(best(18.5, None)))]);
        assert_eq!(rows[1].verdict, Verdict::Fail, "12 % below 21.0 and 29 % below 26");
    }

    #[test]
    fn curve_sideslip_is_bounded_and_below_its_peak_at_the_end() {
        // Peak during the inputs, then the steady turn's sideslip: pass; growing to the end: fail.
        let turn = |late: f64| {
            flight(60.0, 0.01, 200.0, move |t| {
                let mut x = Sample::glide(7.0, -(1.0f64 / 21.0).atan(), 4.0 * DEG);
                x.beta = if (6.0..9.0).contains(&t) { 5.0 * DEG } else if t >= 9.0 { late * DEG } else { 0.0 };
                x
            })
        };
        let r = curve_sideslip_row("c", &turn(3.0));
        assert_eq!(r.verdict, Verdict::Pass, "{r:?}");
        assert!(r.nuri.starts_with("5.00 deg at 6.0 s; last quarter up to 3.00 deg"), "{}", r.nuri);
        assert_eq!(curve_sideslip_row("c", &turn(6.0)).verdict, Verdict::Fail);
    }

    #[test]
    fn prepare_makes_wing_absolute_and_caps_duration() {
        let dir = std::env::temp_dir().join(format!("nuri-validate-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("scen")).unwrap();
        let scen = dir.join("scen/x.toml");
        std::fs::write(&scen, "wing = \"../wings/w.toml\"\nduration = 60.0\n[rates]\ndynamics_hz = 1000\n").unwrap();
        let copy = prepare(&scen, &dir.join("out"), Some(10.0), Some("local")).unwrap();
        let t: toml::Table = std::fs::read_to_string(&copy).unwrap().parse().unwrap();
        std::fs::remove_dir_all(&dir).unwrap();
        let wing = t["wing"].as_str().unwrap();
        assert!(Path::new(wing).is_absolute() && wing.ends_with("scen/../wings/w.toml"), "{wing}");
        assert_eq!(t["duration"].as_float(), Some(10.0));
        assert!(t["output"].as_str().unwrap().ends_with("/out"));
        assert_eq!(t["rates"]["dynamics_hz"].as_integer(), Some(1000));
        assert_eq!(t["aero"]["force_velocity"].as_str(), Some("local"));
    }
}
