//! `nuri analyze WING.toml`: one point, stability derivatives, an alpha sweep (CSV + PNG), a mesh plot.
//!
//! Forces are reported in wind axes, moments about the CG in body axes (or stability axes with `--axes
//! stability`, as AVL prints them): roll right, pitch up, yaw nose right positive. Degrees at this edge only.

mod draw;

use std::fmt::Write as _;
use std::path::PathBuf;

use aero::analysis::{self, Axes, Coefficients, Derivatives, Point};
use aero::{AeroModel, LoadOptions};
use anyhow::{Context, Result, bail};
use nalgebra::Vector3;

/// Arguments of `nuri analyze`.
#[derive(clap::Args)]
pub struct Args {
    /// Wing file (TOML, see docs/config.md).
    pub wing: PathBuf,
    /// Angle of attack in degrees, or a sweep FROM:TO:STEP (e.g. -4:12:1).
    #[arg(long, default_value = "4", allow_hyphen_values = true)]
    pub alpha: String,
    /// Sideslip in degrees (positive: wind from the right).
    #[arg(long, default_value_t = 0.0, allow_hyphen_values = true)]
    pub beta: f64,
    /// Airspeed in m/s.
    #[arg(long, default_value_t = 15.0)]
    pub speed: f64,
    /// Body rates P,Q,R in rad/s.
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 3,
        allow_hyphen_values = true,
        value_name = "P,Q,R"
    )]
    pub rates: Option<Vec<f64>>,
    /// Flap deflection NAME=DEG (trailing edge down positive); repeat per surface.
    #[arg(long = "flap", value_name = "NAME=DEG", allow_hyphen_values = true)]
    pub flaps: Vec<String>,
    /// Air density in kg/m^3.
    #[arg(long, default_value_t = 1.225)]
    pub density: f64,
    /// Moment reference point X,Y,Z in geometry axes (m), overriding the wing file's [mass] cg.
    #[arg(
        long,
        value_delimiter = ',',
        num_args = 3,
        allow_hyphen_values = true,
        value_name = "X,Y,Z"
    )]
    pub cg: Option<Vec<f64>>,
    /// Axes of the moments and derivatives.
    #[arg(long, value_enum, default_value = "body")]
    pub axes: AxesArg,
    /// Velocity in the Kutta-Joukowski force, overriding the wing file's [vlm] force_velocity: `local` (with the
    /// rotation omega x r) or `freestream` (the thesis's eq. 24: the rates enter only the boundary condition).
    #[arg(long, value_enum)]
    pub force_velocity: Option<ForceVelocityArg>,
    /// Also compute stability and control derivatives.
    #[arg(long)]
    pub derivatives: bool,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
    /// Draw the panel mesh (top, front, side view) and the spanwise lift distribution to this SVG or PNG file.
    #[arg(long, value_name = "FILE")]
    pub mesh: Option<PathBuf>,
    /// Output CSV of a sweep (default: <wing name>-polar.csv in the current folder; the PNG sits beside it).
    #[arg(long, value_name = "FILE")]
    pub out: Option<PathBuf>,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum ForceVelocityArg {
    Local,
    Freestream,
}

#[derive(Clone, Copy, clap::ValueEnum)]
pub enum AxesArg {
    Body,
    Stability,
}

