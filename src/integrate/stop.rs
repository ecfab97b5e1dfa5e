//! Why an integration ended.

use serde::{Deserialize, Serialize};

/// Why a member's integration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StopReason {
    /// Crossed the deepest requested depth (success): the last depth-plane event.
    ReachedDeepestDepth,
    /// Speed through the water fell below the threshold.
    SpeedStall,
    /// Simulated time limit reached.
    TimeLimit,
    /// The state became NaN or infinite (numerical failure).
    NonFiniteState,
    /// The adaptive step fell below its minimum (numerical failure).
    StepSizeUnderflow,
    /// Too many steps (numerical failure).
    StepLimit,
}

impl StopReason {
    pub fn as_str(self) -> &'static str {
        match self {
            StopReason::ReachedDeepestDepth => "reached-deepest-depth",
            StopReason::SpeedStall => "speed-stall",
            StopReason::TimeLimit => "time-limit",
            StopReason::NonFiniteState => "non-finite-state",
            StopReason::StepSizeUnderflow => "step-size-underflow",
            StopReason::StepLimit => "step-limit",
        }
    }
    /// The member stopped before the deepest requested depth, for any reason (a numerical failure,
    /// the time limit, a speed stall): it is quarantined, i.e. listed with its reason in the
    /// manifest and the member outputs and counted as excluded at every depth it did not reach.
    pub fn is_quarantined(self) -> bool {
        self != StopReason::ReachedDeepestDepth
    }
    /// A numerical failure (as opposed to a physical stop).
    pub fn is_failure(self) -> bool {
        matches!(
            self,
            StopReason::NonFiniteState | StopReason::StepSizeUnderflow | StopReason::StepLimit
        )
    }
}

impl std::fmt::Display for StopReason {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}
