pub mod slope;
pub mod stats;
