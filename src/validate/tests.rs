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

#[test]
fn solve_monotonic_finds_the_crossing_of_rising_and_falling_functions() {
    let x = solve_monotonic(1.0, 2.0, 2.0, |x| Some(x * x)).unwrap();
    assert!((x - std::f64::consts::SQRT_2).abs() < 1e-12, "{x}");
    let y = solve_monotonic(0.01, 1.0, 4.0, |k| Some(1.0 / k)).unwrap();
    assert!((y - 0.25).abs() < 1e-12, "{y}");
    assert_eq!(solve_monotonic(1.0, 2.0, 9.0, |x| Some(x * x)), None);
    assert_eq!(solve_monotonic(1.0, 2.0, 2.0, |_| None), None);
}
