//! The reduced per-step path equals a fresh dense solve (LU forward/back substitution, induced velocities at every
//! surface segment, Kutta-Joukowski sum) to 1e-10 relative, for random flight states and flap angles.

use std::path::Path;
use std::sync::OnceLock;

use aero::{AeroModel, FlightCondition, ForceVelocity, LoadOptions};
use nalgebra::Vector3;
use proptest::prelude::*;

fn load(force_velocity: ForceVelocity) -> AeroModel {
    AeroModel::load(
        &Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/unstable-168.toml"),
        &LoadOptions {
            force_velocity: Some(force_velocity),
            ..Default::default()
        },
    )
    .unwrap()
}

fn model() -> &'static AeroModel {
    static M: OnceLock<AeroModel> = OnceLock::new();
    M.get_or_init(|| load(ForceVelocity::Local))
}

/// The same wing with the thesis's force (eq. 24): the rates in the boundary condition only.
fn model_freestream() -> &'static AeroModel {
    static M: OnceLock<AeroModel> = OnceLock::new();
    M.get_or_init(|| load(ForceVelocity::Freestream))
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn fast_equals_dense(
        speed in 2.0f64..60.0, alpha in -0.3f64..0.5, beta in -0.3f64..0.3,
        p in -3.0f64..3.0, q in -3.0f64..3.0, r in -3.0f64..3.0,
        d0 in -0.45f64..0.45, d1 in -0.45f64..0.45, rho in 0.5f64..1.3,
    ) {
        for m in [model(), model_freestream()] {
        let mut ws = m.workspace();
        let cond = FlightCondition::from_angles(speed, alpha, beta, Vector3::new(p, q, r), rho);
        let fast = m.evaluate(&cond, &[d0, d1], &mut ws).unwrap();
        let dense = m.evaluate_lu(&cond, &[d0, d1], &mut ws).unwrap();
        let fs = dense.force_body.norm().max(1e-300);
        let ms = dense.moment_body.norm().max(1e-300);
        prop_assert!((fast.force_body - dense.force_body).norm() <= 1e-10 * fs, "force {:?} vs {:?}", fast.force_body, dense.force_body);
        prop_assert!((fast.moment_body - dense.moment_body).norm() <= 1e-10 * ms, "moment {:?} vs {:?}", fast.moment_body, dense.moment_body);
        let scale = dense.cl.abs().max(dense.cd.abs()).max(1e-12);
        for (a, b) in [(fast.cl, dense.cl), (fast.cd, dense.cd), (fast.cdi, dense.cdi), (fast.cdv, dense.cdv), (fast.cy, dense.cy)] {
            prop_assert!((a - b).abs() <= 1e-10 * scale, "{a} vs {b}");
        }
        prop_assert_eq!(fast.stalled_strips, dense.stalled_strips);
        // Circulation itself: basis combination vs dense solve.
        let g_fast = m.gamma_from_basis(&cond, &[d0, d1]).unwrap();
        let g_dense = m.distribution(&cond, &[d0, d1]).unwrap().gamma;
        let gs = g_dense.iter().fold(0.0f64, |a, g| a.max(g.abs()));
        for (a, b) in g_fast.iter().zip(&g_dense) {
            prop_assert!((a - b).abs() <= 1e-10 * gs, "{a} vs {b}");
        }
        }
    }
}
