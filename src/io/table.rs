//! Numeric columns out of a delimited text file (CSV, optionally gzip-compressed) or a Parquet
//! file. This is the one place that talks to polars; everything above it sees `Vec<f64>`.
//!
//! Header conventions of the field's logs are accepted as they are written: a header line that
//! starts with `#` (drive0708, NaveGo), commas inside parentheses that belong to a name
//! (`Q(1=fix,2=float,5=single)`) and a free-text remark after two spaces
//! (`wz_radps  (body frame …)`). A requested column matches a header name exactly, or the part
//! of the name before its first `(` (so `Q` selects `Q(1=fix,2=float,5=single)`).

use std::io::{Cursor, Read};
use std::path::Path;
use std::sync::Arc;

use polars_core::prelude::*;
use polars_io::prelude::*;

use crate::io::error::IoError;
use crate::suggest::suggest;

/// The container format of a table file.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum TableFormat {
    /// Comma-separated text, plain or gzip-compressed (detected from the bytes).
    Csv,
    /// Apache Parquet.
    Parquet,
}

impl TableFormat {
    /// The format implied by a file name: `.parquet`/`.pq` is Parquet, anything else CSV.
    pub(crate) fn from_path(path: &Path) -> Self {
        match path.extension().and_then(|e| e.to_str()) {
            Some("parquet" | "pq") => TableFormat::Parquet,
            _ => TableFormat::Csv,
        }
    }
}

/// Requested columns, in request order, as `f64`.
#[derive(Debug)]
pub(crate) struct NumericTable {
    /// One vector per requested column; all the same length.
    pub columns: Vec<Vec<f64>>,
    /// Line number (1-based) of data row 0 in the file, for located messages. `None` for
    /// Parquet, where row numbers are reported instead.
    pub first_data_line: Option<usize>,
    /// With a row filter: the 0-based data row of the file each kept row came from.
    pub kept_rows: Option<Vec<usize>>,
}

/// Keep only the rows whose text column `column` equals `value` (e.g. `axis = "Gyro.X"` in a
/// table of several axes).
#[derive(Clone, Debug, PartialEq, Eq)]
pub(crate) struct RowFilter {
    pub column: String,
    pub value: String,
}

impl NumericTable {
    /// Number of rows.
    pub(crate) fn rows(&self) -> usize {
        self.columns.first().map_or(0, Vec::len)
    }

    /// A location for data row `row` (0-based): its 1-based file line for text files, or
    /// `row + 1` for Parquet.
    pub(crate) fn line_of(&self, row: usize) -> usize {
        let row = self.kept_rows.as_ref().map_or(row, |k| k[row]);
        self.first_data_line.map_or(row + 1, |l| l + row)
    }

    /// Keep the rows where `keep` is true.
    fn retain(&mut self, keep: &[bool]) {
        for c in &mut self.columns {
            let mut k = keep.iter();
            c.retain(|_| *k.next().expect("one flag per row"));
        }
        self.kept_rows = Some((0..keep.len()).filter(|&i| keep[i]).collect());
    }
}

/// Read the named columns of `path` as `f64`.
pub(crate) fn read_numeric_columns(path: &Path, wanted: &[&str]) -> Result<NumericTable, IoError> {
    match TableFormat::from_path(path) {
        TableFormat::Csv => read_csv(path, wanted),
        TableFormat::Parquet => read_parquet(path, wanted),
    }
}

/// Read the named columns of the rows that pass `filter`; an error when none does, naming
/// the values the filter column holds.
pub(crate) fn read_filtered_columns(
    path: &Path,
    wanted: &[&str],
    filter: &RowFilter,
) -> Result<NumericTable, IoError> {
    let texts = read_text_column(path, &filter.column)?;
    let mut table = read_numeric_columns(path, wanted)?;
    let keep: Vec<bool> = texts.iter().map(|t| *t == filter.value).collect();
    if !keep.contains(&true) {
        let mut seen: Vec<&str> = texts.iter().map(String::as_str).collect();
        seen.sort_unstable();
        seen.dedup();
        let shown: Vec<&str> = seen.iter().take(12).copied().collect();
        return Err(IoError::file(
            path,
            format!(
                "no row has `{}` = `{}`; it holds: {}",
                filter.column,
                filter.value,
                shown.join(", ")
            ),
        ));
    }
    table.retain(&keep);
    Ok(table)
}

