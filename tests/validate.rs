//! `nuri validate` in short form (issue 7): each thesis scenario flown briefly in one process, and the qualitative
//! result it must show asserted from the flight results `nuri run` writes to summary.json (computed by the same
//! `flight::analyze` that fills docs/validation.md). A regression in any core that breaks a thesis result fails
//! here. The full-length numbers are in docs/validation.md (`nuri validate`).

use std::path::PathBuf;
use std::process::Command;

use serde_json::Value;

/// Run `nuri validate --only NAME --max-duration D --in-process` in a fresh folder; returns the flight results
/// of the scenario's summary.json and the report.
fn validate(name: &str, max_duration: f64) -> (Value, String) {
    let (summary, report, _) = validate_full(name, max_duration);
    (summary["flight"].clone(), report)
}

/// As [`validate`], returning the whole summary.json, the report and the flight's trajectory.csv.
fn validate_full(name: &str, max_duration: f64) -> (Value, String, String) {
    let (report, (summary, trajectory)) = validate_run(&[name], max_duration, |work| {
        let summary = std::fs::read_to_string(work.join(name).join("summary.json"));
        (summary, std::fs::read_to_string(work.join(name).join("trajectory.csv")).unwrap_or_default())
    });
    let summary: Value = serde_json::from_str(&summary.expect("summary.json")).unwrap();
    (summary, report, trajectory)
}

/// `nuri validate --only A --only B ... --in-process --max-duration D` in a fresh folder; returns the report.
fn validate_report(names: &[&str], max_duration: f64) -> String {
    validate_run(names, max_duration, |_| ()).0
}

