//! Motion tables from text: OpenSim `.mot`/`.sto` (both header styles) and
//! CSV, parsed into a [`Table`] of strictly increasing times and finite
//! values.
//!
//! Accepted forms:
//! - **OpenSim, old style** — a name line, `version=1`, `nRows=`,
//!   `nColumns=`, `inDegrees=yes|no`, free text lines, `endheader`, then a
//!   label row starting with `time` and data rows, cells separated by tabs
//!   or spaces.
//! - **OpenSim 4** — `key=value` lines (`DataRate=`, `DataType=`,
//!   `version=3`, `OpenSimVersion=`, `inDegrees=`, …) up to `endheader`;
//!   then as above.
//! - **CSV** — optional `#` comment lines, a header row whose first label is
//!   the time (`time`, `t`, or either with a unit such as `t [s]`, so the
//!   recorder's CSV export reads back), then comma-separated rows.
//!
//! Guarantees: parsing never panics; the first malformed input is returned
//! as a [`MotionError`] with its 1-based line and, for a cell, its 1-based
//! character column. A table that parses has at least one data row, as
//! many cells in every row as labels, finite values, strictly increasing
//! times, distinct labels, and `nRows`/`nColumns` (when the header has
//! them) equal to what was found. No unit conversion happens here:
//! [`Table::in_degrees`] tells the caller how angles are given.

use super::error::{MotionError, MotionErrorKind as K};

/// How the text of a table is laid out.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub enum TableFormat {
    /// OpenSim `.mot`/`.sto`: a header up to `endheader`, whitespace cells.
    OpenSim,
    /// Comma-separated values with a header row.
    Csv,
}

impl TableFormat {
    /// The format a file name's extension implies: `.mot`/`.sto` →
    /// OpenSim, `.csv` → CSV (case-insensitive); otherwise none.
    pub fn from_extension(path: &str) -> Option<TableFormat> {
        let ext = path.rsplit_once('.')?.1.to_ascii_lowercase();
        match ext.as_str() {
            "mot" | "sto" => Some(TableFormat::OpenSim),
            "csv" => Some(TableFormat::Csv),
            _ => None,
        }
    }

    /// The format the text looks like: OpenSim if any line is `endheader`
    /// or the first meaningful line is a `key=value` pair or has no comma;
    /// CSV otherwise.
    pub fn detect(text: &str) -> TableFormat {
        if text.lines().any(|l| l.trim() == "endheader") {
            return TableFormat::OpenSim;
        }
        let first = text
            .lines()
            .map(str::trim)
            .find(|l| !l.is_empty() && !l.starts_with('#'));
        match first {
            Some(l) if l.contains(',') && !l.contains('=') => TableFormat::Csv,
            _ => TableFormat::OpenSim,
        }
    }
}

/// A parsed motion table: labels, times and one column of values per
/// label after `time`. Invariants as in the module header.
#[derive(Clone, Debug, PartialEq)]
pub struct Table {
    format: TableFormat,
    name: Option<String>,
    header: Vec<(String, String)>,
    in_degrees: Option<bool>,
    labels: Vec<String>,
    label_line: usize,
    times: Vec<f64>,
    /// Column-major: data column `j` (label `j + 1`) is
    /// `values[j * n_rows .. (j + 1) * n_rows]`.
    values: Vec<f64>,
}

impl Table {
    /// Parses `text` in the format [`TableFormat::detect`] finds.
    pub fn parse(text: &str) -> Result<Table, MotionError> {
        Table::parse_as(text, TableFormat::detect(text))
    }

