//! The flat state vector of one body and its accessors (model.md §2.1): shared by the
//! right-hand side ([`super::dynamics`]), the water entry ([`super::entry`]) and every consumer of
//! states, so that none of them depends on another for the layout.
//!
//! `[x, y, z, u_x, u_y, u_z, q_w, q_x, q_y, q_z, ω_1, ω_2, ω_3]` — position of the centre of mass
//! and velocity in the earth frame E (z up, z = 0 the mean surface), the unit quaternion that
//! rotates body-frame vectors into E, and the angular velocity in body components (axis 1 = e,
//! tail → nose). A flat array keeps the integrators allocation-free.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};

use crate::lanes::{LaneMask, Lanes};

/// Number of state components.
pub const STATE_LEN: usize = 13;
/// The flat state vector (see the module docs for the layout).
pub type State = [f64; STATE_LEN];

pub const POS: usize = 0;
pub const VEL: usize = 3;
pub const QUAT: usize = 6;
pub const OMEGA: usize = 10;

#[inline]
pub fn position(y: &State) -> Vector3<f64> {
    Vector3::new(y[POS], y[POS + 1], y[POS + 2])
}
#[inline]
pub fn velocity(y: &State) -> Vector3<f64> {
    Vector3::new(y[VEL], y[VEL + 1], y[VEL + 2])
}
#[inline]
pub fn angular_velocity(y: &State) -> Vector3<f64> {
    Vector3::new(y[OMEGA], y[OMEGA + 1], y[OMEGA + 2])
}
/// The orientation, normalised (the stored quaternion drifts from unit length at O(tolerance)).
#[inline]
pub fn orientation(y: &State) -> UnitQuaternion<f64> {
    UnitQuaternion::from_quaternion(Quaternion::new(
        y[QUAT],
        y[QUAT + 1],
        y[QUAT + 2],
        y[QUAT + 3],
    ))
}

/// Assemble a state from its parts.
pub fn make_state(
    pos: Vector3<f64>,
    vel: Vector3<f64>,
    q: UnitQuaternion<f64>,
    omega_body: Vector3<f64>,
) -> State {
    [
        pos.x,
        pos.y,
        pos.z,
        vel.x,
        vel.y,
        vel.z,
        q.w,
        q.i,
        q.j,
        q.k,
        omega_body.x,
        omega_body.y,
        omega_body.z,
    ]
}

/// Rescale the quaternion part to unit length.
#[inline]
pub fn normalise_quaternion(y: &mut State) {
    let q = unit_quaternion_lanes([y[QUAT], y[QUAT + 1], y[QUAT + 2], y[QUAT + 3]]);
    y[QUAT..QUAT + 4].copy_from_slice(&q);
}

/// (w, x, y, z) rescaled to unit length, lane by lane; a zero or non-finite norm leaves the lane
/// as it is. [`normalise_quaternion`] of one member, and the lane stepper's projection of four.
#[inline(always)]
pub fn unit_quaternion_lanes<L: Lanes>(q: [L; 4]) -> [L; 4] {
    let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
    let scalable = n.gt(L::splat(0.0)).and(n.lt(L::splat(f64::INFINITY)));
    let inv = L::splat(1.0) / n;
    let mut out = q;
    for v in &mut out {
        *v = L::select(scalable, *v * inv, *v);
    }
    out
}
