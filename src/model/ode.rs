//! The model as the integrator sees it: [`Dynamics`] is an [`OdeSystem`] on its 13-component
//! state, with the centre of mass's z as the elevation of the depth events, broadside as the
//! kink, and the quaternion's renormalisation as the projection.

use super::dynamics::Dynamics;
use super::state::{normalise_quaternion, State, POS, STATE_LEN};
use crate::integrate::OdeSystem;

impl OdeSystem<STATE_LEN> for Dynamics {
    #[inline]
    fn rhs(&self, y: &State) -> State {
        Dynamics::rhs(self, y)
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
    #[inline]
    fn project(&self, y: &mut State) {
        normalise_quaternion(y);
    }
}
