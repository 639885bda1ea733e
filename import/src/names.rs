//! OpenSim names as hilc identifiers: kept as they are wherever they are
//! already identifiers (so `.mot` columns map by name), otherwise changed
//! as little as possible and made unique.

use std::collections::HashSet;

/// Words a hilc name may not be: keywords, the statement words that end an
/// expression, the time, π, the ground and the builtin functions.
const RESERVED: &[&str] = &[
    "model",
    "body",
    "joint",
    "param",
    "fn",
    "import",
    "let",
    "if",
    "else",
    "and",
    "or",
    "not",
    "in",
    "on",
    "true",
    "false",
    "when",
    "orient",
    "normal",
    "for",
    "free",
    "measured",
    "driven",
    "fixed",
    "by",
    "plane",
    "t",
    "pi",
    "ground",
    "sin",
    "cos",
    "tan",
    "asin",
    "acos",
    "atan",
    "atan2",
    "sqrt",
    "exp",
    "log",
    "abs",
    "min",
    "max",
    "dot",
    "cross",
    "norm",
    "unit",
    "rotx",
    "roty",
    "rotz",
    "axis_angle",
    "transpose",
    "diag",
    "spline",
    "reaction",
    "reaction_moment",
    "position",
    "force",
    "length",
    "activation",
];

/// `raw` with every character that cannot be in an identifier made `_`, a
/// leading `_` before a digit, and a trailing `_` after a reserved word.
pub fn identifier(raw: &str) -> String {
    let mut s: String = raw
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if s.is_empty() || s.starts_with(|c: char| c.is_ascii_digit()) {
        s.insert(0, '_');
    }
    if RESERVED.contains(&s.as_str()) {
        s.push('_');
    }
    s
}

/// The names given so far in one scope.
#[derive(Default, Debug)]
pub struct Names {
    taken: HashSet<String>,
}

impl Names {
    /// A unique identifier for `raw`: [`identifier`] of it, with `_2`, `_3`,
    /// … appended while taken.
    pub fn claim(&mut self, raw: &str) -> String {
        let base = identifier(raw);
        let mut name = base.clone();
        let mut n = 2;
        while self.taken.contains(&name) {
            name = format!("{base}_{n}");
            n += 1;
        }
        self.taken.insert(name.clone());
        name
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identifiers_stay_or_change_minimally() {
        assert_eq!(identifier("knee_angle_r"), "knee_angle_r");
        assert_eq!(identifier("R.ASIS"), "R_ASIS");
        assert_eq!(identifier("rect_fem_r-P3"), "rect_fem_r_P3");
        assert_eq!(identifier("2nd"), "_2nd");
        assert_eq!(identifier("t"), "t_");
        let mut n = Names::default();
        assert_eq!(n.claim("a-b"), "a_b");
        assert_eq!(n.claim("a.b"), "a_b_2");
    }
}
