//! The HTML report: the report model through a minijinja template
//! (`templates/report.html.j2`, embedded; a file of that name in the `[report] templates`
//! folder replaces it). One self-contained file: inline CSS, SVG and a few lines of script.

use std::path::{Path, PathBuf};

use minijinja::value::{Serde, Value};
use minijinja::{AutoEscape, Environment, context};

use crate::report::model::Report;

/// The embedded template.
const TEMPLATE: &str = include_str!("../../templates/report.html.j2");

/// The template's file name (also in an override folder).
pub const TEMPLATE_NAME: &str = "report.html.j2";

/// Why the HTML could not be rendered.
#[derive(Debug, thiserror::Error)]
pub enum HtmlError {
    #[error("cannot read template `{path}`: {source}")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("template `{name}`: {source:#}")]
    Template {
        name: String,
        #[source]
        source: minijinja::Error,
    },
}

/// The template text: `dir/report.html.j2` when that file exists, else the embedded one;
/// with the name to report errors under.
pub(crate) fn template_source(
    dir: Option<&Path>,
    file: &str,
    embedded: &'static str,
) -> std::io::Result<(String, String)> {
    if let Some(path) = dir.map(|d| d.join(file))
        && path.is_file()
    {
        return Ok((path.display().to_string(), std::fs::read_to_string(&path)?));
    }
    Ok((format!("<embedded {file}>"), embedded.to_owned()))
}

/// Render `report` as one HTML page.
pub fn render(report: &Report, templates: Option<&Path>) -> Result<String, HtmlError> {
    let (name, source) =
        template_source(templates, TEMPLATE_NAME, TEMPLATE).map_err(|source| HtmlError::Read {
            path: templates.map_or_else(PathBuf::new, |d| d.join(TEMPLATE_NAME)),
            source,
        })?;
    let fail = |source| HtmlError::Template {
        name: name.clone(),
        source,
    };
    let mut env = Environment::new();
    env.set_auto_escape_callback(|_| AutoEscape::Html);
    env.add_template_owned(name.clone(), source).map_err(fail)?;
    env.get_template(&name)
        .map_err(fail)?
        .render(context! { report => Value::from(Serde(report)) })
        .map_err(fail)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::report::model::{
        Block, Cell, Column, Figure, Section, Table, test_report, test_stage,
    };

    fn report() -> Report {
        let mut t = Table::new(
            "t".into(),
            "Noise <b>terms</b> & more".into(),
            vec![Column::text("axis"), Column::num("N", "deg/√h")],
        );
        t.push(vec![Cell::text("x"), Cell::num(0.25)]);
        let mut r = test_report(vec![Section {
            id: "unit-u".into(),
            title: "Unit u".into(),
            blocks: vec![
                Block::Table(t),
                Block::Figure(Figure {
                    number: 0,
                    slug: "f".into(),
                    caption: "A figure".into(),
                    svg: "<svg viewBox=\"0 0 1 1\"><text>τ</text></svg>".into(),
                }),
            ],
        }]);
        r.number();
        r
    }

    #[test]
    fn captions_are_escaped_svg_is_inline_and_numbers_carry_values() {
        let html = render(&report(), None).unwrap();
        assert!(html.contains("<b>Table 1.</b> Noise &lt;b&gt;terms&lt;&#x2f;b&gt; &amp; more"));
        assert!(html.contains("<svg viewBox=\"0 0 1 1\"><text>τ</text></svg>"));
        assert!(html.contains("<b>Figure 1.</b> A figure"));
        assert!(html.contains("N <span class=\"unit\">[deg&#x2f;√h]</span>"));
        assert!(html.contains("<td class=\"num\" data-v=\"0.25\">0.2500</td>"));
        assert!(html.contains("Reproduce with <code>driftlab run p.toml</code>"));
        assert!(!html.contains("http://") && !html.contains("https://"));
    }

    #[test]
    fn the_provenance_lists_the_stage_cache_keys_when_there_are_some() {
        let mut r = report();
        assert!(!render(&r, None).unwrap().contains("id=\"stages\""));
        let key = "ab".repeat(32);
        r.provenance.stages = vec![test_stage("characterise", 3, &key, "cached")];
        let html = render(&r, None).unwrap();
        assert!(html.contains("id=\"stages\""));
        assert!(html.contains(&format!(
            "<tr><td><code>characterise&#x2f;u</code></td><td>characterise</td><td class=\"num\" data-v=\"3\">3</td><td><code>{key}</code></td><td>cached</td></tr>"
        )));
        assert!(html.contains("Run 2024-06-30T12:00:00Z (UTC) with driftlab 0."));
    }

    #[test]
    fn a_template_folder_overrides_the_embedded_template() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(
            dir.path().join(TEMPLATE_NAME),
            "{{ report.title }}: {{ report.sections | length }} section",
        )
        .unwrap();
        assert_eq!(render(&report(), Some(dir.path())).unwrap(), "T: 1 section");
        // A folder without the file keeps the embedded template.
        let empty = tempfile::tempdir().unwrap();
        assert!(
            render(&report(), Some(empty.path()))
                .unwrap()
                .starts_with("<!DOCTYPE html>")
        );
        std::fs::write(dir.path().join(TEMPLATE_NAME), "{% if %}").unwrap();
        let e = render(&report(), Some(dir.path())).unwrap_err().to_string();
        assert!(e.contains(TEMPLATE_NAME), "{e}");
    }
}