/// Run `nuri validate` on `names` in a fresh folder, let `read` look at its work folder, remove the folder.
fn validate_run<T>(names: &[&str], max_duration: f64, read: impl FnOnce(&std::path::Path) -> T) -> (String, T) {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    // Unique per call: two tests may fly the same scenario at the same time.
    static CALLS: std::sync::atomic::AtomicUsize = std::sync::atomic::AtomicUsize::new(0);
    let call = CALLS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    let dir = std::env::temp_dir().join(format!("nuri-validate-{}-{}-{call}", names.join("+"), std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_nuri"));
    cmd.arg("validate");
    for n in names {
        cmd.args(["--only", n]);
    }
    let out = cmd
        .args(["--in-process", "--max-duration", &max_duration.to_string()])
        .arg("--scenarios")
        .arg(root.join("configs/scenarios"))
        .arg("--report")
        .arg(dir.join("validation.md"))
        .arg("--work")
        .arg(dir.join("work"))
        .output()
        .unwrap();
    let report = std::fs::read_to_string(dir.join("validation.md")).unwrap_or_default();
    let got = read(&dir.join("work"));
    std::fs::remove_dir_all(&dir).unwrap();
    let code = out.status.code();
    assert!(code == Some(0) || code == Some(1), "validate failed to run: {}", String::from_utf8_lossy(&out.stderr));
    (report, got)
}

#[test]
fn phugoid_flight_test_periods_lie_in_the_flight_test_band() {
    // 25 s: the dive out of the vertical and the first three phugoid periods (about 5.5 s each).
    let (f, report) = validate("phugoid-flight-test", 25.0);
    let p: Vec<f64> = f["first_periods_s"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert_eq!(p.len(), 3, "{report}");
    for v in &p {
        assert!((5.1..=6.1).contains(v), "period {v} s outside the flight test's 5.1-6.1 s: {report}");
    }
    assert_eq!(f["pitch_oscillation"]["stability"], "damped", "{report}");
    // The linear longitudinal model of the aero library's derivatives at the trimmed glide (Etkin & Reid 4x4,
    // `flight::longitudinal`) predicts the period the flight test measured first (5.8 s, Table 4) within 10 %.
    let row = report.lines().find(|l| l.contains("phugoid: linear model")).expect("linear phugoid row");
    let after = row.split("% MAC, phugoid ").nth(1).expect("phugoid in the row");
    let period: f64 = after.split(" s").next().unwrap().parse().unwrap();
    assert!((period / 5.8 - 1.0).abs() < 0.10, "linear phugoid {period} s vs 5.8 s: {row}");
}

#[test]
fn unstable_wing_without_controller_diverges_in_pitch() {
    let (f, report) = validate("unstable-open-loop", 5.0);
    let divergent = !f["pitch_divergence"].is_null() || f["pitch_oscillation"]["stability"] == "divergent";
    assert!(divergent, "{report}");
}

#[test]
fn pid_holds_the_unstable_wing() {
    let (f, report) = validate("unstable-pid", 10.0);
    assert!(f["pitch_divergence"].is_null(), "{report}");
    assert_ne!(f["pitch_oscillation"]["stability"], "divergent", "{report}");
}

#[test]
fn pid_flight_with_the_thesis_force_damps_the_sideslip_and_stays_wings_level() {
    // Table 9 over the whole 60 s with the thesis's force (the scenario's): the Dutch roll of the 3 deg start dies
    // out (Figure 33) and the slow spiral (doubling in about 84 s) leaves the wing within a degree of wings level.
    let (f, report) = validate("unstable-pid", 60.0);
    assert_eq!(verdict(&report, "unstable-pid", "sideslip 3 deg at start"), "pass", "{report}");
    let bank = f["final_bank_rad"].as_f64().unwrap().to_degrees();
    assert!(bank.abs() < 1.0, "final bank {bank} deg: {report}");
}

#[test]
fn fg_wingx_02_is_dynamically_stable_in_pitch() {
    // Table 7's start (theta -85 deg, 7 m/s): the phugoid decays (Figure 26).
    let (f, report) = validate("fg-wingx-02-stability", 25.0);
    assert_eq!(f["pitch_oscillation"]["stability"], "damped", "{report}");
    assert!(f["pitch_divergence"].is_null(), "{report}");
}

#[test]
fn best_glide_ratios_keep_the_thesis_order_within_ten_percent_or_explained() {
    // The alpha sweeps behind the "wings" rows do not need the flights: 1 s each.
    let report = validate_report(&["fg-wingx-02-stability", "optimised-stable", "unstable-pid"], 1.0);
    assert_eq!(verdict(&report, "wings", "best glide ratio, FG-WingX-02"), "pass", "{report}");
    assert_eq!(verdict(&report, "wings", "best glide ratio, optimised stable"), "pass", "{report}");
    // The unstable wing's 26 is XFLR's; the thesis's own Table 9 equilibrium glides at 21.0 (docs/thesis-wings.md).
    assert_eq!(verdict(&report, "wings", "best glide ratio, unstable"), "explained (miss with a measured cause)", "{report}");
    assert_eq!(verdict(&report, "wings", "order of the best glide ratios"), "pass", "{report}");
}

#[test]
fn optimised_wing_misses_the_thesis_settling_time_for_a_measured_reason() {
    // Table 8's start, 40 s (eight phugoid periods), beside the flight test (25 s needed): the optimised wing's
    // phugoid is nearly undamped, as its linear model says, and the thesis's own bounds (FG-WingX-02's
    // flight-test period on Cm_q, the homogeneous plate's least Iyy) leave the 50 s out of reach.
    let report = validate_report(&["phugoid-flight-test", "optimised-stable"], 40.0);
    let row = report.lines().find(|l| l.starts_with("| optimised-stable | pitch stability")).expect("pitch row");
    assert!(row.ends_with("| explained (miss with a measured cause) |"), "{row}");
    let number = |after: &str| -> f64 {
        let tail = row.split(after).nth(1).unwrap_or_else(|| panic!("{after:?} not in {row}"));
        tail.trim_start_matches('x').split(|c: char| !(c.is_ascii_digit() || c == '.')).next().unwrap().parse().unwrap()
    };
    // Flown and linear damping agree and are far below what 50 s needs.
    let (need, flown) = (number("needs: phugoid zeta "), number("period, zeta "));
    assert!(flown < 0.5 * need, "flown zeta {flown} vs needed {need}: {row}");
    // Cm_q: the scale the 50 s needs lengthens the flight test's phugoid past Table 4's band.
    assert!(number("reaches it with Cm_q x") > number("(Cm_q x"), "{row}");
    assert!(number("phugoid (same outline and VLM) then runs ") > 6.1, "{row}");
    // Iyy: the scale it needs lies below the plate's least.
    assert!(number("or with Iyy x") < number("below the x"), "{row}");
}

#[test]
fn p_only_loop_at_the_critical_gain_oscillates_near_the_thesis_period() {
    // Algorithm 6's kp_crit = 50, P only: the period is the loop's stiffness (elevon power over pitch inertia), so
    // it checks the plate inertia and the elevons against the thesis's model; the thesis found 0.14 s.
    let (_, report) = validate("unstable-ziegler-nichols", 1.5);
    let row = report.lines().find(|l| l.starts_with("| unstable-ziegler-nichols | P-only")).expect("row");
    let period: f64 = row.split("| period ").nth(1).expect("period").split(' ').next().unwrap().parse().unwrap();
    assert!((period / 0.14 - 1.0).abs() < 0.25, "period {period} s vs T_crit 0.14 s: {row}");
    // Nuri's wing is less stable in pitch than the thesis's: no gain holds it without the D term (grows).
    assert!(row.contains("(grows)"), "{row}");
}

#[test]
fn fg_wingx_02_spiral_flown_decays_as_its_linear_model() {
    // Table 7 with 1 deg of sideslip, 300 s: the bank's decay fitted on the flight against the linear lateral model
    // of the same derivatives (Etkin & Reid), both measured by `nuri validate`. The thesis saw a slow divergence;
    // Nuri's reconstruction is slowly convergent in the glide (docs/thesis-wings.md).
    let report = validate_report(&["fg-wingx-02-spiral"], 300.0);
    let row = report.lines().find(|l| l.starts_with("| fg-wingx-02-spiral | spiral mode: linear")).expect("row");
    let after = |key: &str| -> f64 {
        row.split(key).nth(1).unwrap_or_else(|| panic!("{key:?} not in {row}")).split(' ').next().unwrap().parse().unwrap()
    };
    let (model, flown) = (after("spiral halves in "), after("flight: bank halves in "));
    assert!((flown / model - 1.0).abs() < 0.05, "flight {flown} s vs linear model {model} s: {row}");
}

/// The verdict cell of the report's row for `scenario` whose quantity starts with `quantity`.
fn verdict<'a>(report: &'a str, scenario: &str, quantity: &str) -> &'a str {
    let prefix = format!("| {scenario} | {quantity}");
    let line = report.lines().find(|l| l.starts_with(&prefix)).unwrap_or_else(|| panic!("no row {prefix}: {report}"));
    line.trim_end_matches(" |").rsplit("| ").next().unwrap()
}

#[test]
fn curve_flight_with_the_thesis_force_turns_both_ways_within_the_speed_band() {
    // Tables 10-11 with the thesis's force (eq. 24): Figures 34-36 over the whole 60 s.
    let (_, report) = validate("unstable-curve-flight", 60.0);
    for q in ["turns", "max |sideslip|", "airspeed"] {
        assert_eq!(verdict(&report, "unstable-curve-flight", &q.replace('|', "\\|")), "pass", "{q}: {report}");
    }
    // The same flight with the local velocity in the force (Nuri's default): the yaw rate's extra lift on the
    // advancing half (Cl_r twice the thesis's) makes the spiral fast enough to bank past 45 deg within 40 s.
    let (_, report) = validate("unstable-curve-flight-local", 40.0);
    let row = report.lines().find(|l| l.starts_with("| unstable-curve-flight-local | departure")).expect("departure row");
    assert!(row.contains("the spiral banks the wing to"), "{row}");
}

/// Named columns of a trajectory.csv (columns are found by header, docs/ARCHITECTURE.md).
fn columns(csv: &str, names: &[&str]) -> Vec<Vec<f64>> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().expect("trajectory header").split(',').collect();
    let idx: Vec<usize> =
        names.iter().map(|n| header.iter().position(|h| h == n).unwrap_or_else(|| panic!("no column {n}"))).collect();
    let mut out = vec![Vec::new(); names.len()];
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        for (o, &i) in out.iter_mut().zip(&idx) {
            o.push(f[i].parse().unwrap());
        }
    }
    out
}

