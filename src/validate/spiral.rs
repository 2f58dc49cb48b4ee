//! The linear lateral model beside a flight (Etkin & Reid, `crate::flight::lateral`): its derivatives at the
//! flight's reference state, and the bank's growth or decay fitted on the flight.

use super::*;

/// The linear lateral model of a flight's wing (aero derivatives at the flight's mean condition over `window`,
/// the run plan's mass and inertia) and the bank growth the flight shows over the same window.
#[derive(Debug, Clone)]
pub(super) struct Linear {
    pub(super) derivs: LateralDerivatives,
    pub(super) modes: LateralModes,
    pub(super) alpha: f64,
    pub(super) speed: f64,
    pub(super) flight_path: f64,
    /// Flight: bank growth rate fitted on ln|phi| (1/s), R^2, and the window (s).
    pub(super) flight: Option<(f64, f64, f64, f64)>,
}

/// The window where the spiral grows: the first run (at least 3 s, doubling at least) of samples with 0.4 deg <= |phi| <= 10 deg and |phi|
/// increasing overall, after the first second. Returns sample indices.
pub(super) fn spiral_window(tr: &Trajectory) -> Option<(usize, usize)> {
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
pub(super) fn spiral_decay_window(tr: &Trajectory) -> Option<(usize, usize)> {
    let phi = tr.column("phi_rad")?;
    let (i0, i1) = (phi.len() / 5, phi.len().checked_sub(1)?);
    if i1 < i0 + 10 || phi[i0].abs() < 1e-5 {
        return None;
    }
    let falling = (i0..i1).filter(|&i| phi[i + 1].abs() < phi[i].abs()).count();
    (falling as f64 >= 0.95 * (i1 - i0) as f64 && phi[i1].abs() < 0.5 * phi[i0].abs()).then_some((i0, i1))
}

/// Least-squares growth rate of ln|phi| over the window: (rate 1/s, R^2).
pub(super) fn bank_growth(tr: &Trajectory, (i0, i1): (usize, usize)) -> Option<(f64, f64)> {
    let (t, phi) = (tr.time(), tr.column("phi_rad")?);
    let ys: Vec<f64> = phi[i0..=i1].iter().map(|v| v.abs().ln()).collect();
    let (_, b, r2) = flight::signal::fit_line(&t[i0..=i1], &ys)?;
    Some((b, r2))
}

/// The linear lateral model of the flight `out_dir` holds (summary.json's plan: CG, mass, inertia) at its mean
/// alpha, airspeed, flight path and flap over the spiral's window, or the settled glide, or the last fifth of the
/// flight; with `before_s`, over the flight before that time instead (a curve flight's trim before the pilot) and
/// without a flight fit.
pub(super) fn linear_model(wing: &Path, opts: &aero::LoadOptions, out_dir: &Path, tr: &Trajectory, r: &FlightResults, before_s: Option<f64>) -> Result<Linear> {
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
pub(super) fn linear_spiral_row(name: &str, thesis: &str, l: &Linear, r: Option<&FlightResults>) -> Row {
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
