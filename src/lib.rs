pub mod slope;
