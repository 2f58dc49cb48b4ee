//! Air data and attitude outputs derived from the state: what the aero model and the controller see.

use nalgebra::Vector3;

use crate::attitude::euler_from_quat;
use crate::state::{Environment, RigidBodyState};

/// Outputs for the rest of the system (radians, SI).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AirData {
    /// Air-relative velocity of the CG in body axes, `v_body - Rᵀ wind_ned` (m/s): the aero model's input.
    pub velocity_air_body: Vector3<f64>,
    /// |velocity_air_body| (m/s).
    pub airspeed: f64,
    /// Angle of attack `atan2(w_air, u_air)`, in (-pi, pi]; 0 at zero airspeed.
    pub alpha: f64,
    /// Sideslip `atan2(v_air, hypot(u_air, w_air))` = `asin(v_air / V)`, in [-pi/2, pi/2]; 0 at zero airspeed.
    pub beta: f64,
    /// Euler angles (phi, theta, psi), see [`crate::attitude::euler_from_quat`].
    pub euler: (f64, f64, f64),
    /// Inertial flight-path angle `atan2(-v_down, hypot(v_north, v_east))`, positive climbing; 0 at rest.
    pub flight_path: f64,
    /// Altitude above the NED origin, `-pos_ned.z` (m).
    pub altitude: f64,
}

/// Air data of `state` in `env`. Uses `atan2` forms so every angle is defined and bounded at zero airspeed
/// (the thesis's flight-test start at about 1 m/s, section 5.2) and at any attitude, theta = +-90 deg included.
pub fn air_data(state: &RigidBodyState, env: &Environment) -> AirData {
    let va = velocity_air_body(state, env);
    let airspeed = va.norm();
    let alpha = va.z.atan2(va.x);
    let beta = va.y.atan2(va.x.hypot(va.z));
    let v_ned = state.ned_from_body * state.vel_body;
    let flight_path = (-v_ned.z).atan2(v_ned.x.hypot(v_ned.y));
    AirData {
        velocity_air_body: va,
        airspeed,
        alpha,
        beta,
        euler: euler_from_quat(&state.ned_from_body),
        flight_path,
        altitude: -state.pos_ned.z,
    }
}

/// Air-relative velocity of the CG in body axes, `v_body - Rᵀ wind_ned` (m/s): [`AirData::velocity_air_body`]
/// alone, with the same bits, for a consumer that needs nothing else (the aero model).
#[inline]
pub fn velocity_air_body(state: &RigidBodyState, env: &Environment) -> Vector3<f64> {
    let wind_body = state.ned_from_body.inverse_transform_vector(&env.wind_ned);
    state.vel_body - wind_body
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::attitude::quat_from_euler;

    /// The aero-only fill gives `air_data`'s velocity bit for bit, with wind and a rotated attitude; and the
    /// velocity is the inertial one minus the wind seen in body axes (level flight into a head wind: u + 3).
    #[test]
    fn velocity_air_body_is_air_datas() {
        let env = Environment { wind_ned: Vector3::new(-3.0, 1.5, 0.25), ..Environment::default() };
        let mut s = RigidBodyState { vel_body: Vector3::new(9.0, 0.2, 0.8), ..RigidBodyState::default() };
        for (phi, theta, psi) in [(0.0, 0.0, 0.0), (0.3, -0.2, 1.1), (-1.2, 0.7, -2.9)] {
            s.ned_from_body = quat_from_euler(phi, theta, psi);
            let a = air_data(&s, &env).velocity_air_body;
            let b = velocity_air_body(&s, &env);
            assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits));
        }
        s.ned_from_body = quat_from_euler(0.0, 0.0, 0.0);
        let level = Environment { wind_ned: Vector3::new(-3.0, 0.0, 0.0), ..Environment::default() };
        assert_eq!(velocity_air_body(&s, &level), Vector3::new(12.0, 0.2, 0.8));
    }
}
