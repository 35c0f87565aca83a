//! Pure navigation numerics: the WGS-84 Earth model, attitude representations and the
//! strapdown mechanization in the local NED frame, with KF-GINS' conventions (NED navigation
//! frame, FRD body frame, quaternion attitude q_b^n, ZYX Euler angles, increments or rates as
//! IMU input). No files, no polars: slices and nalgebra types in, plain structs out.

pub mod alignment;
pub mod attitude;
pub mod constraints;
pub mod earth;
pub mod ekf;
pub mod error_model;
pub mod mechanization;
pub mod outage;
pub mod series;
pub mod start;
pub mod tuning;