pub fn run(args: Args) -> Result<i32> {
    let opts = LoadOptions {
        cg_vlm: args.cg.as_ref().map(|v| [v[0], v[1], v[2]]),
        force_velocity: args.force_velocity.map(|f| match f {
            ForceVelocityArg::Local => aero::ForceVelocity::Local,
            ForceVelocityArg::Freestream => aero::ForceVelocity::Freestream,
        }),
    };
    let model = AeroModel::load(&args.wing, &opts)
        .with_context(|| format!("loading {}", args.wing.display()))?;
    let axes = match args.axes {
        AxesArg::Body => Axes::Body,
        AxesArg::Stability => Axes::Stability,
    };
    if !(args.speed.is_finite() && args.speed > 0.0) {
        bail!(
            "--speed must be a positive number of m/s, got {}",
            args.speed
        );
    }
    let flaps = parse_flaps(&model, &args.flaps)?;
    let alphas = parse_alpha(&args.alpha)?;
    let rates_body = match &args.rates {
        Some(r) => Vector3::new(r[0], r[1], r[2]),
        None => Vector3::zeros(),
    };
    let point_at = |alpha_deg: f64| -> Point {
        let alpha = alpha_deg.to_radians();
        let r = model.reference();
        // Body rates -> non-dimensional rates in the chosen axes.
        let w = match axes {
            Axes::Body => rates_body,
            Axes::Stability => {
                let (s, c) = alpha.sin_cos();
                Vector3::new(
                    rates_body.x * c + rates_body.z * s,
                    rates_body.y,
                    -rates_body.x * s + rates_body.z * c,
                )
            }
        };
        let k = 1.0 / (2.0 * args.speed);
        Point {
            speed: args.speed,
            alpha,
            beta: args.beta.to_radians(),
            rates_hat: [w.x * r.span * k, w.y * r.chord * k, w.z * r.span * k],
            density: args.density,
            flaps_rad: flaps.clone(),
        }
    };
    let mut ws = model.workspace();
    if let Some(path) = &args.mesh {
        let p = point_at(alphas[0]);
        let dist = model.distribution(&analysis::condition(&model, &p, axes), &p.flaps_rad)?;
        draw::mesh(&model, &dist, path)?;
        if !args.json {
            println!("mesh plot: {}", path.display());
        }
    }
    if alphas.len() == 1 {
        let p = point_at(alphas[0]);
        let c = analysis::coefficients(&model, &p, axes, &mut ws)?;
        let dist = model.distribution(&analysis::condition(&model, &p, axes), &p.flaps_rad)?;
        let d = analysis::derivatives(&model, &p, axes, &mut ws)?;
        let x_np = analysis::neutral_point(&model, &d);
        if args.json {
            println!(
                "{}",
                point_json(
                    &model,
                    &p,
                    axes,
                    &c,
                    dist.cdi_trefftz,
                    &d,
                    x_np,
                    args.derivatives
                )
            );
        } else {
            print!(
                "{}",
                point_table(
                    &model,
                    &p,
                    axes,
                    &c,
                    dist.cdi_trefftz,
                    &d,
                    x_np,
                    args.derivatives
                )
            );
        }
        return Ok(0);
    }
    sweep(&model, &args, axes, &alphas, &point_at, &mut ws)
}

fn parse_flaps(model: &AeroModel, given: &[String]) -> Result<Vec<f64>> {
    let mut flaps = vec![0.0; model.surfaces().len()];
    for g in given {
        let Some((name, deg)) = g.split_once('=') else {
            bail!("--flap `{g}`: expected NAME=DEG")
        };
        let Some(i) = model.surfaces().iter().position(|s| s == name.trim()) else {
            bail!(
                "--flap `{g}`: no control surface `{name}`; this wing has: {}",
                if model.surfaces().is_empty() {
                    "none".into()
                } else {
                    model.surfaces().join(", ")
                }
            )
        };
        let d: f64 = deg
            .trim()
            .parse()
            .with_context(|| format!("--flap `{g}`: `{deg}` is not a number of degrees"))?;
        if !(d.is_finite() && d.abs() < 60.0) {
            bail!("--flap `{g}`: deflection must be within +-60 degrees");
        }
        flaps[i] = d.to_radians();
    }
    Ok(flaps)
}

fn parse_alpha(s: &str) -> Result<Vec<f64>> {
    let parts: Vec<&str> = s.split(':').collect();
    let num = |t: &str| {
        t.trim()
            .parse::<f64>()
            .with_context(|| format!("--alpha `{s}`: `{t}` is not a number of degrees"))
    };
    match parts.len() {
        1 => Ok(vec![num(parts[0])?]),
        3 => {
            let (a, b, st) = (num(parts[0])?, num(parts[1])?, num(parts[2])?);
            if !(st > 0.0) || b < a || (b - a) / st > 2000.0 {
                bail!("--alpha `{s}`: need FROM <= TO and 0 < STEP, at most 2000 points");
            }
            let n = ((b - a) / st + 1e-9).floor() as usize;
            Ok((0..=n).map(|k| a + k as f64 * st).collect())
        }
        _ => bail!("--alpha `{s}`: expected DEG or FROM:TO:STEP"),
    }
}

