//! The vortex lattice method on 3-D flying wings (thesis sections 3.1 and 4.2).
//!
//! Data flows one way: wing TOML ([`config`]) -> mean lines ([`airfoil`]) -> lattice ([`mesh`]) -> influence
//! matrices, factorised once ([`influence`], kernels in [`biot_savart`]) -> reduced per-step form and loads
//! ([`model`]) -> analysis helpers ([`analysis`]). Inputs and outputs are in body axes about the CG; VLM axes
//! (x aft, y right, z up) stay inside.

pub mod airfoil;
pub mod analysis;
pub mod biot_savart;
pub mod config;
pub mod error;
pub mod influence;
pub mod mesh;
pub mod model;
pub mod polar;

pub use config::ForceVelocity;
pub use error::AeroError;
pub use model::{AeroLoads, AeroModel, Distribution, FlightCondition, LoadOptions, Reference, StripLoads, Workspace};
