//! Random token-level mutations of `.hil` text, for the tests that the
//! front end and the `hilc` binary never crash on broken input
//! (`lang/tests/mutations.rs`, `cli/tests/mutations.rs`).
//!
//! Half the mutants get one or two numbers scaled: they mostly stay valid
//! models, so that checking, compiling and evaluating see unusual values
//! and not only broken text. The other half get one to three structural
//! edits: a token deleted, doubled, swapped, replaced by a number, a unit,
//! an identifier of the text, a keyword or punctuation, or the unit after
//! a number dropped. A mutant is fixed by the text and the generator's
//! state, so a failure is reproducible from its case number.

use crate::rng::Rng;

const FACTORS: &[f64] = &[2.0, 0.5, 10.0, 0.1, -1.0, 0.0, 1e6, 1e-6];
const NUMBERS: &[&str] = &[
    "0", "-1", "-0", "0.0", "0.5", "2", "3.5", "64", "127", "1e-9", "1e-320", "1e308", "1e400",
    "nan",
];
const UNITS: &[&str] = &[
    "m", "mm", "kg", "s", "ms", "N", "Nm", "deg", "rad", "Hz", "MPa", "kgs", "N*s/m", "m/s^2",
    "cm^2", "m^127", "degs",
];
const WORDS: &[&str] = &[
    "ground", "t", "pi", "free", "measured", "driven", "fixed", "by", "x", "model", "body",
    "joint", "param", "weld", "planar", "spline", "reaction", "if", "true",
];
const PUNCT: &[&str] = &[
    "", "[", "]", "(", ")", ";", "{", "}", ",", "^", "*", "-", "/", "->",
];

/// Splits text into tokens — words and numbers, single punctuation
/// characters, and whitespace and `//` comments as tokens of their own —
/// so that joining them gives the text back.
pub fn tokens(text: &str) -> Vec<String> {
    let chars: Vec<char> = text.chars().collect();
    let word = |c: char, next: Option<&char>| {
        c.is_alphanumeric() || c == '_' || c == '.' && next.is_some_and(|d| d.is_ascii_digit())
    };
    let mut out = Vec::new();
    let mut i = 0;
    while i < chars.len() {
        let start = i;
        if chars[i].is_whitespace() {
            while i < chars.len() && chars[i].is_whitespace() {
                i += 1;
            }
        } else if chars[i] == '/' && chars.get(i + 1) == Some(&'/') {
            while i < chars.len() && chars[i] != '\n' {
                i += 1;
            }
        } else if word(chars[i], chars.get(i + 1)) {
            while i < chars.len() && word(chars[i], chars.get(i + 1)) {
                i += 1;
            }
        } else {
            i += 1;
        }
        out.push(chars[start..i].iter().collect());
    }
    out
}

/// The indices of the tokens that are neither whitespace nor comments.
fn significant(toks: &[String]) -> Vec<usize> {
    toks.iter()
        .enumerate()
        .filter(|(_, t)| !t.trim().is_empty() && !t.starts_with("//"))
        .map(|(i, _)| i)
        .collect()
}

/// One mutant of `text` (see the module docs).
pub fn mutate(text: &str, rng: &mut Rng) -> String {
    let mut toks = tokens(text);
    let numbers: Vec<usize> = significant(&toks)
        .into_iter()
        .filter(|&i| toks[i].parse::<f64>().is_ok())
        .collect();
    if !numbers.is_empty() && rng.chance(0.5) {
        for _ in 0..rng.range(1, 2) {
            let i = *rng.choose(&numbers);
            let v: f64 = toks[i].parse().unwrap_or(1.0);
            toks[i] = format!("{}", v * rng.choose(FACTORS));
        }
        return toks.concat();
    }
    for _ in 0..rng.range(1, 3) {
        let sig = significant(&toks);
        if sig.is_empty() {
            break;
        }
        let k = rng.below(sig.len());
        let i = sig[k];
        let idents: Vec<String> = sig
            .iter()
            .map(|&j| toks[j].clone())
            .filter(|t| t.starts_with(|c: char| c.is_alphabetic() || c == '_'))
            .collect();
        match rng.below(9) {
            0 => toks[i].clear(),
            1 => {
                let t = toks[i].clone();
                toks[i].push(' ');
                toks[i].push_str(&t);
            }
            2 => toks.swap(i, *rng.choose(&sig)),
            3 => toks[i] = rng.choose(NUMBERS).to_string(),
            4 => toks[i] = rng.choose(UNITS).to_string(),
            5 if !idents.is_empty() => toks[i] = rng.choose(&idents).clone(),
            6 => toks[i] = rng.choose(WORDS).to_string(),
            7 => toks[i] = rng.choose(PUNCT).to_string(),
            _ => {
                // After a number, drop what follows it (often its unit).
                if toks[i].starts_with(|c: char| c.is_ascii_digit()) {
                    if let Some(&j) = sig.get(k + 1) {
                        toks[j].clear();
                    }
                } else {
                    toks[i].push_str("_x");
                }
            }
        }
    }
    toks.concat()
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "model m { // a comment\n  body b { mass 1.5 kg; com [0, 0.2, 0] m; }\n}\n";

    #[test]
    fn tokens_join_to_the_text() {
        let toks = tokens(TEXT);
        assert_eq!(toks.concat(), TEXT);
        assert!(toks.contains(&"1.5".to_string()));
        assert!(toks.contains(&"// a comment".to_string()));
        assert!(toks.contains(&"[".to_string()));
    }

    #[test]
    fn mutants_differ_and_repeat_for_a_seed() {
        let run = |seed| {
            let mut rng = Rng::new(seed);
            (0..200).map(|_| mutate(TEXT, &mut rng)).collect::<Vec<_>>()
        };
        let a = run(3);
        assert_eq!(a, run(3));
        assert_ne!(a, run(4));
        let changed = a.iter().filter(|m| m.as_str() != TEXT).count();
        assert!(
            changed > 150,
            "{changed} of 200 mutants differ from the text"
        );
        // Empty or blank text has nothing to mutate and comes back as it is.
        let mut rng = Rng::new(0);
        assert_eq!(mutate("", &mut rng), "");
        assert_eq!(
            mutate(" // only a comment\n", &mut rng),
            " // only a comment\n"
        );
    }
}
