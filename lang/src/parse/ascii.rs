//! Names must be ASCII: a word that is not is reported at the word, with
//! an ASCII spelling.

use crate::diag::{Diagnostic, codes};
use crate::source::{FileId, Span};

/// A diagnostic for every word in `text[lo..hi]` (outside comments and
/// strings) that would be a name but holds a character that is not ASCII
/// (`fémur`, `θ`, `5 µm`).
pub(super) fn non_ascii_names(file: FileId, text: &str, lo: usize, hi: usize) -> Vec<Diagnostic> {
    let mut out = Vec::new();
    let Some(part) = text.get(lo..hi) else {
        return out;
    };
    let word_char = |c: char| c.is_alphanumeric() || c == '_';
    let mut chars = part.char_indices().peekable();
    while let Some((i, c)) = chars.next() {
        let next = chars.peek().map(|&(_, n)| n);
        if c == '/' && next == Some('/') {
            while chars.next_if(|&(_, n)| n != '\n').is_some() {}
        } else if c == '/' && next == Some('*') {
            chars.next();
            while let Some((_, n)) = chars.next() {
                if n == '*' && chars.next_if(|&(_, m)| m == '/').is_some() {
                    break;
                }
            }
        } else if c == '"' {
            while chars.next_if(|&(_, n)| n != '"' && n != '\n').is_some() {}
            chars.next_if(|&(_, n)| n == '"');
        } else if word_char(c) {
            let mut end = i + c.len_utf8();
            while let Some((j, n)) = chars.next_if(|&(_, n)| word_char(n)) {
                end = j + n.len_utf8();
            }
            // `5µm`: the number is not part of the name.
            let word = part[i..end].trim_start_matches(|d: char| d.is_ascii_digit());
            let start = lo + end - word.len();
            if let Some(bad) = word.chars().find(|c| !c.is_ascii()) {
                out.push(
                    Diagnostic::error(
                        codes::IDENTIFIER,
                        Span::new(file, start, lo + end),
                        format!("expected an ASCII identifier, found `{word}`"),
                    )
                    .label(format!("`{bad}` is not ASCII"))
                    .hint(format!(
                        "identifiers are ASCII letters, digits and `_`; try `{}`",
                        ascii_spelling(word)
                    )),
                );
            }
        }
    }
    out
}

/// `word` spelt in ASCII letters, digits and `_`: accents dropped
/// (`fémur` → `femur`), ligatures and Greek letters written out (`æ` →
/// `ae`, `θ` → `theta`), anything else `_`.
pub fn ascii_spelling(word: &str) -> String {
    let mut out = String::new();
    for c in word.chars() {
        if c.is_ascii_alphanumeric() || c == '_' {
            out.push(c);
            continue;
        }
        let lower = c.to_lowercase().next().unwrap_or(c);
        let s = match lower {
            'à' | 'á' | 'â' | 'ã' | 'ä' | 'å' | 'ā' | 'ă' | 'ą' => "a",
            'æ' => "ae",
            'ç' | 'ć' | 'č' => "c",
            'ď' | 'đ' | 'ð' => "d",
            'è' | 'é' | 'ê' | 'ë' | 'ē' | 'ė' | 'ę' | 'ě' => "e",
            'ğ' => "g",
            'ì' | 'í' | 'î' | 'ï' | 'ī' | 'į' | 'ı' => "i",
            'ł' | 'ľ' | 'ĺ' => "l",
            'ñ' | 'ń' | 'ň' => "n",
            'ò' | 'ó' | 'ô' | 'õ' | 'ö' | 'ø' | 'ō' | 'ő' => "o",
            'œ' => "oe",
            'ř' | 'ŕ' => "r",
            'ś' | 'š' | 'ş' => "s",
            'ß' => "ss",
            'ť' | 'ţ' => "t",
            'þ' => "th",
            'ù' | 'ú' | 'û' | 'ü' | 'ū' | 'ů' | 'ű' | 'ų' => "u",
            'ý' | 'ÿ' => "y",
            'ź' | 'ż' | 'ž' => "z",
            'µ' => "u",
            'α' => "alpha",
            'β' => "beta",
            'γ' => "gamma",
            'δ' => "delta",
            'ε' => "epsilon",
            'ζ' => "zeta",
            'η' => "eta",
            'θ' => "theta",
            'ι' => "iota",
            'κ' => "kappa",
            'λ' => "lambda",
            'μ' => "mu",
            'ν' => "nu",
            'ξ' => "xi",
            'π' => "pi",
            'ρ' => "rho",
            'σ' | 'ς' => "sigma",
            'τ' => "tau",
            'υ' => "upsilon",
            'φ' => "phi",
            'χ' => "chi",
            'ψ' => "psi",
            'ω' => "omega",
            _ => "_",
        };
        if c.is_uppercase() && s != "_" {
            let mut it = s.chars();
            out.extend(it.next().map(|f| f.to_ascii_uppercase()));
            out.extend(it);
        } else {
            out.push_str(s);
        }
    }
    if out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out
}
