//! Bracket nesting and operator chains, bounded on the raw text before pest
//! sees it, so that no input can exhaust the stack.

use super::{MAX_CHAIN, MAX_NESTING};
use crate::diag::{Diagnostic, codes};
use crate::source::{FileId, Span};

fn too_deep(file: FileId, at: usize, label: String) -> Diagnostic {
    Diagnostic::error(
        codes::TOO_DEEP,
        Span::new(file, at, at + 1),
        "expression nested too deeply",
    )
    .label(label)
    .hint("split the expression with `let` bindings in a `fn`, or into several `param`s")
}

pub(super) fn check_nesting(file: FileId, text: &str) -> Option<Diagnostic> {
    // `^` in this statement, and the current run of prefix operators.
    let mut powers = 0usize;
    let mut prefix_run = 0usize;
    let mut depth = 0usize;
    let bytes = text.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i < bytes.len() && !(bytes[i] == b'*' && bytes.get(i + 1) == Some(&b'/')) {
                    i += 1;
                }
                i += 1;
            }
            b'"' => {
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Some(
                        Diagnostic::error(codes::TOO_DEEP, Span::new(file, i, i + 1), "brackets nested too deeply")
                            .label(format!("more than {MAX_NESTING} levels deep here"))
                            .hint("split the expression with `let` bindings in a `fn`, or into several `param`s"),
                    );
                }
            }
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        // A comment or string left open runs to the end of the text.
        if i >= bytes.len() {
            break;
        }
        match bytes[i] {
            b';' | b'{' | b'}' => powers = 0,
            b'^' => {
                powers += 1;
                if powers > MAX_CHAIN {
                    return Some(too_deep(
                        file,
                        i,
                        format!("more than {MAX_CHAIN} `^` in one statement"),
                    ));
                }
            }
            _ => {}
        }
        // A prefix run: `-` or `not` with only blanks and `(` between them.
        let is_not = bytes[i..].starts_with(b"not")
            && !bytes
                .get(i + 3)
                .is_some_and(|c| c.is_ascii_alphanumeric() || *c == b'_');
        if bytes[i] == b'-' || is_not {
            prefix_run += 1;
            if prefix_run > MAX_CHAIN {
                return Some(too_deep(
                    file,
                    i,
                    format!("more than {MAX_CHAIN} prefix operators in a row"),
                ));
            }
            if is_not {
                i += 2;
            }
        } else if !matches!(bytes[i], b' ' | b'\t' | b'\r' | b'\n' | b'(') {
            prefix_run = 0;
        }
        i += 1;
    }
    None
}
