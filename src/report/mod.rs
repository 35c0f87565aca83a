//! The report document, and only the document: one model ([`model`], built by [`build`]
//! from the stages' typed results) rendered as a self-contained HTML page ([`html`]) and a
//! PDF ([`pdf`]), with tables ([`tables`], [`comparison`], [`outage_section`] with
//! [`study_section`] and [`variants_table`]) and figures
//! from the generic plot builders ([`plots`], [`figures`]). The per-stage CSV and text
//! writers live with their stages; the report stage itself is `stages::report`.

pub(crate) mod build;
mod comparison;
mod figures;
pub(crate) mod html;
pub(crate) mod model;
pub(crate) mod outage_section;
pub(crate) mod output;
pub(crate) mod pdf;
pub(crate) mod plots;
pub(crate) mod provenance;
mod study_section;
mod tables;
mod variants_table;
