//! wavestrike: the wave effect on the trajectory of a high-speed rigid body in a water column.
//!
//! Data flows one way through one module per stage:
//! [`config`] → [`slope`] sampling → [`integrate`] (the [`model`]) → [`slicing`] → [`stats`] →
//! [`sinks`] and [`report`]. [`pipeline`] wires the stages for a run.

pub mod body;
pub mod fixtures;
pub mod integrate;
pub mod model;
pub mod slicing;
