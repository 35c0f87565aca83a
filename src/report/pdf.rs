//! The PDF report: typst as a library. A minimal [`World`]: the main source is the template
//! (`templates/report.typ`, embedded; a file of that name in the `[report] templates` folder
//! replaces it), the report model is the virtual file `/report.json` (read with `json(..)`),
//! figure n is the virtual file `/figures/n.svg`; fonts are typst-assets' embedded fonts only
//! (no system fonts), there is no network or package access, and "today" is the run date, so
//! the PDF depends on the report model alone.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::LazyLock;

use typst::diag::{FileError, FileResult, SourceDiagnostic};
use typst::ecow::EcoVec;
use typst::foundations::{Bytes, Datetime, Smart};
use typst::syntax::{FileId, RootedPath, Source, VirtualPath, VirtualRoot};
use typst::text::{Font, FontBook};
use typst::utils::LazyHash;
use typst::{Library, LibraryExt, World};
use typst_layout::PagedDocument;

use crate::report::html::template_source;
use crate::report::model::Report;

/// The embedded template.
const TEMPLATE: &str = include_str!("../../templates/report.typ");

/// The template's file name (also in an override folder).
pub const TEMPLATE_NAME: &str = "report.typ";

/// Why the PDF could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum PdfError {
    #[error("cannot read template `{path}`: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The template failed to compile or export (typst's messages, one per line).
    #[error("template `{name}`: {messages}")]
    Typst { name: String, messages: String },
}

/// The embedded fonts and their book, loaded once.
static FONTS: LazyLock<(LazyHash<FontBook>, Vec<Font>)> = LazyLock::new(|| {
    let fonts: Vec<Font> = typst_assets::fonts()
        .flat_map(|data| Font::iter(Bytes::new(data)))
        .collect();
    (LazyHash::new(FontBook::from_fonts(&fonts)), fonts)
});

static LIBRARY: LazyLock<LazyHash<Library>> =
    LazyLock::new(|| LazyHash::new(<Library as LibraryExt>::default()));

/// A virtual project file.
fn file_id(path: &str) -> FileId {
    RootedPath::new(
        VirtualRoot::Project,
        VirtualPath::new(path).expect("a valid virtual path"),
    )
    .intern()
}

/// The world one report is compiled in.
struct ReportWorld {
    main: Source,
    files: HashMap<FileId, Bytes>,
    today: Option<Datetime>,
}

impl World for ReportWorld {
    fn library(&self) -> &LazyHash<Library> {
        &LIBRARY
    }

    fn book(&self) -> &LazyHash<FontBook> {
        &FONTS.0
    }

    fn main(&self) -> FileId {
        self.main.id()
    }

    fn source(&self, id: FileId) -> FileResult<Source> {
        if id == self.main.id() {
            Ok(self.main.clone())
        } else {
            Err(FileError::NotSource)
        }
    }

    fn file(&self, id: FileId) -> FileResult<Bytes> {
        if id == self.main.id() {
            return Ok(Bytes::from_string(self.main.clone()));
        }
        self.files
            .get(&id)
            .cloned()
            .ok_or_else(|| FileError::NotFound(PathBuf::from(id.vpath().get_with_slash())))
    }

    fn font(&self, index: usize) -> Option<Font> {
        FONTS.1.get(index).cloned()
    }

    fn today(&self, _offset: Option<typst::foundations::Duration>) -> Option<Datetime> {
        self.today
    }
}

/// The date part of an RFC 3339 UTC time (`2026-08-09T…`).
fn date_of(rfc3339: &str) -> Option<Datetime> {
    let mut parts = rfc3339.get(..10)?.split('-');
    let y = parts.next()?.parse().ok()?;
    let m = parts.next()?.parse().ok()?;
    let d = parts.next()?.parse().ok()?;
    Datetime::from_ymd(y, m, d)
}

