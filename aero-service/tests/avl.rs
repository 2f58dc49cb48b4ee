//! AVL 3.35 on its "simple wing", as published in the test suite of byuflowlab/VortexLattice.jl (`test/avl/`,
//! runs 1-12: `simplewing1.avl` with the `run*` command scripts). Geometry in `configs/wings/avl-simple.toml`.
//! Tolerances are the ones VortexLattice.jl uses against AVL: CL 1e-3, CDi 1e-5, Cm 1e-4, Cl and Cn 2e-4,
//! derivatives 1 %. AVL prints moments and derivatives in stability axes; its CDi here is the near-field value.

use std::path::{Path, PathBuf};

use aero::analysis::{self, Axes, Point};
use aero::config::WingConfig;
use aero::{AeroModel, LoadOptions};

fn wing_path() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../configs/wings/avl-simple.toml")
}

fn model(panels_chord: usize) -> AeroModel {
    let path = wing_path();
    let mut cfg = WingConfig::read(&path).unwrap();
    cfg.partition[0].panels_chord = panels_chord;
    AeroModel::from_config(cfg, &path, &LoadOptions::default()).unwrap()
}

fn point(alpha_deg: f64, beta_deg: f64, rates_hat: [f64; 3]) -> Point {
    Point {
        speed: 1.0,
        alpha: alpha_deg.to_radians(),
        beta: beta_deg.to_radians(),
        rates_hat,
        density: 1.0,
        flaps_rad: vec![],
    }
}

fn close(name: &str, got: f64, avl: f64, tol: f64) {
    eprintln!("{name}: nuri {got:.6}, AVL {avl:.6}");
    assert!(
        (got - avl).abs() <= tol,
        "{name}: got {got:.6}, AVL {avl:.6}, tolerance {tol:e}"
    );
}

#[test]
fn run1_alpha_1deg_12x1() {
    let m = model(1);
    let mut ws = m.workspace();
    let c =
        analysis::coefficients(&m, &point(1.0, 0.0, [0.0; 3]), Axes::Stability, &mut ws).unwrap();
    close("CL", c.c_lift, 0.24324, 1e-3);
    close("CDi", c.c_drag_induced, 0.00243, 1e-5);
    close("Cm", c.c_pitch, -0.02252, 1e-4);
    assert!(
        c.c_side.abs() < 1e-12 && c.c_roll.abs() < 1e-12 && c.c_yaw.abs() < 1e-12,
        "{c:?}"
    );
}

#[test]
fn alpha_1deg_12x6() {
    let m = model(6);
    let mut ws = m.workspace();
    let c =
        analysis::coefficients(&m, &point(1.0, 0.0, [0.0; 3]), Axes::Stability, &mut ws).unwrap();
    close("CL", c.c_lift, 0.24454, 1e-3);
    close("CDi", c.c_drag_induced, 0.00247, 1e-5);
    close("Cm", c.c_pitch, -0.02091, 1e-4);
}

#[test]
fn alpha_8deg() {
    let m = model(1);
    let mut ws = m.workspace();
    let c =
        analysis::coefficients(&m, &point(8.0, 0.0, [0.0; 3]), Axes::Stability, &mut ws).unwrap();
    close("CL", c.c_lift, 0.80348, 1e-3);
    close("Cm", c.c_pitch, -0.07399, 1e-4);
}

#[test]
fn beta_15deg() {
    let m = model(1);
    let mut ws = m.workspace();
    let c =
        analysis::coefficients(&m, &point(1.0, 15.0, [0.0; 3]), Axes::Stability, &mut ws).unwrap();
    close("Cl", c.c_roll, -0.00644, 2e-4);
    close("Cn", c.c_yaw, 0.00012, 2e-4);
}

#[test]
fn roll_rate_pb2v_005() {
    let m = model(1);
    let mut ws = m.workspace();
    let c = analysis::coefficients(
        &m,
        &point(1.0, 0.0, [0.05, 0.0, 0.0]),
        Axes::Stability,
        &mut ws,
    )
    .unwrap();
    close("CY", c.c_side, 0.00235, 2e-4);
    close("Cl", c.c_roll, -0.02594, 2e-4);
    close("Cn", c.c_yaw, -0.00099, 2e-4);
}

