//! Presenting results: the physical units users quote for each kind of number.

pub mod calibration;
pub mod characterisation;
pub mod comparison;
pub mod evaluation;
pub mod navigation;
pub mod selection;
pub mod units;