    /// Parses `text` as `format`.
    pub fn parse_as(text: &str, format: TableFormat) -> Result<Table, MotionError> {
        let lines: Vec<&str> = text.lines().collect();
        if lines.iter().all(|l| {
            let l = l.trim();
            l.is_empty() || (format == TableFormat::Csv && l.starts_with('#'))
        }) {
            return Err(MotionError::at_line(lines.len().max(1), K::EmptyFile));
        }
        let mut table = Table {
            format,
            name: None,
            header: Vec::new(),
            in_degrees: None,
            labels: Vec::new(),
            label_line: 0,
            times: Vec::new(),
            values: Vec::new(),
        };
        let mut header_rows: Option<(usize, usize)> = None;
        let mut header_columns: Option<(usize, usize)> = None;
        let body_start = match format {
            TableFormat::OpenSim => {
                let header = parse_opensim_header(&lines)?;
                table.name = header.name;
                table.header = header.pairs;
                table.in_degrees = header.in_degrees;
                header_rows = header.n_rows;
                header_columns = header.n_columns;
                header.end
            }
            TableFormat::Csv => 0,
        };
        parse_body(&mut table, &lines, body_start)?;
        if let Some((line, n)) = header_columns
            && n != table.labels.len()
        {
            return Err(MotionError::at_line(
                line,
                K::ColumnCountMismatch {
                    header: n,
                    found: table.labels.len(),
                },
            ));
        }
        if let Some((line, n)) = header_rows
            && n != table.times.len()
        {
            return Err(MotionError::at_line(
                line,
                K::RowCountMismatch {
                    header: n,
                    found: table.times.len(),
                },
            ));
        }
        Ok(table)
    }

    /// The layout the table was read from.
    pub fn format(&self) -> TableFormat {
        self.format
    }

    /// The free-text name line of an old-style OpenSim header
    /// (`Coordinates`, `Inverse Dynamics`), if there was one.
    pub fn name(&self) -> Option<&str> {
        self.name.as_deref()
    }

    /// The value of header key `key` (compared case-insensitively).
    pub fn header_value(&self, key: &str) -> Option<&str> {
        self.header
            .iter()
            .find(|(k, _)| k.eq_ignore_ascii_case(key))
            .map(|(_, v)| v.as_str())
    }

    /// `inDegrees`: `Some(true)` for `yes` (angles in degrees), `Some(false)`
    /// for `no` (radians), `None` when the header does not say (and for CSV).
    pub fn in_degrees(&self) -> Option<bool> {
        self.in_degrees
    }

    /// The header's `version`, if it has one (1 for old-style files, 3 for
    /// OpenSim 4 `.sto`).
    pub fn version(&self) -> Option<u32> {
        self.header_value("version").and_then(|v| v.parse().ok())
    }

    /// The header's `DataRate`, Hz, if it has one.
    pub fn data_rate(&self) -> Option<f64> {
        self.header_value("DataRate").and_then(|v| v.parse().ok())
    }

    /// All labels, the time column's first (as OpenSim's `nColumns` counts).
    pub fn labels(&self) -> &[String] {
        &self.labels
    }

    /// The labels of the data columns (all but the time column's).
    pub fn data_labels(&self) -> &[String] {
        &self.labels[1..]
    }

    /// The 1-based line of the label row.
    pub fn label_line(&self) -> usize {
        self.label_line
    }

    /// Number of data rows.
    pub fn n_rows(&self) -> usize {
        self.times.len()
    }

    /// Number of columns, time included (OpenSim's `nColumns`).
    pub fn n_columns(&self) -> usize {
        self.labels.len()
    }

    /// The time column, s, strictly increasing.
    pub fn times(&self) -> &[f64] {
        &self.times
    }

    /// The index among [`Table::data_labels`] of the column labelled
    /// `label` (exact match).
    pub fn column_index(&self, label: &str) -> Option<usize> {
        self.data_labels().iter().position(|l| l == label)
    }

    /// Data column `index` (among [`Table::data_labels`]), one value per
    /// row, in the file's units.
    pub fn column_at(&self, index: usize) -> &[f64] {
        let n = self.n_rows();
        &self.values[index * n..(index + 1) * n]
    }

    /// The data column labelled `label`, in the file's units.
    pub fn column(&self, label: &str) -> Option<&[f64]> {
        self.column_index(label).map(|j| self.column_at(j))
    }
}