/// One column read as text (every row).
fn read_text_column(path: &Path, name: &str) -> Result<Vec<String>, IoError> {
    let fail = |e: PolarsError| IoError::file(path, format!("column `{name}`: {e}"));
    let df = match TableFormat::from_path(path) {
        TableFormat::Csv => {
            let bytes = text_bytes(path)?;
            let header_end = bytes
                .iter()
                .position(|&b| b == b'\n')
                .unwrap_or(bytes.len());
            let names = header_names(&String::from_utf8_lossy(&bytes[..header_end]));
            let i = find_column(&names, name).ok_or_else(|| missing_column(path, name, &names))?;
            let schema: Schema = (0..names.len())
                .map(|k| Field::new(format!("c{k}").into(), DataType::String))
                .collect();
            let df = CsvReadOptions::default()
                .with_has_header(false)
                .with_skip_rows(1)
                .with_schema(Some(Arc::new(schema)))
                .with_projection(Some(Arc::new(vec![i])))
                .into_reader_with_file_handle(Cursor::new(bytes.as_slice()))
                .finish()
                .map_err(fail)?;
            df.column(&format!("c{i}")).map_err(fail)?.clone()
        }
        TableFormat::Parquet => {
            let (_, column) = read_parquet_columns(path, &[name], &DataType::String)?
                .pop()
                .expect("one column per request");
            column
        }
    };
    let ca = df.str().map_err(fail)?;
    Ok(ca.iter().map(|v| v.unwrap_or("").to_owned()).collect())
}

