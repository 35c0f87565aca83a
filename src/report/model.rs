//! The report model: one serialisable document (`report.json`) that the HTML and PDF
//! renderers read, so both show the same numbered tables and figures.
//!
//! Field names are part of the output format: a report has a `title`, `run` information,
//! `provenance` and `sections`; a section holds `blocks`, each a numbered, captioned `table`
//! (columns with their units, rows of formatted cells with the raw values), a numbered,
//! captioned `figure` (an SVG document) or a `note`. Other stages (e.g. navigation) add their
//! results as more sections of the same blocks.

use std::collections::BTreeMap;

use serde::{Deserialize, Serialize};

/// Version of the report document's layout; bump when a field changes meaning.
pub const REPORT_SCHEMA: u32 = 1;

/// The whole report.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// [`REPORT_SCHEMA`].
    pub schema: u32,
    /// Title shown at the top (`[report] title`, else the pipeline's title).
    pub title: String,
    pub run: RunInfo,
    pub provenance: Provenance,
    /// Per unit, then the comparison across units, then sections of later stages.
    pub sections: Vec<Section>,
}

/// What was run, when and by which tool.
#[derive(Clone, Debug, Serialize)]
pub struct RunInfo {
    /// The pipeline's `name`.
    pub pipeline: String,
    /// Run date, UTC, RFC 3339 (`2026-08-09T14:03:27Z`).
    pub date_utc: String,
    /// driftlab's version.
    pub tool_version: String,
    /// Stage name → the version of its algorithm.
    pub stage_versions: BTreeMap<String, u32>,
    /// The unit ids, in pipeline order.
    pub units: Vec<String>,
}

/// Everything needed to know what produced the numbers and to produce them again.
#[derive(Clone, Debug, Serialize)]
pub struct Provenance {
    /// The pipeline file as given, or `<embedded demo pipeline>`.
    pub pipeline_file: String,
    /// blake3 hex of the pipeline text.
    pub pipeline_blake3: String,
    /// Every input data file with its content hash.
    pub inputs: Vec<InputFile>,
    /// The resolved parameters (SI units, defaults filled in) as JSON.
    pub parameters: serde_json::Value,
    /// The exact command that reproduces this run.
    pub command: String,
    /// Every stage instance with its cache key, in run order; empty when the report was not
    /// built through the cache.
    pub stages: Vec<StageProvenance>,
}

/// One stage instance and its cache entry.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct StageProvenance {
    /// The instance, e.g. `characterise/imu1`.
    pub id: String,
    /// The stage kind, e.g. `characterise`.
    pub kind: String,
    /// The version of the stage's algorithm (its `VERSION`).
    pub version: u32,
    /// The cache key, blake3 hex.
    pub key: String,
    /// What the engine did with it, e.g. `computed` or `cached`.
    pub status: String,
}

/// One input data file.
#[derive(Clone, Debug, Serialize)]
pub struct InputFile {
    /// The unit that reads it.
    pub unit: String,
    /// `static`, `dynamic`, `gnss`, `reference`, `calibration`.
    pub role: String,
    /// Absolute path.
    pub path: String,
    /// blake3 hex of the file's bytes.
    pub blake3: String,
    /// Size [bytes].
    pub bytes: u64,
}

/// A titled part of the report.
#[derive(Clone, Debug, Serialize)]
pub struct Section {
    /// Anchor and file-name part, e.g. `unit-imu1`.
    pub id: String,
    pub title: String,
    pub blocks: Vec<Block>,
}

/// One element of a section.
#[derive(Clone, Debug, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Block {
    /// A subheading inside a section.
    Heading {
        text: String,
    },
    /// A paragraph of explanation.
    Note {
        text: String,
    },
    Table(Table),
    Figure(Figure),
}

/// A numbered, captioned table.
#[derive(Clone, Debug, Serialize)]
pub struct Table {
    /// 1-based, across the whole report (assigned by [`Report::number`]).
    pub number: usize,
    /// File-name part, e.g. `imu1-allan-gyro` (→ `tables/3-imu1-allan-gyro.csv`).
    pub slug: String,
    pub caption: String,
    pub columns: Vec<Column>,
    /// One cell per column.
    pub rows: Vec<Vec<Cell>>,
}