fn axes_name(axes: Axes) -> &'static str {
    match axes {
        Axes::Body => "body",
        Axes::Stability => "stability",
    }
}

#[allow(clippy::too_many_arguments)]
fn point_table(
    model: &AeroModel,
    p: &Point,
    axes: Axes,
    c: &Coefficients,
    cdi_ff: f64,
    d: &Derivatives,
    x_np: f64,
    with_derivs: bool,
) -> String {
    let r = model.reference();
    let mut s = String::new();
    let _ = writeln!(s, "wing      {} ({})", model.name(), model.path().display());
    let _ = writeln!(
        s,
        "mesh      {} panels, {} strips; S_ref {:.4} m^2, c_ref {:.4} m, b_ref {:.4} m, cg x {:.4} m",
        model.panel_count(),
        model.mesh().strips.len(),
        r.area,
        r.chord,
        r.span,
        r.cg_vlm[0]
    );
    let flaps: Vec<String> = model
        .surfaces()
        .iter()
        .zip(&p.flaps_rad)
        .map(|(n, d)| format!("{n}={:.2}", d.to_degrees()))
        .collect();
    let _ = writeln!(
        s,
        "state     alpha {:.3} deg, beta {:.3} deg, V {:.2} m/s, rho {:.4} kg/m^3, p^ q^ r^ {:.4} {:.4} {:.4}{}",
        p.alpha.to_degrees(),
        p.beta.to_degrees(),
        p.speed,
        p.density,
        p.rates_hat[0],
        p.rates_hat[1],
        p.rates_hat[2],
        if flaps.is_empty() {
            String::new()
        } else {
            format!(", flaps {}", flaps.join(" "))
        }
    );
    let _ = writeln!(
        s,
        "forces    CL {:9.5}   CD {:9.5}   CDi {:9.5} (Trefftz {:.5})   CDv {:9.5}   CY {:9.5}   L/D {:.2}",
        c.c_lift, c.c_drag, c.c_drag_induced, cdi_ff, c.c_drag_viscous, c.c_side, c.lift_to_drag
    );
    let _ = writeln!(
        s,
        "moments   Cl {:9.5}   Cm {:9.5}   Cn {:9.5}   ({} axes, about the CG)",
        c.c_roll,
        c.c_pitch,
        c.c_yaw,
        axes_name(axes)
    );
    let _ = writeln!(
        s,
        "stability x_np {:.4} m, static margin {:.1} % c_ref, stalled strips {}",
        x_np,
        100.0 * (x_np - r.cg_vlm[0]) / r.chord,
        c.loads.stalled_strips
    );
    if with_derivs {
        let _ = writeln!(
            s,
            "derivatives (per rad; rates p b/2V, q c/2V, r b/2V; {} axes)",
            axes_name(axes)
        );
        let _ = writeln!(
            s,
            "  CL_alpha {:9.4}   Cm_alpha {:9.4}   CY_beta {:9.4}   Cl_beta {:9.5}   Cn_beta {:9.5}",
            d.c_lift_alpha, d.c_pitch_alpha, d.c_side_beta, d.c_roll_beta, d.c_yaw_beta
        );
        let _ = writeln!(
            s,
            "  Cl_p     {:9.4}   Cm_q     {:9.4}   Cn_r    {:9.5}   Cl_r    {:9.5}   Cn_p    {:9.5}",
            d.c_roll_p, d.c_pitch_q, d.c_yaw_r, d.c_roll_r, d.c_yaw_p
        );
        for cd in &d.controls {
            let _ = writeln!(
                s,
                "  {:<14} CL_d {:8.4}   Cm_d {:8.4}   Cl_d {:8.4}   Cn_d {:8.5}",
                cd.surface, cd.c_lift_d, cd.c_pitch_d, cd.c_roll_d, cd.c_yaw_d
            );
        }
    }
    s
}

