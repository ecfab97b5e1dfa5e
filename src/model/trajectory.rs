//! A recorded trajectory: the integrator's samples with the model's diagnostics at each, made
//! once by the stage that integrates, so that the sinks only format them.

use super::dynamics::{Diagnostics, Dynamics};
use super::state::State;

/// (t, state) samples (s, state units) and the diagnostics (forces, coefficients, …) at each
/// sample of their finite prefix.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trajectory {
    pub samples: Vec<(f64, State)>,
    /// `diagnostics[i]` is at `samples[i]`, for the samples before the first non-finite one (a
    /// failed member may end in NaN or infinite states, where the model has no diagnostics).
    pub diagnostics: Vec<Diagnostics>,
}

impl Trajectory {
    /// The samples and the diagnostics `dynamics` computes at each finite one.
    pub fn new(dynamics: &Dynamics, samples: Vec<(f64, State)>) -> Trajectory {
        let finite = samples
            .iter()
            .position(|(t, y)| !t.is_finite() || y.iter().any(|v| !v.is_finite()))
            .unwrap_or(samples.len());
        let diagnostics = samples[..finite]
            .iter()
            .map(|(_, y)| dynamics.diagnostics(y))
            .collect();
        Trajectory {
            samples,
            diagnostics,
        }
    }
    /// The finite prefix of the samples, and their diagnostics.
    pub fn finite(&self) -> (&[(f64, State)], &[Diagnostics]) {
        (&self.samples[..self.diagnostics.len()], &self.diagnostics)
    }
    pub fn len(&self) -> usize {
        self.samples.len()
    }
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }
}