/// A table column.
#[derive(Clone, Debug, Serialize)]
pub struct Column {
    pub name: String,
    /// Unit of every number in the column (`None`: text or dimensionless counts).
    pub unit: Option<String>,
}

/// A table cell: the text shown and, for numbers, the raw value in the column's unit.
#[derive(Clone, Debug, Serialize)]
pub struct Cell {
    pub text: String,
    pub value: Option<f64>,
}

/// A numbered, captioned figure.
#[derive(Clone, Debug, Serialize)]
pub struct Figure {
    /// 1-based, across the whole report (assigned by [`Report::number`]).
    pub number: usize,
    /// File-name part, e.g. `imu1-adev-gyro`.
    pub slug: String,
    pub caption: String,
    /// A standalone SVG document (vector; text as `<text>`).
    pub svg: String,
}

impl Column {
    /// A column of numbers in `unit`.
    pub fn num(name: &str, unit: &str) -> Column {
        Column {
            name: name.to_owned(),
            unit: Some(unit.to_owned()),
        }
    }

    /// A column of text or unitless values.
    pub fn text(name: &str) -> Column {
        Column {
            name: name.to_owned(),
            unit: None,
        }
    }

    /// The header as shown and written to CSV: `name [unit]`.
    pub fn header(&self) -> String {
        match &self.unit {
            Some(u) => format!("{} [{u}]", self.name),
            None => self.name.clone(),
        }
    }
}

impl Cell {
    /// A text cell.
    pub fn text(s: impl Into<String>) -> Cell {
        Cell {
            text: s.into(),
            value: None,
        }
    }

    /// A number with four significant digits (scientific outside 0.01..10⁴); NaN shows `—`.
    pub fn num(x: f64) -> Cell {
        Cell {
            text: format_number(x),
            value: x.is_finite().then_some(x),
        }
    }

    /// An optional number (`None` shows `—`).
    pub fn opt(x: Option<f64>) -> Cell {
        x.map_or_else(|| Cell::text("—"), Cell::num)
    }

    /// A count.
    pub fn int(n: usize) -> Cell {
        Cell {
            text: n.to_string(),
            value: Some(n as f64),
        }
    }
}

/// A number with four significant digits: plain between 0.01 and 10⁴, else `1.234e-5`.
pub fn format_number(x: f64) -> String {
    if !x.is_finite() {
        return "—".to_owned();
    }
    let a = x.abs();
    if a == 0.0 {
        "0".to_owned()
    } else if (0.01..1e4).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        format!("{x:.decimals$}")
    } else {
        format!("{x:.3e}")
    }
}

impl Table {
    /// An unnumbered table (numbered by [`Report::number`]).
    pub fn new(slug: String, caption: String, columns: Vec<Column>) -> Table {
        Table {
            number: 0,
            slug,
            caption,
            columns,
            rows: Vec::new(),
        }
    }

    /// Append a row; it must have one cell per column.
    pub fn push(&mut self, row: Vec<Cell>) {
        assert_eq!(row.len(), self.columns.len(), "table row width");
        self.rows.push(row);
    }

    /// `tables/<number>-<slug>.csv`.
    pub fn file_name(&self) -> String {
        format!("{}-{}.csv", self.number, self.slug)
    }

    /// CSV text: headers `name [unit]`, raw values for numbers (shortest round-trip text),
    /// the shown text otherwise; cells quoted when they hold a comma, quote or newline.
    pub fn to_csv(&self) -> String {
        let quote = |s: &str| {
            if s.contains([',', '"', '\n']) {
                format!("\"{}\"", s.replace('"', "\"\""))
            } else {
                s.to_owned()
            }
        };
        let header: Vec<String> = self.columns.iter().map(|c| quote(&c.header())).collect();
        let mut out = header.join(",");
        out.push('\n');
        for row in &self.rows {
            let cells: Vec<String> = row
                .iter()
                .map(|c| match c.value {
                    Some(v) => format!("{v}"),
                    None if c.text == "—" => String::new(),
                    None => quote(&c.text),
                })
                .collect();
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        out
    }
}

impl Report {
    /// Number tables and figures in reading order, each kind from 1.
    pub fn number(&mut self) {
        let (mut tables, mut figures) = (0, 0);
        for block in self.sections.iter_mut().flat_map(|s| &mut s.blocks) {
            match block {
                Block::Table(t) => {
                    tables += 1;
                    t.number = tables;
                }
                Block::Figure(f) => {
                    figures += 1;
                    f.number = figures;
                }
                Block::Heading { .. } | Block::Note { .. } => {}
            }
        }
    }