#[allow(clippy::too_many_arguments)]
fn point_json(
    model: &AeroModel,
    p: &Point,
    axes: Axes,
    c: &Coefficients,
    cdi_ff: f64,
    d: &Derivatives,
    x_np: f64,
    with_derivs: bool,
) -> String {
    let r = model.reference();
    let finite = |v: f64| {
        if v.is_finite() {
            serde_json::json!(v)
        } else {
            serde_json::Value::Null
        }
    };
    let mut o = serde_json::json!({
        "wing": model.name(),
        "axes": axes_name(axes),
        "alpha_deg": p.alpha.to_degrees(), "beta_deg": p.beta.to_degrees(), "speed": p.speed, "density": p.density,
        "flaps_deg": model.surfaces().iter().zip(&p.flaps_rad).map(|(n, d)| (n.clone(), serde_json::json!(d.to_degrees()))).collect::<serde_json::Map<_, _>>(),
        "CL": c.c_lift, "CD": c.c_drag, "CDi": c.c_drag_induced, "CDi_trefftz": cdi_ff, "CDv": c.c_drag_viscous, "CY": c.c_side,
        "Cl": c.c_roll, "Cm": c.c_pitch, "Cn": c.c_yaw, "L_D": finite(c.lift_to_drag),
        "x_np": x_np, "static_margin": (x_np - r.cg_vlm[0]) / r.chord,
        "S_ref": r.area, "c_ref": r.chord, "b_ref": r.span, "cg": r.cg_vlm, "panels": model.panel_count(),
        "stalled_strips": c.loads.stalled_strips,
    });
    if with_derivs {
        let m = o.as_object_mut().expect("object");
        for (k, v) in [
            ("CL_alpha", d.c_lift_alpha),
            ("Cm_alpha", d.c_pitch_alpha),
            ("CY_beta", d.c_side_beta),
            ("Cl_beta", d.c_roll_beta),
            ("Cn_beta", d.c_yaw_beta),
            ("Cl_p", d.c_roll_p),
            ("Cm_q", d.c_pitch_q),
            ("Cn_r", d.c_yaw_r),
            ("Cl_r", d.c_roll_r),
            ("Cn_p", d.c_yaw_p),
        ] {
            m.insert(k.into(), serde_json::json!(v));
        }
        let controls: serde_json::Map<String, serde_json::Value> = d
            .controls
            .iter()
            .map(|c| (c.surface.clone(), serde_json::json!({"CL_d": c.c_lift_d, "Cm_d": c.c_pitch_d, "Cl_d": c.c_roll_d, "Cn_d": c.c_yaw_d})))
            .collect();
        m.insert("controls".into(), serde_json::Value::Object(controls));
    }
    o.to_string()
}

/// Linear interpolation of the alpha where `f` crosses zero in a sweep (first crossing).
fn zero_crossing(alphas: &[f64], f: &[f64]) -> Option<f64> {
    (1..f.len())
        .find(|&i| f[i - 1].signum() != f[i].signum() || f[i] == 0.0)
        .map(|i| {
            let (a0, a1, f0, f1) = (alphas[i - 1], alphas[i], f[i - 1], f[i]);
            if f1 == f0 {
                a1
            } else {
                a0 + (a1 - a0) * f0 / (f0 - f1)
            }
        })
}

