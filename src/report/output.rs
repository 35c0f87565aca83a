//! The files of a report: `report.json` (the model), `tables/<n>-<slug>.csv` (every table),
//! and the documents `[report] formats` asks for (`report.html`, `report.pdf`).

use std::path::{Path, PathBuf};

use crate::config::pipeline::{ReportFormat, ReportSpec};
use crate::report::html::{self, HtmlError};
use crate::report::model::Report;
use crate::report::pdf::{self, PdfError};

/// Why a document could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error("HTML report: {0}")]
    Html(#[from] HtmlError),
    #[error("PDF report: {0}")]
    Pdf(#[from] PdfError),
}

/// The report's files under `dir`: (path, bytes).
pub fn files(
    report: &Report,
    spec: &ReportSpec,
    dir: &Path,
) -> Result<Vec<(PathBuf, Vec<u8>)>, RenderError> {
    let mut out = vec![(
        dir.join("report.json"),
        serde_json::to_vec_pretty(report).expect("the report serialises"),
    )];
    for t in report.tables() {
        out.push((
            dir.join("tables").join(t.file_name()),
            t.to_csv().into_bytes(),
        ));
    }
    let templates = spec.templates.as_deref();
    for format in &spec.formats {
        match format {
            ReportFormat::Html => out.push((
                dir.join("report.html"),
                html::render(report, templates)?.into_bytes(),
            )),
            ReportFormat::Pdf => {
                out.push((dir.join("report.pdf"), pdf::render(report, templates)?));
            }
        }
    }
    Ok(out)
}