    /// Every table, in order.
    pub fn tables(&self) -> impl Iterator<Item = &Table> {
        self.sections
            .iter()
            .flat_map(|s| &s.blocks)
            .filter_map(|b| match b {
                Block::Table(t) => Some(t),
                _ => None,
            })
    }

    /// Every figure, in order.
    pub fn figures(&self) -> impl Iterator<Item = &Figure> {
        self.sections
            .iter()
            .flat_map(|s| &s.blocks)
            .filter_map(|b| match b {
                Block::Figure(f) => Some(f),
                _ => None,
            })
    }
}

/// A report with empty run information and provenance around `sections`.
#[cfg(test)]
pub(crate) fn test_report(sections: Vec<Section>) -> Report {
    Report {
        schema: REPORT_SCHEMA,
        title: "T".into(),
        run: RunInfo {
            pipeline: "p".into(),
            date_utc: "2024-06-30T12:00:00Z".into(),
            tool_version: "0".into(),
            stage_versions: BTreeMap::new(),
            units: vec!["u".into()],
        },
        provenance: Provenance {
            pipeline_file: "p.toml".into(),
            pipeline_blake3: "00".into(),
            inputs: Vec::new(),
            parameters: serde_json::Value::Null,
            command: "driftlab run p.toml".into(),
            stages: Vec::new(),
        },
        sections,
    }
}

/// The stage instance `<kind>/u` of `kind` at `version` with cache key `key`.
#[cfg(test)]
pub(crate) fn test_stage(kind: &str, version: u32, key: &str, status: &str) -> StageProvenance {
    StageProvenance {
        id: format!("{kind}/u"),
        kind: kind.into(),
        version,
        key: key.into(),
        status: status.into(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_keep_four_significant_digits() {
        assert_eq!(format_number(0.0123456), "0.01235");
        assert_eq!(format_number(-2.5), "-2.500");
        assert_eq!(format_number(1234.4), "1234");
        assert_eq!(format_number(12346.0), "1.235e4");
        assert_eq!(format_number(0.000_115_275), "1.153e-4");
        assert_eq!(format_number(f64::NAN), "—");
    }

    #[test]
    fn csv_has_units_in_headers_raw_values_and_quoting() {
        let mut t = Table::new(
            "x".into(),
            "c".into(),
            vec![Column::text("model"), Column::num("β", "1/s")],
        );
        t.push(vec![Cell::text("a,\"b\""), Cell::num(0.1 + 0.2)]);
        t.push(vec![Cell::text("c"), Cell::opt(None)]);
        assert_eq!(
            t.to_csv(),
            "model,β [1/s]\n\"a,\"\"b\"\"\",0.30000000000000004\nc,\n"
        );
    }

    #[test]
    fn tables_and_figures_are_numbered_separately_in_reading_order() {
        let fig = |s: &str| {
            Block::Figure(Figure {
                number: 0,
                slug: s.into(),
                caption: String::new(),
                svg: String::new(),
            })
        };
        let tab = |s: &str| Block::Table(Table::new(s.into(), String::new(), Vec::new()));
        let mut r = test_report(vec![
            Section {
                id: "a".into(),
                title: String::new(),
                blocks: vec![tab("t1"), fig("f1"), tab("t2")],
            },
            Section {
                id: "b".into(),
                title: String::new(),
                blocks: vec![fig("f2"), tab("t3")],
            },
        ]);
        r.number();
        let t: Vec<(usize, &str)> = r.tables().map(|t| (t.number, t.slug.as_str())).collect();
        assert_eq!(t, [(1, "t1"), (2, "t2"), (3, "t3")]);
        let f: Vec<usize> = r.figures().map(|f| f.number).collect();
        assert_eq!(f, [1, 2]);
        assert_eq!(r.tables().nth(1).unwrap().file_name(), "2-t2.csv");
    }
}
