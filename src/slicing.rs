//! Depth slicing: what a crossing of z = −H says about the member (drift, attack angle, …).
//!
//! The crossings themselves are depth-plane events of the integrator
//! ([`crate::integrate::events`]): roots of z(t) + H on the step's dense output, never the
//! nearest sample, so their accuracy is that of the integrator rather than of the output rate.

use nalgebra::Vector3;
use serde::Serialize;

use crate::model::state::{orientation, velocity, POS, STATE_LEN};

/// The state of one member where it crosses one requested depth.
pub type DepthCrossing = crate::integrate::DepthCrossing<STATE_LEN>;

/// Derived quantities of a crossing, in SI units with degrees only at this edge.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CrossingSummary {
    pub depth_m: f64,
    pub t_s: f64,
    pub x_m: f64,
    pub y_m: f64,
    pub z_m: f64,
    /// Horizontal drift from the impact point (A20: of the centre of mass).
    pub r_m: f64,
    pub vx_mps: f64,
    pub vy_mps: f64,
    pub vz_mps: f64,
    pub speed_mps: f64,
    /// Angle between the body axis and the velocity (deg).
    pub attack_angle_deg: f64,
    pub qw: f64,
    pub qx: f64,
    pub qy: f64,
    pub qz: f64,
    /// Angle of the body axis below the horizontal (deg; 90 = nose straight down).
    pub pitch_down_deg: f64,
    /// Azimuth of the body axis' horizontal projection (deg, from +x toward +y).
    pub axis_azimuth_deg: f64,
    pub wx_radps: f64,
    pub wy_radps: f64,
    pub wz_radps: f64,
}

impl DepthCrossing {
    /// Horizontal drift r (m).
    pub fn drift_m(&self) -> f64 {
        self.state[POS].hypot(self.state[POS + 1])
    }

    /// The derived quantities, with the attack angle measured against the body's motion through
    /// water moving at `water_velocity_mps`.
    pub fn summary(&self, water_velocity_mps: [f64; 3]) -> CrossingSummary {
        let y = &self.state;
        let q = orientation(y);
        let e = q * Vector3::x();
        let v = velocity(y);
        let through_water = v - Vector3::from(water_velocity_mps);
        let attack = if through_water.norm() > 0.0 {
            e.dot(&through_water.normalize()).clamp(-1.0, 1.0).acos()
        } else {
            0.0
        };
        CrossingSummary {
            depth_m: self.depth_m,
            t_s: self.t_s,
            x_m: y[0],
            y_m: y[1],
            z_m: y[2],
            r_m: self.drift_m(),
            vx_mps: v.x,
            vy_mps: v.y,
            vz_mps: v.z,
            speed_mps: v.norm(),
            attack_angle_deg: attack.to_degrees(),
            qw: q.w,
            qx: q.i,
            qy: q.j,
            qz: q.k,
            pitch_down_deg: (-e.z).clamp(-1.0, 1.0).asin().to_degrees(),
            axis_azimuth_deg: e.y.atan2(e.x).to_degrees(),
            wx_radps: y[10],
            wy_radps: y[11],
            wz_radps: y[12],
        }
    }
}
