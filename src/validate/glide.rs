//! The best glide ratio of a wing from an alpha sweep with the aero library (what `nuri analyze` computes), and
//! what the induced or viscous drag would have to be for the thesis's number.

use super::*;

/// Best lift-to-drag ratio of a wing over an alpha sweep (-2..14 deg, 0.1 deg) at the reference's flap and
/// speed, no sideslip, and the factors on the induced drag alone and on the viscous drag alone that would move
/// the best ratio to the thesis's: how far each drag share is from what the thesis's number implies.
pub(super) fn best_glide(wing: &Path, opts: &aero::LoadOptions, g: &GlideRef) -> Result<BestGlide> {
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
pub(super) struct BestGlide {
    pub(super) ratio: f64,
    pub(super) alpha: f64,
    pub(super) c_lift: f64,
    /// Induced share of CD at the best point.
    pub(super) induced_share: f64,
    /// `e = CL^2 / (pi AR CDi)`, `AR = b^2 / S` of the wing's reference.
    pub(super) span_efficiency: f64,
    /// Factor on CDi alone, and on CDv alone, that moves the best ratio to the thesis's.
    pub(super) k_induced: f64,
    pub(super) k_viscous: f64,
    /// L/D at the thesis's equilibrium alpha (`GlideRef::equilibrium`), same flap and speed.
    pub(super) at_equilibrium: Option<f64>,
}