/// The bytes of a text file, gunzipped when they start with the gzip magic number.
fn text_bytes(path: &Path) -> Result<Vec<u8>, IoError> {
    let raw = std::fs::read(path).map_err(|source| IoError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    if raw.starts_with(&[0x1f, 0x8b]) {
        let mut out = Vec::with_capacity(raw.len() * 8);
        flate2::read::MultiGzDecoder::new(raw.as_slice())
            .read_to_end(&mut out)
            .map_err(|e| IoError::file(path, format!("corrupt gzip data: {e}")))?;
        Ok(out)
    } else {
        Ok(raw)
    }
}

/// Split a header line into column names (see the module doc for the accepted forms).
pub(crate) fn header_names(line: &str) -> Vec<String> {
    let line = line.trim_end_matches(['\r', '\n']);
    let line = line.strip_prefix('#').unwrap_or(line);
    let mut names = Vec::new();
    let mut depth = 0i32;
    let mut current = String::new();
    for ch in line.chars() {
        match ch {
            '(' => depth += 1,
            ')' => depth -= 1,
            ',' if depth <= 0 => {
                names.push(std::mem::take(&mut current));
                continue;
            }
            _ => {}
        }
        current.push(ch);
    }
    names.push(current);
    names
        .into_iter()
        .map(|n| {
            let n = n.trim();
            // A remark after two spaces is not part of the name.
            n.split("  ").next().unwrap_or(n).trim().to_owned()
        })
        .collect()
}

/// Index of `wanted` among `names`: an exact match, else a unique match of the part before `(`.
fn find_column(names: &[String], wanted: &str) -> Option<usize> {
    names.iter().position(|n| n == wanted).or_else(|| {
        let stem = |n: &str| n.split('(').next().unwrap_or(n).trim().to_owned();
        let hits: Vec<usize> = (0..names.len())
            .filter(|&i| stem(&names[i]) == wanted)
            .collect();
        (hits.len() == 1).then(|| hits[0])
    })
}

/// The error for a requested column that the file does not have.
fn missing_column(path: &Path, wanted: &str, names: &[String]) -> IoError {
    let refs: Vec<&str> = names.iter().map(String::as_str).collect();
    let hint = suggest(wanted, &refs)
        .map(|s| format!(" Did you mean `{s}`?"))
        .unwrap_or_default();
    IoError::file(
        path,
        format!(
            "has no column `{wanted}`.{hint} Its columns are: {}",
            names
                .iter()
                .map(|n| format!("`{n}`"))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    )
}

fn read_csv(path: &Path, wanted: &[&str]) -> Result<NumericTable, IoError> {
    let bytes = text_bytes(path)?;
    let header_end = bytes
        .iter()
        .position(|&b| b == b'\n')
        .ok_or_else(|| IoError::file(path, "has no data rows (only a header line, or empty)"))?;
    let header = String::from_utf8_lossy(&bytes[..header_end]);
    let names = header_names(&header);
    let indices = wanted
        .iter()
        .map(|w| find_column(&names, w).ok_or_else(|| missing_column(path, w, &names)))
        .collect::<Result<Vec<_>, _>>()?;

    check_field_counts(path, &bytes[header_end + 1..], names.len())?;

    // Read every field as f64 under positional names, project onto the requested ones.
    let schema: Schema = (0..names.len())
        .map(|i| Field::new(format!("c{i}").into(), DataType::Float64))
        .collect();
    let mut sorted = indices.clone();
    sorted.sort_unstable();
    sorted.dedup();
    let df = CsvReadOptions::default()
        .with_has_header(false)
        .with_skip_rows(1)
        .with_schema(Some(Arc::new(schema)))
        .with_projection(Some(Arc::new(sorted.clone())))
        .into_reader_with_file_handle(Cursor::new(bytes.as_slice()))
        .finish();
    let df = match df {
        Ok(df) => df,
        Err(e) => {
            return Err(diagnose_csv(path, &bytes, &names, &indices)
                .unwrap_or_else(|| IoError::file(path, format!("cannot be parsed as CSV: {e}"))));
        }
    };
    let mut columns = Vec::with_capacity(indices.len());
    for (&i, w) in indices.iter().zip(wanted) {
        let series = df
            .column(&format!("c{i}"))
            .map_err(|e| IoError::file(path, format!("column `{w}`: {e}")))?;
        let ca = series
            .f64()
            .map_err(|e| IoError::file(path, format!("column `{w}`: {e}")))?;
        if ca.null_count() > 0 {
            return Err(
                diagnose_csv(path, &bytes, &names, &indices).unwrap_or_else(|| {
                    let row = ca.iter().position(|v| v.is_none()).unwrap_or(0);
                    IoError::data(
                        path,
                        row + 2,
                        Some(w),
                        "empty cell where a number is expected",
                    )
                }),
            );
        }
        columns.push(ca.into_no_null_iter().collect());
    }
    Ok(NumericTable {
        columns,
        first_data_line: Some(2),
        kept_rows: None,
    })
}

/// Every data line must have as many fields as the header (polars ignores surplus fields when
/// projecting). A byte scan for commas: fields are not quoted in IMU logs.
fn check_field_counts(path: &Path, data: &[u8], fields: usize) -> Result<(), IoError> {
    for (k, line) in data.split(|&b| b == b'\n').enumerate() {
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        if line.iter().all(u8::is_ascii_whitespace) {
            continue;
        }
        let found = line.iter().filter(|&&b| b == b',').count() + 1;
        if found != fields {
            return Err(IoError::data(
                path,
                k + 2,
                None,
                format!("has {found} fields where the header has {fields}"),
            ));
        }
    }
    Ok(())
}

/// After polars rejected a file, find the first line that is wrong and say why: a requested
/// cell that is empty or not a number. `None` when every line looks
/// right to this simple scan (the caller then passes polars' own message on).
fn diagnose_csv(path: &Path, bytes: &[u8], names: &[String], indices: &[usize]) -> Option<IoError> {
    let text = String::from_utf8_lossy(bytes);
    for (k, line) in text.lines().enumerate().skip(1) {
        let line_no = k + 1;
        if line.trim().is_empty() {
            continue;
        }
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != names.len() {
            continue;
        }
        for &i in indices {
            let cell = fields[i].trim();
            if cell.is_empty() {
                return Some(IoError::data(
                    path,
                    line_no,
                    Some(&names[i]),
                    "empty cell where a number is expected",
                ));
            }
            if cell.parse::<f64>().is_err() {
                return Some(IoError::data(
                    path,
                    line_no,
                    Some(&names[i]),
                    format!("expected a number, found `{cell}`"),
                ));
            }
        }
    }
    None
}

fn read_parquet(path: &Path, wanted: &[&str]) -> Result<NumericTable, IoError> {
    let mut columns = Vec::with_capacity(wanted.len());
    for (name, column) in read_parquet_columns(path, wanted, &DataType::Float64)? {
        let ca = column
            .f64()
            .map_err(|e| IoError::file(path, format!("column `{name}`: {e}")))?;
        if let Some(row) = ca.iter().position(|v| v.is_none()) {
            return Err(IoError::data(
                path,
                row + 1,
                Some(&name),
                "null or non-numeric value where a number is expected (row number counted from 1)",
            ));
        }
        columns.push(ca.into_no_null_iter().collect());
    }
    Ok(NumericTable {
        columns,
        first_data_line: None,
        kept_rows: None,
    })
}

/// The columns of a Parquet file that match `wanted` (see [`find_column`]; a name may be asked
/// for twice), in request order, each with its name in the file and cast to `dtype` the way
/// polars casts (non-strict: a value that does not convert becomes null). Only the requested
/// columns are decoded (the reader's projection).
fn read_parquet_columns(
    path: &Path,
    wanted: &[&str],
    dtype: &DataType,
) -> Result<Vec<(String, Column)>, IoError> {
    let fail = |e: PolarsError| IoError::file(path, format!("cannot be read as Parquet: {e}"));
    let file = std::fs::File::open(path).map_err(|source| IoError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let mut reader = ParquetReader::new(file);
    let names: Vec<String> = reader
        .schema()
        .map_err(fail)?
        .iter_names()
        .map(|n| n.to_string())
        .collect();
    let indices = wanted
        .iter()
        .map(|w| find_column(&names, w).ok_or_else(|| missing_column(path, w, &names)))
        .collect::<Result<Vec<_>, _>>()?;
    let mut projection = indices.clone();
    projection.sort_unstable();
    projection.dedup();
    let df = reader
        .with_projection(Some(projection))
        .finish()
        .map_err(fail)?;
    indices
        .iter()
        .map(|&i| {
            let name = &names[i];
            df.column(name)
                .and_then(|c| c.cast(dtype))
                .map(|c| (name.clone(), c))
                .map_err(|e| IoError::file(path, format!("column `{name}`: {e}")))
        })
        .collect()
}

/// Write `columns` (name, values) as a Parquet file — used by tests and fixture generators.
#[cfg(test)]
pub(crate) fn write_parquet(path: &Path, columns: &[(&str, &[f64])]) {
    write_parquet_frame(
        path,
        columns
            .iter()
            .map(|(n, v)| Column::new((*n).into(), v.to_vec()))
            .collect(),
    );
}

/// Write columns of any polars type (text, integers, nulls) as a Parquet file.
#[cfg(test)]
fn write_parquet_frame(path: &Path, columns: Vec<Column>) {
    let mut df = DataFrame::new_infer_height(columns).expect("frame");
    let file = std::fs::File::create(path).expect("create parquet");
    ParquetWriter::new(file)
        .finish(&mut df)
        .expect("write parquet");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_forms_of_the_field() {
        assert_eq!(
            header_names("# t_s,wx_radps,wz_radps  (body frame x-fwd,y-right,z-down; rates)\n"),
            ["t_s", "wx_radps", "wz_radps"]
        );
        assert_eq!(
            header_names("# gps_week,Q(1=fix,2=float,5=single),ns"),
            ["gps_week", "Q(1=fix,2=float,5=single)", "ns"]
        );
        let names = header_names("a,Q(1=fix,2=float),vu_mps(UP)");
        assert_eq!(find_column(&names, "Q"), Some(1));
        assert_eq!(find_column(&names, "vu_mps"), Some(2));
        assert_eq!(find_column(&names, "a"), Some(0));
    }

    fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> std::path::PathBuf {
        let p = dir.path().join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn reads_requested_columns_in_request_order() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "a.csv", "x,y,z\n1,2,3\n4,5,6\n");
        let t = read_numeric_columns(&p, &["z", "x"]).unwrap();
        assert_eq!(t.columns, vec![vec![3.0, 6.0], vec![1.0, 4.0]]);
        assert_eq!(t.line_of(1), 3);
    }

    #[test]
    fn gzip_is_detected_from_the_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv.gz");
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        std::io::Write::write_all(&mut enc, b"x,y\n1.5,2\n-3,4e-3\n").unwrap();
        std::fs::write(&p, enc.finish().unwrap()).unwrap();
        let t = read_numeric_columns(&p, &["y"]).unwrap();
        assert_eq!(t.columns, vec![vec![2.0, 4e-3]]);
    }

    #[test]
    fn bad_cells_and_ragged_lines_are_located() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "a.csv", "x,y\n1,2\n3,abc\n5,6\n");
        let e = read_numeric_columns(&p, &["x", "y"])
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(":3 (column `y`): expected a number, found `abc`"),
            "{e}"
        );
        let p = write(&dir, "b.csv", "x,y\n1,2\n3,4,5\n");
        let e = read_numeric_columns(&p, &["x"]).unwrap_err().to_string();
        assert!(e.contains(":3: has 3 fields where the header has 2"), "{e}");
        let p = write(&dir, "c.csv", "x,y\n1,2\n3\n");
        let e = read_numeric_columns(&p, &["y"]).unwrap_err().to_string();
        assert!(e.contains(":3: has 1 fields where the header has 2"), "{e}");
        let p = write(&dir, "d.csv", "x,y\n1,2\n,4\n");
        let e = read_numeric_columns(&p, &["x"]).unwrap_err().to_string();
        assert!(e.contains(":3 (column `x`): empty cell"), "{e}");
    }

    #[test]
    fn missing_column_suggests_the_nearest_name() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(&dir, "a.csv", "gyro_x_deg_per_s,accel_x_g\n1,2\n");
        let e = read_numeric_columns(&p, &["gyro_x_deg_per_sec"])
            .unwrap_err()
            .to_string();
        assert!(e.contains("Did you mean `gyro_x_deg_per_s`?"), "{e}");
    }

    #[test]
    fn a_text_column_filters_rows_and_keeps_their_lines() {
        let dir = tempfile::tempdir().unwrap();
        let p = write(
            &dir,
            "wv.csv",
            "axis,scale,v\nGyro.X,2,0.5\nGyro.Y,2,0.7\nGyro.X,4,0.3\n",
        );
        let f = |value: &str| RowFilter {
            column: "axis".into(),
            value: value.into(),
        };
        let t = read_filtered_columns(&p, &["scale", "v"], &f("Gyro.Y")).unwrap();
        assert_eq!(t.columns, vec![vec![2.0], vec![0.7]]);
        // The kept row is line 3 of the file.
        assert_eq!(t.line_of(0), 3);
        let e = read_filtered_columns(&p, &["scale"], &f("Gyro.Z")).unwrap_err();
        assert!(
            e.to_string()
                .contains("no row has `axis` = `Gyro.Z`; it holds: Gyro.X, Gyro.Y"),
            "{e}"
        );
        let t = read_filtered_columns(&p, &["v"], &f("Gyro.X")).unwrap();
        assert_eq!(t.columns, vec![vec![0.5, 0.3]]);
        assert_eq!((t.line_of(0), t.line_of(1)), (2, 4));
        // A bad number is reported at its line, whichever rows are kept.
        let bad = write(&dir, "bad.csv", "axis,v\nGyro.X,0.5\nGyro.Y,x\n");
        let e = read_filtered_columns(&bad, &["v"], &f("Gyro.X")).unwrap_err();
        assert!(e.to_string().contains("bad.csv:3"), "{e}");
    }

    #[test]
    fn parquet_round_trip_with_projection() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.parquet");
        write_parquet(&p, &[("a", &[1.0, 2.0]), ("b", &[3.0, 4.5])]);
        let t = read_numeric_columns(&p, &["b"]).unwrap();
        assert_eq!(t.columns, vec![vec![3.0, 4.5]]);
        assert!(read_numeric_columns(&p, &["c"]).is_err());
    }

    /// Parquet values come back bit for bit (subnormal, signed zero, extremes, NaN), integer
    /// columns convert exactly, a column may be asked for twice and by the stem of its name,
    /// a text column filters rows, and a null or a text cell is located by its row.
    #[test]
    fn parquet_values_casts_filters_and_bad_rows() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("t.parquet");
        let v = [0.1, -0.0, 5e-324, f64::MAX, f64::NAN, -1.0 / 3.0];
        write_parquet_frame(
            &p,
            vec![
                Column::new("axis".into(), ["X", "Y", "X", "Z", "X", "Y"]),
                Column::new("v(rad/s)".into(), v.to_vec()),
                Column::new("n".into(), [1i32, -2, 3, i32::MAX, 0, 7]),
                Column::new(
                    "gap".into(),
                    [Some(1.0), Some(2.0), None, Some(4.0), None, None],
                ),
            ],
        );
        let t = read_numeric_columns(&p, &["n", "v", "v(rad/s)"]).unwrap();
        let bits = |c: &[f64]| c.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(t.columns[0], [1.0, -2.0, 3.0, 2_147_483_647.0, 0.0, 7.0]);
        assert_eq!(bits(&t.columns[1]), bits(&v));
        assert_eq!(bits(&t.columns[2]), bits(&v));
        assert_eq!((t.first_data_line, t.line_of(5)), (None, 6));

        let f = RowFilter {
            column: "axis".into(),
            value: "X".into(),
        };
        let t = read_filtered_columns(&p, &["v"], &f).unwrap();
        assert_eq!(bits(&t.columns[0]), bits(&[v[0], v[2], v[4]]));
        // Rows 1, 3 and 5 of the file (counted from 1).
        assert_eq!((t.line_of(0), t.line_of(1), t.line_of(2)), (1, 3, 5));

        let e = read_numeric_columns(&p, &["gap"]).unwrap_err().to_string();
        assert!(e.contains("t.parquet:3 (column `gap`): null"), "{e}");
        let e = read_numeric_columns(&p, &["axis"]).unwrap_err().to_string();
        assert!(
            e.contains("t.parquet:1 (column `axis`): null or non-numeric"),
            "{e}"
        );
        let e = read_numeric_columns(&p, &["vv"]).unwrap_err().to_string();
        assert!(e.contains("has no column `vv`"), "{e}");
    }
}