/// Lateral-directional state matrix, states (v, p, r, phi), stability axes, reference flight path `theta0` (the
/// pitch angle of the stability axes: the glide's flight-path angle): Etkin & Reid,
/// "Dynamics of Flight", 3rd ed., eq. (4.9,19), with the primed inertias of eq. (4.9,20). Dimensional derivatives
/// from the non-dimensional ones (rates p b/2V, r b/2V; beta = v/V). `inertia_stab` is the inertia tensor in
/// stability axes (off-diagonal elements are minus the products of inertia).
#[allow(clippy::too_many_arguments)]
fn lateral_matrix(
    d: &aero::analysis::Derivatives,
    speed: f64,
    density: f64,
    area: f64,
    span: f64,
    mass: f64,
    inertia_stab: &nalgebra::Matrix3<f64>,
    gravity: f64,
    theta0: f64,
) -> nalgebra::Matrix4<f64> {
    let q = 0.5 * density * speed * speed;
    let (qs, qsb, k) = (q * area, q * area * span, span / (2.0 * speed));
    let (yv, lv, nv) = (qs * d.c_side_beta / speed, qsb * d.c_roll_beta / speed, qsb * d.c_yaw_beta / speed);
    let (yp, lp, np) = (qs * d.c_side_p * k, qsb * d.c_roll_p * k, qsb * d.c_yaw_p * k);
    let (yr, lr, nr) = (qs * d.c_side_r * k, qsb * d.c_roll_r * k, qsb * d.c_yaw_r * k);
    let (ix, iz, izx) = (inertia_stab[(0, 0)], inertia_stab[(2, 2)], -inertia_stab[(0, 2)]);
    let det = ix * iz - izx * izx;
    let (ix1, iz1, izx1) = (det / iz, det / ix, izx / det);
    nalgebra::Matrix4::new(
        yv / mass, yp / mass, yr / mass - speed, gravity * theta0.cos(),
        lv / ix1 + izx1 * nv, lp / ix1 + izx1 * np, lr / ix1 + izx1 * nr, 0.0,
        izx1 * lv + nv / iz1, izx1 * lp + np / iz1, izx1 * lr + nr / iz1, 0.0,
        0.0, 1.0, theta0.tan(), 0.0,
    )
}

