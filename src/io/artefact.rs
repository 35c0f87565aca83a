//! Artefact tables as CSV text: a header and rows of already-formatted cells. Numbers are
//! written with Rust's shortest round-trip formatting, so other tools read back the exact f64.

/// A CSV table under construction.
#[derive(Clone, Debug, Default)]
pub struct CsvTable {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl CsvTable {
    /// An empty table with these column names.
    pub fn new(header: &[&str]) -> Self {
        Self::from_columns(header.iter().map(|h| (*h).to_owned()).collect())
    }

    /// An empty table with column names built at run time (e.g. one per filter variant).
    pub fn from_columns(header: Vec<String>) -> Self {
        debug_assert!(header.iter().all(|c| !c.contains([',', '\n'])));
        CsvTable {
            header,
            rows: Vec::new(),
        }
    }

    /// Append a row; it must have one cell per column.
    pub fn push(&mut self, row: Vec<String>) {
        assert_eq!(row.len(), self.header.len(), "CSV row width");
        self.rows.push(row);
    }

    /// The CSV text (no quoting: cells never contain commas or newlines).
    pub fn to_text(&self) -> String {
        let mut out = self.header.join(",");
        out.push('\n');
        for r in &self.rows {
            debug_assert!(r.iter().all(|c| !c.contains([',', '\n'])));
            out.push_str(&r.join(","));
            out.push('\n');
        }
        out
    }
}

/// A number cell: shortest round-trip text, empty for NaN (absent).
pub fn num(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else {
        format!("{x}")
    }
}

/// An optional number cell.
pub fn opt(x: Option<f64>) -> String {
    x.map_or_else(String::new, num)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_text() {
        let mut t = CsvTable::new(&["a", "b"]);
        t.push(vec![num(0.1 + 0.2), opt(None)]);
        assert_eq!(t.to_text(), "a,b\n0.30000000000000004,\n");
        assert_eq!(num(0.30000000000000004).parse::<f64>().unwrap(), 0.1 + 0.2);
    }
}
