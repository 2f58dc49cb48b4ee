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

mod glide;
mod phugoid;
mod rows;
mod spiral;
#[cfg(test)]
mod tests;

use glide::*;
use phugoid::*;
use rows::*;
use spiral::*;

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
        name: PID_LOCAL,
        file: "unstable-pid",
        force_velocity: Some("local"),
        what: "the same PID flight with Nuri's default force (Kutta-Joukowski with the local velocity): its faster \
               spiral",
        best_glide: None,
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
/// The PID flight flown with the local velocity in the force (reported beside the thesis's).
const PID_LOCAL: &str = "unstable-pid-local";

/// The flights flown again with Nuri's own force beside the thesis's: their rows report, they do not judge.
const LOCAL_VARIANTS: &[&str] = &[CURVE_LOCAL, PID_LOCAL];

/// Mean of a column over rows `i0..=i1`.
fn mean_over(tr: &Trajectory, name: &str, (i0, i1): (usize, usize)) -> Option<f64> {
    let c = tr.column(name)?;
    Some(c[i0..=i1].iter().sum::<f64>() / (i1 + 1 - i0) as f64)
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
const LINEAR_ROWS: &[&str] = &["fg-wingx-02-spiral", "unstable-pid", PID_LOCAL, "unstable-curve-flight"];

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
