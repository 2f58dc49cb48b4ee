//! The linear longitudinal model beside a flight (Etkin & Reid, `crate::flight::longitudinal`): the trimmed glide,
//! its derivatives, the CG sweep, and what the thesis's optimised wing would need to settle in 50 s.

use super::*;

/// The linear longitudinal model of a wing at its trimmed glide: CG, trim, derivatives, static margin, modes.
#[derive(Debug, Clone)]
pub(super) struct Longitudinal {
    pub(super) cg_x: f64,
    pub(super) alpha: f64,
    pub(super) speed: f64,
    pub(super) flight_path: f64,
    pub(super) derivs: LongitudinalDerivatives,
    pub(super) reference: LongitudinalReference,
    pub(super) static_margin: f64,
    pub(super) modes: LongitudinalModes,
    /// Pitch inertia of the wing's panels as a homogeneous plate about the plate's own centroid (kg m^2): the
    /// least any CG can give that plate (parallel axes), `None` when the flight's inertia was not estimated.
    pub(super) iyy_plate_min: Option<f64>,
}

impl Longitudinal {
    /// The modes with `Cm_q` and `Iyy` scaled by these factors, everything else as trimmed.
    pub(super) fn modes_scaled(&self, cm_q: f64, iyy: f64) -> Option<LongitudinalModes> {
        let d = LongitudinalDerivatives { cm_q: self.derivs.cm_q * cm_q, ..self.derivs };
        longitudinal::modes(&d, &LongitudinalReference { iyy: self.reference.iyy * iyy, ..self.reference })
    }
}

/// The `x` in `[lo, hi]` where the monotonic `f(x)` equals `target` (bisection); `None` when not bracketed.
pub(super) fn solve_monotonic(lo: f64, hi: f64, target: f64, f: impl Fn(f64) -> Option<f64>) -> Option<f64> {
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
pub(super) fn longitudinal_at(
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
    // About the plate's own centroid: the same for every CG of the sweep (parallel axes from the estimate's CG).
    let iyy_plate_min = if estimated {
        let e = dynamics::mass::MassProperties::estimate_from_plates(mass, &model.panel_quads_body(), 0.0)?;
        let c = e.centroid_body;
        Some(e.properties.inertia_body[(1, 1)] - mass * (c.x * c.x + c.z * c.z))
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
pub(super) fn longitudinal_models(wing: &Path, opts: &aero::LoadOptions, out_dir: &Path, tr: &Trajectory, cg_sweep: &[f64]) -> Result<Vec<Longitudinal>> {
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
pub(super) fn linear_pitch_row(name: &str, thesis: &str, models: &[Longitudinal], r: &FlightResults) -> Row {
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
pub(super) fn pitch_cause(models: &[Longitudinal], r: &FlightResults) -> Option<String> {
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
pub(super) fn settling_cause(fg: &Longitudinal, opt: &Longitudinal) -> Option<(String, bool)> {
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
