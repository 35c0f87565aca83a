//! Presenting results: per-stage CSV tables and text (`calibration`, `characterisation`,
//! `selection`, display `units`), and the report — one model (`model`, built by `build` from
//! the stages' results) rendered as self-contained HTML (`html`) and PDF (`pdf`), with figures
//! from the generic plot builders (`plots`).

pub mod across_units;
pub mod build;
pub mod calibration;
pub mod characterisation;
mod comparison;
pub mod evaluation;
mod figures;
pub mod html;
pub mod model;
pub mod navigation;
pub(crate) mod outage_section;
pub mod output;
pub mod pdf;
pub mod plots;
pub mod provenance;
pub mod selection;
mod tables;
pub mod units;