/// The coupled flight (aero, dynamics and controller cores in the lockstep schedule, through the same adapters as
/// the three processes) must show the lateral modes that the linear model predicts from the aero library's own
/// derivatives and the plan's mass and inertia. A sign slip between the cores (the rates or the sideslip handed to
/// the aero with the wrong sign, moments in the wrong axes, the product of inertia with the wrong sign) changes the
/// flight but not the derivatives, and fails here. The derivatives themselves are checked against lifting-line
/// results for a near-elliptic wing of this aspect ratio: `Cl_p = -pi A / (4 (A + 4))` (Prandtl's monoplane
/// equation, antisymmetric term) and `Cl_r = CL / 4` (Etkin & Reid 4.9; elliptic loading); Cn_beta > 0, Cl_beta < 0,
/// Cn_r < 0 for fins (the winglets) behind and above the CG.
#[test]
fn lateral_modes_of_the_pid_flight_match_the_linear_model() {
    // The PID flight with Nuri's default force (local velocity): its spiral doubles within the 16 s; the thesis's
    // force (the scenario's own) makes it about 16 times slower.
    let (summary, report, csv) = validate_full("unstable-pid-local", 16.0);
    let c = columns(
        &csv,
        &[
            "t_s",
            "phi_rad",
            "beta_rad",
            "alpha_rad",
            "airspeed_mps",
            "flap_elevon_left_rad",
            "flap_elevon_right_rad",
            "flight_path_rad",
        ],
    );
    let (t, phi, beta) = (&c[0], &c[1], &c[2]);
    // The reference point: the mean of the spiral's fit window (the PID holds theta, alpha and speed stay put).
    let window: Vec<usize> = (0..t.len()).filter(|&i| (6.0..=16.0).contains(&t[i])).collect();
    let mean = |k: usize| window.iter().map(|&i| c[k][i]).sum::<f64>() / window.len() as f64;
    let (alpha, speed, flap, path) = (mean(3), mean(4), 0.5 * (mean(5) + mean(6)), mean(7));

    let plan = &summary["plan"];
    let num = |v: &Value| v.as_f64().unwrap();
    let cg: Vec<f64> = plan["cg_vlm"].as_array().unwrap().iter().map(num).collect();
    let wing = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("configs/wings/unstable.toml");
    let model = aero::AeroModel::load(&wing, &aero::LoadOptions { cg_vlm: Some([cg[0], cg[1], cg[2]]), ..Default::default() }).unwrap();
    let mut ws = model.workspace();
    let point = aero::analysis::Point {
        speed,
        alpha,
        beta: 0.0,
        rates_hat: [0.0; 3],
        density: 1.225,
        flaps_rad: vec![flap; model.surfaces().len()],
    };
    let axes = aero::analysis::Axes::Stability;
    let d = aero::analysis::derivatives(&model, &point, axes, &mut ws).unwrap();
    let cl = aero::analysis::coefficients(&model, &point, axes, &mut ws).unwrap().c_lift;
    let r = model.reference();
    let ar = r.span * r.span / r.area;
    let clp_ll = -std::f64::consts::PI * ar / (4.0 * (ar + 4.0));
    assert!((d.c_roll_p / clp_ll - 1.0).abs() < 0.05, "Cl_p {} vs lifting line {clp_ll}", d.c_roll_p);
    assert!((d.c_roll_r / (cl / 4.0) - 1.0).abs() < 0.10, "Cl_r {} vs CL/4 {}", d.c_roll_r, cl / 4.0);
    assert!(d.c_yaw_beta > 0.0 && d.c_roll_beta < 0.0 && d.c_yaw_r < 0.0 && d.c_side_beta < 0.0, "{d:?}");

    let i = &plan["inertia_body"];
    let ib = nalgebra::Matrix3::from_fn(|a, b| num(&i[a][b]));
    let (s, co) = alpha.sin_cos();
    let rot = nalgebra::Matrix3::new(co, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, co); // stability from body
    let a = lateral_matrix(&d, speed, 1.225, r.area, r.span, num(&plan["mass_kg"]), &(rot * ib * rot.transpose()), 9.80665, path);
    let ev = a.complex_eigenvalues();
    let mut real: Vec<f64> = ev.iter().filter(|z| z.im.abs() < 1e-9).map(|z| z.re).collect();
    real.sort_by(f64::total_cmp);
    let dutch = ev.iter().find(|z| z.im > 1e-9).expect("a Dutch roll pair");
    assert_eq!(real.len(), 2, "roll and spiral roots: {ev:?}");
    let spiral = real[1];

    // Spiral: least-squares slope of ln|phi| over 6-16 s (the Dutch roll has died out; bank 0.5 -> 2 deg).
    let xy: Vec<(f64, f64)> = window.iter().map(|&i| (t[i], phi[i].abs().ln())).collect();
    let n = xy.len() as f64;
    let (mx, my) = (xy.iter().map(|p| p.0).sum::<f64>() / n, xy.iter().map(|p| p.1).sum::<f64>() / n);
    let rate = xy.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum::<f64>() / xy.iter().map(|p| (p.0 - mx).powi(2)).sum::<f64>();
    assert!(spiral > 0.0, "this wing is spiral unstable in the linear model: {ev:?}");
    assert!((rate / spiral - 1.0).abs() < 0.15, "flight spiral rate {rate} 1/s vs linear {spiral} 1/s: {report}");
    // Dutch roll: the first three zero crossings of the 3 deg start's sideslip span one period.
    let cross: Vec<f64> = (1..t.len()).filter(|&i| t[i] < 6.0 && beta[i - 1] * beta[i] < 0.0).map(|i| t[i]).collect();
    assert!(cross.len() >= 3, "sideslip crossings {cross:?}");
    let period = cross[2] - cross[0];
    let period_lin = 2.0 * std::f64::consts::PI / dutch.im;
    assert!((period / period_lin - 1.0).abs() < 0.15, "Dutch roll period {period} s vs linear {period_lin} s");
}
