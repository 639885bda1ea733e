//! The one error type of the motion pipeline: where (1-based line and
//! column of the file, when the error has a place) and what.
//!
//! Every malformed input is reported as a [`MotionError`] value — reading,
//! mapping, smoothing and resampling never panic on data. Messages are
//! lowercase, name things in backticks and read "expected X, found Y";
//! [`MotionError::hint`] proposes a fix where one exists.

use std::fmt;

/// An error of reading or preparing a motion, with its place in the file.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionError {
    /// 1-based line of the file, when the error has one.
    pub line: Option<usize>,
    /// 1-based character column in that line, when the error is in one cell.
    pub column: Option<usize>,
    /// What went wrong.
    pub kind: MotionErrorKind,
}

/// What went wrong; [`MotionError::message`] renders it.
#[derive(Clone, Debug, PartialEq)]
pub enum MotionErrorKind {
    /// The text holds no line other than blanks and comments.
    EmptyFile,
    /// An OpenSim header ran to the end of the file (or, with
    /// `before_labels`, into the column labels) without an `endheader` line.
    MissingEndheader { before_labels: bool },
    /// A header value that must be a number (`nRows`, `nColumns`,
    /// `version`, `DataRate`) is not one.
    BadHeaderValue { key: String, value: String },
    /// `inDegrees` is neither `yes` nor `no`.
    UnknownInDegrees { value: String },
    /// No label row after the header.
    MissingLabels,
    /// The first label is not the time column.
    FirstLabelNotTime { found: String },
    /// Two columns carry the same label.
    DuplicateLabel { label: String },
    /// A data row with a different number of cells than the label row.
    RaggedRow { expected: usize, found: usize },
    /// A cell that is not a decimal number.
    NonNumeric { label: String, cell: String },
    /// A cell that parses as NaN or ±infinity.
    NotFinite { label: String, cell: String },
    /// A time not after the previous row's (`previous == found`: duplicate).
    TimeNotIncreasing { previous: f64, found: f64 },
    /// Labels but no data row.
    NoData,
    /// The header's `nRows` differs from the data rows found.
    RowCountMismatch { header: usize, found: usize },
    /// The header's `nColumns` differs from the labels found.
    ColumnCountMismatch { header: usize, found: usize },
    /// A column map names a label the file does not have.
    UnknownColumn {
        column: String,
        suggestion: Option<String>,
    },
    /// A column map's coordinate index is not below the coordinate count.
    CoordinateOutOfRange { coordinate: usize, n_coords: usize },
    /// Two column maps prescribe the same coordinate.
    CoordinateMappedTwice { coordinate: usize },
    /// A column map's scale is zero or not finite.
    BadScale { column: String, scale: f64 },
    /// Fewer rows than smoothing and differentiation need.
    TooFewSamples { needed: usize, found: usize },
    /// The smoothing cut-off is not in (0, Nyquist).
    BadCutoff { cutoff_hz: f64, nyquist_hz: f64 },
    /// The resampling step is not positive and finite.
    BadStep { step: f64 },
    /// A requested time span or cycle is empty or outside the data.
    BadSpan {
        start: f64,
        end: f64,
        data_start: f64,
        data_end: f64,
    },
    /// A cycle needs at least two points (0 % and 100 %).
    BadCyclePoints { points: usize },
    /// Hand-made samples with inconsistent lengths or times.
    BadSamples { reason: String },
}

impl MotionError {
    /// An error without a place in the file.
    pub fn new(kind: MotionErrorKind) -> Self {
        MotionError {
            line: None,
            column: None,
            kind,
        }
    }

    /// An error on a whole line.
    pub fn at_line(line: usize, kind: MotionErrorKind) -> Self {
        MotionError {
            line: Some(line),
            column: None,
            kind,
        }
    }

    /// An error in one cell of a line.
    pub fn at(line: usize, column: usize, kind: MotionErrorKind) -> Self {
        MotionError {
            line: Some(line),
            column: Some(column),
            kind,
        }
    }