/// What the OpenSim header said, and where the body starts (0-based line).
struct OpenSimHeader {
    name: Option<String>,
    pairs: Vec<(String, String)>,
    in_degrees: Option<bool>,
    /// (1-based line, value) of `nRows` and `nColumns`.
    n_rows: Option<(usize, usize)>,
    n_columns: Option<(usize, usize)>,
    end: usize,
}

fn parse_opensim_header(lines: &[&str]) -> Result<OpenSimHeader, MotionError> {
    let mut h = OpenSimHeader {
        name: None,
        pairs: Vec::new(),
        in_degrees: None,
        n_rows: None,
        n_columns: None,
        end: 0,
    };
    for (i, raw) in lines.iter().enumerate() {
        let line = i + 1;
        let text = raw.trim();
        if text.is_empty() {
            continue;
        }
        if text == "endheader" {
            h.end = i + 1;
            return Ok(h);
        }
        let Some((key, value)) = text.split_once('=') else {
            // A label row before any `endheader`: the header was never closed.
            let mut cells = raw.split_whitespace();
            if cells.next() == Some("time") && cells.next().is_some() {
                return Err(MotionError::at_line(
                    line,
                    K::MissingEndheader {
                        before_labels: true,
                    },
                ));
            }
            if h.name.is_none() && h.pairs.is_empty() {
                h.name = Some(text.to_string());
            }
            continue;
        };
        let (key, value) = (key.trim(), value.trim());
        // `text` is `raw` trimmed, so `raw` has the `=` too.
        let after = raw.find('=').map_or(raw.len(), |p| p + 1);
        let lead = raw[after..].len() - raw[after..].trim_start().len();
        let value_column = column_of(raw, after + lead);
        let bad = || {
            MotionError::at(
                line,
                value_column,
                K::BadHeaderValue {
                    key: key.to_string(),
                    value: value.to_string(),
                },
            )
        };
        match key.to_ascii_lowercase().as_str() {
            "nrows" => h.n_rows = Some((line, value.parse().map_err(|_| bad())?)),
            "ncolumns" => h.n_columns = Some((line, value.parse().map_err(|_| bad())?)),
            "version" => {
                value.parse::<u32>().map_err(|_| bad())?;
            }
            "datarate" => {
                let rate: f64 = value.parse().map_err(|_| bad())?;
                if !(rate.is_finite() && rate > 0.0) {
                    return Err(bad());
                }
            }
            "indegrees" => {
                h.in_degrees = Some(match value.to_ascii_lowercase().as_str() {
                    "yes" => true,
                    "no" => false,
                    _ => {
                        return Err(MotionError::at(
                            line,
                            value_column,
                            K::UnknownInDegrees {
                                value: value.to_string(),
                            },
                        ));
                    }
                })
            }
            _ => {}
        }
        h.pairs.push((key.to_string(), value.to_string()));
    }
    Err(MotionError::at_line(
        lines.len().max(1),
        K::MissingEndheader {
            before_labels: false,
        },
    ))
}

