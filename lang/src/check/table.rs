//! Table files: numbers in columns, converted to SI.
//!
//! Format: lines starting with `#` or `//` and blank lines are ignored;
//! fields are separated by commas, semicolons, tabs or spaces. The first
//! other line may be a header of column names; then the declared columns are
//! found by name, otherwise by position. Every row must give every declared
//! column a finite number; there must be at least two rows and the first
//! declared column (the abscissa) must increase strictly.

use crate::model::Column;
use crate::units::Dim;

pub(crate) struct TableError {
    /// 1-based line in the table file.
    pub line: Option<usize>,
    pub message: String,
    pub hint: Option<String>,
}

fn err(line: Option<usize>, message: impl Into<String>) -> TableError {
    TableError {
        line,
        message: message.into(),
        hint: None,
    }
}

fn fields(line: &str) -> Vec<&str> {
    if line.contains([',', ';', '\t']) {
        line.split([',', ';', '\t']).map(str::trim).collect()
    } else {
        line.split_whitespace().collect()
    }
}

/// `declared`: name, factor to SI and dimension of each column, abscissa first.
pub(crate) fn parse(
    text: &str,
    declared: &[(String, f64, Dim)],
) -> Result<Vec<Column>, TableError> {
    // Spreadsheets often begin a CSV file with a byte-order mark.
    let text = text.strip_prefix(crate::parse::BOM).unwrap_or(text);
    let mut rows = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#') && !l.starts_with("//"))
        .peekable();
    let mut index: Vec<usize> = (0..declared.len()).collect();
    if let Some(&(line, first)) = rows.peek() {
        let names = fields(first);
        if names.iter().any(|f| f.parse::<f64>().is_err()) {
            let names: Vec<String> = names
                .iter()
                .map(|n| n.trim_matches('"').to_string())
                .collect();
            for (k, (col, _, _)) in declared.iter().enumerate() {
                match names.iter().position(|n| n == col) {
                    Some(i) => index[k] = i,
                    None => {
                        let mut e = err(Some(line), format!("the header has no column `{col}`"));
                        let found: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
                        e.hint = Some(
                            match crate::diag::suggest(col, names.iter().map(String::as_str)) {
                                Some(s) => format!(
                                    "did you mean `{s}`? the header names {}",
                                    found.join(", ")
                                ),
                                None => format!("the header names {}", found.join(", ")),
                            },
                        );
                        return Err(e);
                    }
                }
            }
            rows.next();
        }
    }
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); declared.len()];
    let needed = index.iter().copied().max().map_or(0, |m| m + 1);
    for (line, text) in rows {
        let f = fields(text);
        if f.len() < needed {
            return Err(err(
                Some(line),
                format!("expected {needed} values, found {}", f.len()),
            ));
        }
        for (k, (name, factor, _)) in declared.iter().enumerate() {
            let raw = f.get(index[k]).copied().unwrap_or("");
            let v: f64 = raw.parse().map_err(|_| {
                err(
                    Some(line),
                    format!("expected a number for column `{name}`, found `{raw}`"),
                )
            })?;
            let v = v * factor;
            if !v.is_finite() {
                let mut e = err(
                    Some(line),
                    format!("expected a finite number for column `{name}`, found `{raw}`"),
                );
                e.hint = Some(
                    "a spline needs finite values; give the number in the column's declared unit"
                        .to_string(),
                );
                return Err(e);
            }
            values[k].push(v);
        }
        if let Some(x) = values.first()
            && let [.., a, b] = x.as_slice()
            && b <= a
        {
            let mut e = err(
                Some(line),
                format!(
                    "expected `{}` to increase, found {} after {}",
                    declared[0].0,
                    raw_num(*b / declared[0].1),
                    raw_num(*a / declared[0].1)
                ),
            );
            e.hint = Some("the first column is the abscissa of the splines; sort the rows by it and remove repeated values".to_string());
            return Err(e);
        }
    }
    let n = values.first().map_or(0, Vec::len);
    if n < 2 {
        let mut e = err(None, format!("expected at least 2 rows, found {n}"));
        e.hint = Some("a spline needs two or more points".to_string());
        return Err(e);
    }
    Ok(declared
        .iter()
        .zip(values)
        .map(|((name, _, dim), values)| Column {
            name: name.clone(),
            dim: *dim,
            values,
        })
        .collect())
}

fn raw_num(x: f64) -> String {
    let s = format!("{x:.6}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn decl() -> Vec<(String, f64, Dim)> {
        vec![
            ("flex".into(), std::f64::consts::PI / 180.0, Dim::NONE),
            ("y".into(), 1e-3, Dim::LENGTH),
        ]
    }

    #[test]
    fn header_by_name_and_si() {
        let cols = parse("# c\nq,y,flex\n0, 1, 0\n1, 2, 90\n", &decl())
            .ok()
            .unwrap();
        assert_eq!(cols[0].values.len(), 2);
        assert!((cols[0].values[1] - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
        assert!((cols[1].values[1] - 2e-3).abs() < 1e-15);
    }

    #[test]
    fn by_position_and_errors() {
        assert!(parse("0 1\n10 2\n", &decl()).is_ok());
        assert_eq!(parse("0 1\n0 2\n", &decl()).err().unwrap().line, Some(2));
        assert!(parse("0 1\n", &decl()).is_err());
        assert!(
            parse("flex,z\n0,1\n1,2\n", &decl())
                .err()
                .unwrap()
                .message
                .contains("`y`")
        );
        assert!(parse("0 1\n1\n", &decl()).is_err());
        assert!(parse("0 1\n1 x\n", &decl()).is_err());
    }
}
