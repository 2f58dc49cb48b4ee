//! Nuri's flight dynamics: 6-DOF rigid body over a flat earth (quaternion attitude, full inertia tensor,
//! steady wind), fixed-step RK4 and an adaptive Dormand-Prince reference, air data, the thin-plate inertia
//! estimate (thesis section 4.3, with dihedral and winglets), and steady-glide initial conditions (thesis
//! Appendix D and a true trim solve). No iceoryx2 here: the service shell lives in `src/bin/`.
//!
//! Frames: body FRD (x forward, y right, z down) about the CG; earth NED. SI units, radians.

pub mod air_data;
pub mod attitude;
pub mod config;
mod dopri;
pub mod error;
pub mod mass;
pub mod rigid_body;
pub mod state;
pub mod trim;

pub use air_data::{air_data, velocity_air_body, AirData};
pub use attitude::{euler_from_quat, quat_from_euler};
pub use dopri::Tolerance;
pub use error::{DynamicsError, Result};
pub use mass::{MassProperties, PlateEstimate};
pub use rigid_body::{IntegratorConfig, Method, RigidBody};
pub use state::{Environment, RigidBodyState, Wrench};