/// Reads the label row and the data rows from 0-based line `start` on.
fn parse_body(table: &mut Table, lines: &[&str], start: usize) -> Result<(), MotionError> {
    let csv = table.format == TableFormat::Csv;
    let skip = |l: &str| {
        let t = l.trim();
        t.is_empty() || (csv && t.starts_with('#'))
    };
    let mut rows = lines
        .iter()
        .enumerate()
        .skip(start)
        .filter(|(_, l)| !skip(l));
    let Some((label_index, label_raw)) = rows.next() else {
        return Err(MotionError::at_line(lines.len().max(1), K::MissingLabels));
    };
    let label_line = label_index + 1;
    let mut cells: Vec<(usize, &str)> = Vec::new();
    split_cells(label_raw, csv, &mut cells);
    for &(at, label) in &cells {
        let label = unquote(label);
        if table.labels.iter().any(|l| l == label) {
            return Err(MotionError::at(
                label_line,
                column_of(label_raw, at),
                K::DuplicateLabel {
                    label: label.to_string(),
                },
            ));
        }
        table.labels.push(label.to_string());
    }
    let first = table.labels.first().map(String::as_str).unwrap_or("");
    if !is_time_label(first, csv) {
        return Err(MotionError::at(
            label_line,
            cells.first().map_or(1, |&(at, _)| column_of(label_raw, at)),
            K::FirstLabelNotTime {
                found: first.to_string(),
            },
        ));
    }
    table.label_line = label_line;

    let n_columns = table.labels.len();
    // Row-major while reading; transposed once at the end.
    let mut row_major: Vec<f64> = Vec::new();
    for (index, raw) in rows {
        let line = index + 1;
        split_cells(raw, csv, &mut cells);
        // A trailing comma is not an extra empty column.
        if csv && cells.len() == n_columns + 1 && cells.last().is_some_and(|&(_, c)| c.is_empty()) {
            cells.pop();
        }
        if cells.len() != n_columns {
            return Err(MotionError::at_line(
                line,
                K::RaggedRow {
                    expected: n_columns,
                    found: cells.len(),
                },
            ));
        }
        for (j, &(at, cell)) in cells.iter().enumerate() {
            let label = &table.labels[j];
            let value: f64 = cell.parse().map_err(|_| {
                MotionError::at(
                    line,
                    column_of(raw, at),
                    K::NonNumeric {
                        label: label.clone(),
                        cell: cell.to_string(),
                    },
                )
            })?;
            if !value.is_finite() {
                return Err(MotionError::at(
                    line,
                    column_of(raw, at),
                    K::NotFinite {
                        label: label.clone(),
                        cell: cell.to_string(),
                    },
                ));
            }
            if j == 0 {
                if let Some(&previous) = table.times.last()
                    && value <= previous
                {
                    return Err(MotionError::at(
                        line,
                        column_of(raw, at),
                        K::TimeNotIncreasing {
                            previous,
                            found: value,
                        },
                    ));
                }
                table.times.push(value);
            } else {
                row_major.push(value);
            }
        }
    }
    let n_rows = table.times.len();
    if n_rows == 0 {
        return Err(MotionError::at_line(label_line, K::NoData));
    }
    let n_data = n_columns - 1;
    table.values = vec![0.0; n_data * n_rows];
    for i in 0..n_rows {
        for j in 0..n_data {
            table.values[j * n_rows + i] = row_major[i * n_data + j];
        }
    }
    Ok(())
}

/// Whether `label` names the time column: `time` for OpenSim; for CSV also
/// `t`, either followed by a bracketed unit (`t [s]`).
fn is_time_label(label: &str, csv: bool) -> bool {
    if !csv {
        return label == "time";
    }
    let base = label.split('[').next().unwrap_or("").trim();
    base.eq_ignore_ascii_case("time") || base == "t"
}

/// A label without surrounding double quotes.
fn unquote(s: &str) -> &str {
    s.strip_prefix('"')
        .and_then(|s| s.strip_suffix('"'))
        .unwrap_or(s)
}

/// Splits `line` into (byte offset, cell) pairs: at commas (cells trimmed)
/// for CSV, at runs of whitespace otherwise.
fn split_cells<'a>(line: &'a str, csv: bool, out: &mut Vec<(usize, &'a str)>) {
    out.clear();
    let line = line.trim_end_matches(['\r', '\n']);
    if csv {
        let mut offset = 0;
        for part in line.split(',') {
            let lead = part.len() - part.trim_start().len();
            out.push((offset + lead, part.trim()));
            offset += part.len() + 1;
        }
    } else {
        let mut start = None;
        for (i, ch) in line.char_indices() {
            match (ch.is_whitespace(), start) {
                (true, Some(s)) => {
                    out.push((s, &line[s..i]));
                    start = None;
                }
                (false, None) => start = Some(i),
                _ => {}
            }
        }
        if let Some(s) = start {
            out.push((s, &line[s..]));
        }
    }
}

/// The 1-based character column of byte offset `at` in `line`.
fn column_of(line: &str, at: usize) -> usize {
    line.get(..at).map_or(at, |p| p.chars().count()) + 1
}
