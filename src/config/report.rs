//! `[report]` → [`ReportSpec`]: which documents to render, the title, and an optional
//! folder of replacement templates.

use toml::Spanned;

use crate::config::pipeline::{ReportFormat, ReportSpec};
use crate::config::schema::RawReport;
use crate::config::validate::Validator;
use crate::suggest::suggest;

/// The format names `formats` accepts.
const FORMATS: [&str; 2] = ["html", "pdf"];

/// Validate `[report]`.
pub(crate) fn report_spec(v: &mut Validator, raw: Spanned<RawReport>) -> Option<ReportSpec> {
    let r = raw.into_inner();
    let mut formats = Vec::new();
    let mut ok = true;
    match &r.formats {
        None => formats = vec![ReportFormat::Html, ReportFormat::Pdf],
        Some(list) => {
            for f in list {
                let format = match f.get_ref().as_str() {
                    "html" => ReportFormat::Html,
                    "pdf" => ReportFormat::Pdf,
                    other => {
                        let help = suggest(other, &FORMATS)
                            .map(|s| format!("did you mean `{s}`?"))
                            .or_else(|| Some("use \"html\" and/or \"pdf\"".into()));
                        v.report(f.span(), format!("unknown report format `{other}`"), help);
                        ok = false;
                        continue;
                    }
                };
                if formats.contains(&format) {
                    v.report(
                        f.span(),
                        format!("format `{}` is listed twice", f.get_ref()),
                        None,
                    );
                    ok = false;
                }
                formats.push(format);
            }
        }
    }
    let templates = match &r.templates {
        Some(t) => {
            let dir = v.base_dir().join(t.get_ref());
            if dir.is_dir() {
                Some(dir)
            } else {
                v.report(
                    t.span(),
                    format!("template folder `{}` does not exist", dir.display()),
                    Some(
                        "give a folder (relative to the pipeline file) holding `report.html.j2` and/or `report.typ`"
                            .into(),
                    ),
                );
                ok = false;
                None
            }
        }
        None => None,
    };
    ok.then_some(ReportSpec {
        title: r.title,
        formats,
        templates,
    })
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use crate::config::{ConfigError, parse};

    use super::*;

    const BASE: &str = "[pipeline]\nname = \"r\"\n[[unit]]\nid = \"u\"\n[unit.static.simulate]\nrate_hz = 100\nsamples = 1024\n[unit.static.simulate.gyro_x]\nwn = \"1 deg/√h\"\n";

    fn spec(report: &str) -> Result<Option<ReportSpec>, Vec<(String, Option<String>)>> {
        match parse(
            &format!("{BASE}{report}"),
            "r.toml",
            Path::new("."),
            &Default::default(),
        ) {
            Ok(p) => Ok(p.report),
            Err(ConfigError::Invalid { diagnostics, .. }) => Err(diagnostics
                .into_iter()
                .map(|d| (d.message, d.help))
                .collect()),
            Err(e) => panic!("{e}"),
        }
    }

    #[test]
    fn absent_means_no_report_and_an_empty_table_renders_both() {
        assert!(spec("").unwrap().is_none());
        let s = spec("[report]\n").unwrap().unwrap();
        assert_eq!(s.formats, [ReportFormat::Html, ReportFormat::Pdf]);
        assert!(s.title.is_none() && s.templates.is_none());
        let s = spec("[report]\nformats = [\"pdf\"]\ntitle = \"T\"\ntemplates = \"src\"\n")
            .unwrap()
            .unwrap();
        assert_eq!(s.formats, [ReportFormat::Pdf]);
        assert_eq!(s.title.as_deref(), Some("T"));
        assert!(s.templates.unwrap().ends_with("src"));
    }

    #[test]
    fn unknown_formats_repeats_and_missing_template_folders_are_reported() {
        let e = spec("[report]\nformats = [\"htm\", \"pdf\", \"pdf\"]\ntemplates = \"nope\"\n")
            .unwrap_err();
        assert_eq!(e.len(), 3, "{e:?}");
        assert_eq!(e[0].0, "unknown report format `htm`");
        assert_eq!(e[0].1.as_deref(), Some("did you mean `html`?"));
        assert_eq!(e[1].0, "format `pdf` is listed twice");
        assert!(e[2].0.contains("template folder") && e[2].0.contains("nope"));
        let e = spec("[report]\nformat = [\"html\"]\n").unwrap_err();
        assert!(e[0].0.contains("format"), "{e:?}");
    }
}
