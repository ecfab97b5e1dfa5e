//! The model as the integrator sees it: [`Dynamics`] is an [`OdeSystem`] on its 13-component
//! state, with the centre of mass's z as the elevation of the depth events, broadside as the
//! kink, and the quaternion's renormalisation as the projection.

use super::dynamics::Dynamics;
use super::state::{normalise_quaternion, unit_quaternion_lanes, State, POS, QUAT, STATE_LEN, VEL};
use crate::integrate::{KinkAtEnds, OdeSystem};
use crate::lanes::{Avx2, F64x4, V3};

impl OdeSystem<STATE_LEN> for Dynamics {
    #[inline]
    fn rhs(&self, y: &State) -> State {
        Dynamics::rhs(self, y)
    }
    /// The lane-generic right-hand side on four lanes, compiled for AVX2 when the CPU has it.
    #[inline(always)]
    fn rhs_x4(&self, y: &[F64x4; STATE_LEN], out: &mut [F64x4; STATE_LEN], avx2: Option<Avx2>) {
        match avx2 {
            // SAFETY: an `Avx2` exists only when the CPU has AVX2.
            Some(_) => unsafe { rhs_x4_avx2(self, y, out) },
            None => rhs_x4_portable(self, y, out),
        }
    }
    #[inline]
    fn speed_mps(&self, y: &State) -> f64 {
        self.speed_through_water(y)
    }
    #[inline]
    fn elevation_m(&self, y: &State) -> f64 {
        y[POS + 2]
    }
    #[inline]
    fn kink_function(&self, y: &State) -> Option<f64> {
        self.broadside_function(y)
    }
    /// The broadside function of the four ends and of their normalised quaternions, on all four
    /// lanes at once (inlined into the lane trial, compiled for AVX2 with it).
    #[inline(always)]
    fn kink_at_trial_ends_x4(&self, y1: &[F64x4; STATE_LEN]) -> Option<KinkAtEnds<F64x4>> {
        let q = [y1[QUAT], y1[QUAT + 1], y1[QUAT + 2], y1[QUAT + 3]];
        let velocity = V3::new(y1[VEL], y1[VEL + 1], y1[VEL + 2]);
        Some(KinkAtEnds {
            computed: self.broadside_lanes(q, velocity)?,
            projected: self.broadside_lanes(unit_quaternion_lanes(q), velocity)?,
        })
    }
    #[inline]
    fn project(&self, y: &mut State) {
        normalise_quaternion(y);
    }
}

/// [`Dynamics::rhs_lanes`] on four lanes with AVX2 instructions (one copy, shared by the stages).
///
/// # Safety
/// The CPU must have AVX2.
#[target_feature(enable = "avx2")]
#[inline(never)]
unsafe fn rhs_x4_avx2(dynamics: &Dynamics, y: &[F64x4; STATE_LEN], out: &mut [F64x4; STATE_LEN]) {
    *out = dynamics.rhs_lanes(y);
}

/// The same four lanes without AVX2 (one copy of the code, as for AVX2).
#[inline(never)]
fn rhs_x4_portable(dynamics: &Dynamics, y: &[F64x4; STATE_LEN], out: &mut [F64x4; STATE_LEN]) {
    *out = dynamics.rhs_lanes(y);
}