#[test]
fn derivatives_12x1() {
    let m = model(1);
    let mut ws = m.workspace();
    let d =
        analysis::derivatives(&m, &point(1.0, 0.0, [0.0; 3]), Axes::Stability, &mut ws).unwrap();
    let rel = |name: &str, got: f64, avl: f64| {
        eprintln!("{name}: nuri {got:.6}, AVL {avl:.6}");
        assert!(
            (got - avl).abs() <= 0.01 * avl.abs(),
            "{name}: got {got:.6}, AVL {avl:.6} (1 %)"
        )
    };
    rel("CL_alpha", d.c_lift_alpha, 4.638);
    rel("Cm_alpha", d.c_pitch_alpha, -0.4292);
    rel("Cl_beta", d.c_roll_beta, -0.02575);
    rel("Cl_p", d.c_roll_p, -0.5187);
    rel("Cm_q", d.c_pitch_q, -0.5171);
    rel("Cn_r", d.c_yaw_r, -0.000898);
    rel("Cl_r", d.c_roll_r, 0.06424);
    rel("Cn_p", d.c_yaw_p, -0.01985);
}

/// The thesis's force (eq. 24, `ForceVelocity::Freestream`): the rates enter the boundary condition only. On a
/// planar wing without incidence `omega x r` of a yaw rate lies in the wing's plane, so it changes no normal
/// wash, no circulation and hence no force: Cl_r and Cn_r vanish exactly (with the local velocity they do not:
/// AVL's Cl_r is 0.06424 on the twisted wing). A roll or pitch rate's `omega x r` is normal to the plane: it
/// changes the circulation, and crossed with the spanwise bound legs it only adds a chordwise force, so Cl_p and
/// Cm_q keep AVL's values.
#[test]
fn freestream_force_drops_the_yaw_rate_roll_of_a_planar_wing() {
    let path = wing_path();
    let load = |twist: Option<f64>, fv| {
        let mut cfg = WingConfig::read(&path).unwrap();
        cfg.partition[0].panels_chord = 1;
        if let Some(t) = twist {
            cfg.partition[0].twist_root_deg = t;
            cfg.partition[0].twist_tip_deg = t;
        }
        let opts = LoadOptions { force_velocity: Some(fv), ..Default::default() };
        AeroModel::from_config(cfg, &path, &opts).unwrap()
    };
    let derivs = |m: &AeroModel| {
        let mut ws = m.workspace();
        analysis::derivatives(m, &point(4.0, 0.0, [0.0; 3]), Axes::Body, &mut ws).unwrap()
    };
    let flat = derivs(&load(Some(0.0), aero::ForceVelocity::Freestream));
    let flat_local = derivs(&load(Some(0.0), aero::ForceVelocity::Local));
    eprintln!("flat, freestream: Cl_r {:e}, Cn_r {:e}; local: Cl_r {}", flat.c_roll_r, flat.c_yaw_r, flat_local.c_roll_r);
    assert!(flat.c_roll_r.abs() < 1e-9 && flat.c_yaw_r.abs() < 1e-9, "Cl_r {} Cn_r {}", flat.c_roll_r, flat.c_yaw_r);
    assert!(flat_local.c_roll_r > 0.03, "local velocity: Cl_r {}", flat_local.c_roll_r);
    let m = load(None, aero::ForceVelocity::Freestream);
    let mut ws = m.workspace();
    let d = analysis::derivatives(&m, &point(1.0, 0.0, [0.0; 3]), Axes::Stability, &mut ws).unwrap();
    for (name, got, avl) in [("Cl_p", d.c_roll_p, -0.5187), ("Cm_q", d.c_pitch_q, -0.5171), ("CL_alpha", d.c_lift_alpha, 4.638)] {
        assert!((got - avl).abs() <= 0.01 * avl.abs(), "{name}: got {got:.6}, AVL {avl:.6} (1 %)");
    }
}