/// Render `report` as a PDF.
pub fn render(report: &Report, templates: Option<&Path>) -> Result<Vec<u8>, PdfError> {
    let (name, source) =
        template_source(templates, TEMPLATE_NAME, TEMPLATE).map_err(|source| PdfError::Read {
            path: templates.map_or_else(PathBuf::new, |d| d.join(TEMPLATE_NAME)),
            source,
        })?;
    let mut files = HashMap::new();
    let json = serde_json::to_vec(report).expect("the report serialises");
    files.insert(file_id("/report.json"), Bytes::new(json));
    for f in report.figures() {
        files.insert(
            file_id(&format!("/figures/{}.svg", f.number)),
            Bytes::from_string(f.svg.clone()),
        );
    }
    let world = ReportWorld {
        main: Source::new(file_id("/report.typ"), source),
        files,
        today: date_of(&report.run.date_utc),
    };
    let fail = |diags: EcoVec<SourceDiagnostic>| PdfError::Typst {
        name: name.clone(),
        messages: diags
            .iter()
            .map(|d| d.message.as_str())
            .collect::<Vec<_>>()
            .join("; "),
    };
    let document = typst::compile::<PagedDocument>(&world)
        .output
        .map_err(fail)?;
    let options = typst_pdf::PdfOptions {
        ident: Smart::Custom(format!("driftlab-report-{}", report.run.pipeline)),
        creator: Smart::Custom(Some(format!("driftlab {}", report.run.tool_version))),
        ..typst_pdf::PdfOptions::default()
    };
    typst_pdf::pdf(&document, &options).map_err(fail)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_dates_become_typst_dates() {
        assert_eq!(
            date_of("2024-06-30T23:59:59Z"),
            Datetime::from_ymd(2024, 6, 30)
        );
        assert_eq!(date_of("junk"), None);
    }

    #[test]
    fn the_pdf_is_reproducible_and_template_errors_are_reported() {
        use crate::report::model::{Block, Section, test_report};
        let mut r = test_report(vec![Section {
            id: "s".into(),
            title: "Section".into(),
            blocks: vec![Block::Note {
                text: "a note".into(),
            }],
        }]);
        r.number();
        let a = render(&r, None).unwrap();
        assert!(a.starts_with(b"%PDF-"));
        assert_eq!(a, render(&r, None).unwrap(), "two renders differ");
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join(TEMPLATE_NAME), "#let x = (").unwrap();
        let e = render(&r, Some(dir.path())).unwrap_err().to_string();
        assert!(
            e.starts_with("template `") && e.contains(TEMPLATE_NAME),
            "{e}"
        );
    }

    #[test]
    fn the_stage_table_typesets_with_its_cache_keys() {
        use crate::report::model::{test_report, test_stage};
        let mut r = test_report(Vec::new());
        let key = "0123456789abcdef".repeat(4);
        r.provenance.stages = vec![test_stage("select", 2, &key, "computed")];
        let pdf = render(&r, None).unwrap();
        // The text layer, when poppler-utils is installed (CI installs it).
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.pdf");
        std::fs::write(&path, &pdf).unwrap();
        let Ok(out) = std::process::Command::new("pdftotext")
            .arg(&path)
            .arg("-")
            .output()
        else {
            assert!(
                std::env::var_os("DRIFTLAB_REQUIRE_TOOLS").is_none_or(|v| v.is_empty() || v == "0"),
                "`pdftotext` not installed, and DRIFTLAB_REQUIRE_TOOLS is set"
            );
            eprintln!("skipping the text check: `pdftotext` not installed");
            return;
        };
        let text = String::from_utf8_lossy(&out.stdout).replace(char::is_whitespace, "");
        for s in ["select/u", key.as_str(), "computed", "cachekey(blake3)"] {
            assert!(text.contains(s), "{s} not in {text}");
        }
    }

    #[test]
    fn only_embedded_fonts_are_known() {
        let families: Vec<&str> = FONTS.0.families().map(|(f, _)| f).collect();
        assert!(
            families.iter().any(|f| f.contains("Libertinus Serif")),
            "{families:?}"
        );
        assert!(FONTS.1.len() >= 10);
    }
}
