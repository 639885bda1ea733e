//! OpenSim names as hilc identifiers: kept as they are wherever they are
//! already identifiers (so `.mot` columns map by name), otherwise changed
//! as little as possible and made unique.

use std::collections::HashSet;

/// Statement words that end an expression: the language allows them as
/// names, but a name spelt like one reads badly in `rotate z free q` or
/// `path … when`, so the import avoids them too. Everything the language
/// itself refuses is `hilc_lang::check::is_reserved_name`.
const STATEMENT_WORDS: &[&str] = &[
    "when", "orient", "normal", "for", "free", "measured", "driven", "fixed", "by", "plane",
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
    if hilc_lang::check::is_reserved_name(&s) || STATEMENT_WORDS.contains(&s.as_str()) {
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