    /// The lowercase message, without place or hint.
    pub fn message(&self) -> String {
        use MotionErrorKind as K;
        match &self.kind {
            K::EmptyFile => "expected a motion table, found an empty file".into(),
            K::MissingEndheader { before_labels } => format!(
                "expected `endheader` to close the header, found {}",
                if *before_labels {
                    "the column labels"
                } else {
                    "the end of the file"
                }
            ),
            K::BadHeaderValue { key, value } => {
                format!("expected a number for `{key}`, found `{value}`")
            }
            K::UnknownInDegrees { value } => {
                format!("expected `yes` or `no` for `inDegrees`, found `{value}`")
            }
            K::MissingLabels => {
                "expected a label row starting with `time`, found the end of the file".into()
            }
            K::FirstLabelNotTime { found } => {
                format!("expected `time` as the first label, found `{found}`")
            }
            K::DuplicateLabel { label } => format!("duplicate column label `{label}`"),
            K::RaggedRow { expected, found } => {
                format!("expected {expected} cells as in the label row, found {found}")
            }
            K::NonNumeric { label, cell } => {
                if cell.is_empty() {
                    format!("expected a number in column `{label}`, found an empty cell")
                } else {
                    format!("expected a number in column `{label}`, found `{cell}`")
                }
            }
            K::NotFinite { label, cell } => {
                format!("expected a finite number in column `{label}`, found `{cell}`")
            }
            K::TimeNotIncreasing { previous, found } => {
                if previous == found {
                    format!("duplicate time {found} s: times must increase strictly")
                } else {
                    format!("expected a time after {previous} s, found {found} s")
                }
            }
            K::NoData => "expected data rows after the labels, found none".into(),
            K::RowCountMismatch { header, found } => {
                format!("`nRows={header}` in the header, but found {found} data rows")
            }
            K::ColumnCountMismatch { header, found } => {
                format!("`nColumns={header}` in the header, but found {found} labels")
            }
            K::UnknownColumn { column, .. } => format!("no column `{column}` in the motion file"),
            K::CoordinateOutOfRange {
                coordinate,
                n_coords,
            } => format!(
                "coordinate index {coordinate} out of range: the model has {n_coords} coordinates"
            ),
            K::CoordinateMappedTwice { coordinate } => {
                format!("coordinate {coordinate} is mapped from two columns")
            }
            K::BadScale { column, scale } => {
                format!("expected a finite non-zero scale for column `{column}`, found {scale}")
            }
            K::TooFewSamples { needed, found } => {
                format!("expected at least {needed} samples, found {found}")
            }
            K::BadCutoff {
                cutoff_hz,
                nyquist_hz,
            } => format!(
                "expected a cut-off between 0 and the Nyquist frequency {nyquist_hz} Hz, found {cutoff_hz} Hz"
            ),
            K::BadStep { step } => format!("expected a positive step, found {step} s"),
            K::BadSpan {
                start,
                end,
                data_start,
                data_end,
            } => format!(
                "expected a span inside the data {data_start}..{data_end} s, found {start}..{end} s"
            ),
            K::BadCyclePoints { points } => {
                format!("expected at least 2 points per cycle, found {points}")
            }
            K::BadSamples { reason } => format!("inconsistent samples: {reason}"),
        }
    }

    /// A proposed fix, where one exists.
    pub fn hint(&self) -> Option<String> {
        use MotionErrorKind as K;
        match &self.kind {
            K::UnknownColumn {
                suggestion: Some(s),
                ..
            } => Some(format!("did you mean `{s}`?")),
            K::MissingEndheader { .. } => {
                Some("OpenSim files end their header with a line `endheader`".into())
            }
            K::BadCutoff { nyquist_hz, .. } => {
                Some(format!("choose a cut-off well below {nyquist_hz} Hz"))
            }
            _ => None,
        }
    }
}

impl fmt::Display for MotionError {
    /// `line 12, column 8: message` and, on its own line, `hint: …`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match (self.line, self.column) {
            (Some(l), Some(c)) => write!(f, "line {l}, column {c}: ")?,
            (Some(l), None) => write!(f, "line {l}: ")?,
            _ => {}
        }
        f.write_str(&self.message())?;
        if let Some(h) = self.hint() {
            write!(f, "\nhint: {h}")?;
        }
        Ok(())
    }
}

impl std::error::Error for MotionError {}

/// The label among `candidates` closest to `name` by edit distance, if it is
/// close enough to be a plausible typo (at most a third of the name's
/// length, and at least one edit allowed).
pub(crate) fn did_you_mean<'a>(
    name: &str,
    candidates: impl IntoIterator<Item = &'a str>,
) -> Option<String> {
    let limit = (name.chars().count() / 3).max(1);
    candidates
        .into_iter()
        .map(|c| (edit_distance(&name.to_lowercase(), &c.to_lowercase()), c))
        .filter(|&(d, _)| d <= limit)
        .min_by_key(|&(d, _)| d)
        .map(|(_, c)| c.to_string())
}

/// Levenshtein distance over characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let above = row[j + 1];
            row[j + 1] = if ca == cb {
                diagonal
            } else {
                1 + diagonal.min(above).min(row[j])
            };
            diagonal = above;
        }
    }
    row[b.len()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_by_hand() {
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "abc"), 3);
        assert_eq!(edit_distance("knee_angle_r", "knee_angle_r"), 0);
        assert_eq!(edit_distance("knee_angel_r", "knee_angle_r"), 2);
    }

    #[test]
    fn suggestion_only_when_close() {
        let labels = ["knee_angle_r", "knee_angle_l", "hip_flexion_r"];
        assert_eq!(
            did_you_mean("knee_angel_r", labels).as_deref(),
            Some("knee_angle_r")
        );
        assert_eq!(
            did_you_mean("hip_flex_r", labels).as_deref(),
            Some("hip_flexion_r")
        );
        assert_eq!(did_you_mean("pelvis_tx", labels), None);
    }
}
