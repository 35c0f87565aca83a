//! Reading inputs: IMU logs (CSV, CSV.gz, Parquet) with declared columns and units, GNSS and
//! reference position logs (RTKLIB `.pos`, CSV). The only module that uses polars (in
//! `table.rs`); everything it returns is plain `Vec<f64>` data in SI units.

pub mod artefact;
pub mod error;
pub mod imu;
pub mod position;
pub mod rtklib_pos;
pub(crate) mod table;
pub mod wv_table;