fn sweep(
    model: &AeroModel,
    args: &Args,
    axes: Axes,
    alphas: &[f64],
    point_at: &dyn Fn(f64) -> Point,
    ws: &mut aero::Workspace,
) -> Result<i32> {
    let mut rows = Vec::with_capacity(alphas.len());
    for &a in alphas {
        rows.push(analysis::coefficients(model, &point_at(a), axes, ws)?);
    }
    let stem: String = model
        .name()
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    let csv_path = args
        .out
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{stem}-polar.csv")));
    let mut csv = String::from("alpha_deg,CL,CD,CDi,CDv,CY,Cl,Cm,Cn,L_D,stalled_strips\n");
    for (a, c) in alphas.iter().zip(&rows) {
        let _ = writeln!(
            csv,
            "{a},{},{},{},{},{},{},{},{},{},{}",
            c.c_lift,
            c.c_drag,
            c.c_drag_induced,
            c.c_drag_viscous,
            c.c_side,
            c.c_roll,
            c.c_pitch,
            c.c_yaw,
            c.lift_to_drag,
            c.loads.stalled_strips
        );
    }
    std::fs::write(&csv_path, csv).with_context(|| format!("writing {}", csv_path.display()))?;
    let png_path = csv_path.with_extension("png");
    draw::polar(model, alphas, &rows, &png_path)?;
    // Best glide, trim, static margin.
    let best = rows
        .iter()
        .enumerate()
        .filter(|(_, c)| c.lift_to_drag.is_finite() && c.c_lift > 0.0)
        .max_by(|a, b| a.1.lift_to_drag.total_cmp(&b.1.lift_to_drag));
    let cm: Vec<f64> = rows.iter().map(|c| c.c_pitch).collect();
    let trim = zero_crossing(alphas, &cm);
    let mid = point_at(trim.unwrap_or(alphas[alphas.len() / 2]));
    let d = analysis::derivatives(model, &mid, axes, ws)?;
    let sm = analysis::static_margin(model, &d);
    // Trim per symmetric flap setting (all surfaces deflected together).
    let mut trims = Vec::new();
    if !model.surfaces().is_empty() {
        for deg in [-6.0, -4.0, -2.0, 0.0, 2.0, 4.0, 6.0] {
            let cms: Vec<f64> = alphas
                .iter()
                .map(|&a| {
                    let mut p = point_at(a);
                    p.flaps_rad
                        .iter_mut()
                        .for_each(|f| *f = f64::to_radians(deg));
                    analysis::coefficients(model, &p, axes, ws).map(|c| c.c_pitch)
                })
                .collect::<Result<_, _>>()?;
            trims.push((deg, zero_crossing(alphas, &cms)));
        }
    }
    if args.json {
        let o = serde_json::json!({
            "csv": csv_path, "png": png_path,
            "best_L_D": best.map(|(_, c)| c.lift_to_drag), "alpha_best_L_D_deg": best.map(|(i, _)| alphas[i]),
            "alpha_trim_deg": trim, "static_margin": sm, "x_np": analysis::neutral_point(model, &d),
            "trim_by_flap_deg": trims.iter().map(|(d, a)| serde_json::json!({"flap_deg": d, "alpha_trim_deg": a})).collect::<Vec<_>>(),
        });
        println!("{o}");
    } else {
        println!(
            "sweep     {} points, alpha {} .. {} deg; wrote {} and {}",
            alphas.len(),
            alphas[0],
            alphas[alphas.len() - 1],
            csv_path.display(),
            png_path.display()
        );
        match best {
            Some((i, c)) => println!(
                "best L/D  {:.2} at alpha {:.2} deg (CL {:.4})",
                c.lift_to_drag, alphas[i], c.c_lift
            ),
            None => println!("best L/D  none (no positive lift in the sweep)"),
        }
        match trim {
            Some(a) => println!("trim      Cm = 0 at alpha {a:.3} deg (flaps as given)"),
            None => println!("trim      no Cm = 0 crossing in the sweep"),
        }
        println!(
            "margin    static margin {:.1} % c_ref (x_np {:.4} m, cg {:.4} m)",
            100.0 * sm,
            analysis::neutral_point(model, &d),
            model.reference().cg_vlm[0]
        );
        for (deg, a) in &trims {
            match a {
                Some(a) => println!("          all flaps {deg:+.0} deg: trim alpha {a:.3} deg"),
                None => println!("          all flaps {deg:+.0} deg: no trim in the sweep"),
            }
        }
    }
    Ok(0)
}
