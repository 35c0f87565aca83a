//! Stages: the only place where numerics meet data sources and artefacts. One file per stage
//! kind, each with a `VERSION` that changes whenever its results would.

pub mod calibrate;
pub mod characterise;
pub mod evaluate;
pub mod ingest;
pub mod navigate;
pub mod select;
