//! The table's rows: verdicts, and for each flight the rows its trajectory and analysis give (pure functions of
//! the flight; the models beside it come from [`super::spiral`] and [`super::phugoid`]).

use super::*;

/// Pass, fail, a miss the row explains with a measured cause, or a number the thesis gives no criterion for.
#[derive(Debug, Clone, PartialEq)]
pub(super) enum Verdict {
    Pass,
    Fail,
    Explained,
    Report,
}

impl Verdict {
    pub(super) fn of(ok: bool) -> Verdict {
        if ok { Verdict::Pass } else { Verdict::Fail }
    }
    pub(super) fn cell(&self) -> &'static str {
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
pub(super) struct Row {
    pub(super) scenario: String,
    pub(super) quantity: String,
    pub(super) thesis: String,
    pub(super) nuri: String,
    pub(super) verdict: Verdict,
}

pub(super) fn row(scenario: &str, quantity: &str, thesis: &str, nuri: String, verdict: Verdict) -> Row {
    Row { scenario: scenario.into(), quantity: quantity.into(), thesis: thesis.into(), nuri, verdict }
}

pub(super) fn list(v: &[f64], digits: usize) -> String {
    v.iter().map(|x| format!("{x:.digits$}")).collect::<Vec<_>>().join(", ")
}

/// Flight-test band of Table 4: 5.8, 5.5, 5.4 s, each +-0.3 s.
pub(super) const PHUGOID_BAND_S: (f64, f64) = (5.4 - 0.3, 5.8 + 0.3);
/// Figure 36: speed of the curve flight.
pub(super) const CURVE_SPEED_MPS: (f64, f64) = (6.4, 7.2);
/// Glide ratios within 10 % of the thesis (issue 7).
pub(super) const GLIDE_TOL: f64 = 0.10;

pub(super) fn glide_row(scenario: &str, r: &FlightResults, thesis: f64) -> Row {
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

pub(super) fn pitch_stable_row(scenario: &str, r: &FlightResults, thesis: &str) -> Row {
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
pub(super) fn rows_for(name: &str, tr: &Trajectory, r: &FlightResults, lin: Option<&Linear>) -> Vec<Row> {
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
        "unstable-pid" | PID_LOCAL => {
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
    if LOCAL_VARIANTS.contains(&name) {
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
pub(super) const CURVE_BETA_BOUND_DEG: f64 = 10.0;

/// Figure 35: the sideslip stays bounded and what the inputs excite decays. The peak comes with the Table 11
/// inputs (3-9 s); afterwards a steady turn holds the sideslip its yaw damping needs (beta = -Cn_r r^ / Cn_beta,
/// winglets 0.5 m aft), so "decays" means the last quarter stays below the peak, not that beta returns to zero.
pub(super) fn curve_sideslip_row(name: &str, tr: &Trajectory) -> Row {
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
pub(super) fn tumbled(tr: &Trajectory) -> bool {
    let over = |c: &str, lim: f64| tr.column(c).is_some_and(|x| x.iter().any(|v| v.abs() > lim));
    over("theta_rad", 89.0 * DEG) || over("phi_rad", 90.0 * DEG)
}

/// Figure 33: the 3 deg of sideslip at the start of Table 9 decays. The start excites the Dutch roll, and its
/// decay is judged on the sideslip's extremes: beta(0) and the next two turning points (half a period apart) must
/// shrink, the second below a third of the start. The sideslip a spiral holds later (beta = -Cn_r r^ / Cn_beta in
/// a steady turn) is the spiral mode's, reported in the spiral row: section 7 says the thesis's wings too "tilt
/// into a curve, until an equilibrium point in the curve is reached".
pub(super) fn sideslip_decay_row(name: &str, tr: &Trajectory) -> Row {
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
pub(super) const SPIRAL_THESIS: &str = "tilts into a curve until an equilibrium point in the curve is reached (7)";

/// Algorithm 6's Ziegler-Nichols numbers against a P-only loop at `kp_crit`: the pitch rate's oscillation from the
/// start until an elevon first reaches its 15 deg limit (the linear part). Its period is set by the loop's
/// stiffness `kp |M_delta| / Iyy`, so `(T_crit / T)^2` is the `Iyy / |M_delta|` the thesis's period implies, as a
/// multiple of Nuri's, at this flight's speed.
pub(super) fn critical_oscillation_row(name: &str, tr: &Trajectory) -> Row {
    let (q, th) = ("P-only pitch loop at kp_crit = 50: oscillation", "T_crit 0.14 s, neither growing nor decaying (Algorithm 6)");
    let t = tr.time();
    let flaps: Vec<&[f64]> = tr.names().iter().filter(|n| n.starts_with("flap_")).filter_map(|n| tr.column(n)).collect();
    let (Some(rate), Some(v)) = (tr.column("q_radps"), tr.column("airspeed_mps")) else {
        return row(name, q, th, "no q or airspeed".into(), Verdict::Report);
    };
    let end = (0..t.len()).find(|&i| flaps.iter().any(|f| f[i].abs() >= 14.9 * DEG)).unwrap_or(t.len());
    match flight::signal::oscillation(&t[..end], &rate[..end], 1e-5, 0.02) {
        Ok(o) => {
            let trend = match o.stability {
                Stability::Divergent => "grows",
                Stability::Damped => "decays",
                Stability::Neutral => "sustained",
            };
            row(
                name,
                q,
                th,
                format!(
                    "period {:.3} s (periods {}) before an elevon reaches 15 deg at {:.2} s, amplitude x{:.2} per \
                     period ({trend}); at {:.2} m/s the thesis's 0.14 s implies Iyy / |M_delta| x{:.2} of Nuri's",
                    o.mean_period_s,
                    list(&o.periods_s, 3),
                    t.get(end).copied().unwrap_or(f64::NAN),
                    o.amplitude_ratio_per_period,
                    v[0],
                    (0.14 / o.mean_period_s).powi(2)
                ),
                Verdict::Report,
            )
        }
        Err(e) => row(name, q, th, format!("no oscillation before the elevons saturate: {e}"), Verdict::Report),
    }
}

/// How a curve flight leaves controlled flight: the first time a flap reaches the actuator limit (15 deg), the
/// bank and airspeed then, and the period of the flap oscillation that grew into it (turning points over the
/// 1.5 s before). The PID holds the Euler pitch angle, and `theta' = q cos(phi) - r sin(phi)`: in a steep turn
/// the loop it closes is not the one it was tuned on (thesis: Ziegler-Nichols at wings level).
pub(super) fn departure_row(name: &str, tr: &Trajectory) -> Row {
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
pub(super) fn pitch_moment_row(name: &str, tr: &Trajectory, t0: f64) -> Row {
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
