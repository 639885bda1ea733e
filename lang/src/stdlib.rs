//! The standard library, embedded so that `import "stdlib/…"` works from any
//! directory and without I/O.
//!
//! An import is resolved relative to the importing file first; only when the
//! loader cannot find it there is it looked up here (with or without the
//! leading `stdlib/`). Files embedded here import each other by name.

/// The embedded files, by name (without the `stdlib/` prefix).
pub const FILES: &[(&str, &str)] = &[
    ("ligaments.hil", include_str!("../../stdlib/ligaments.hil")),
    ("implant.hil", include_str!("../../stdlib/implant.hil")),
];

/// The text of an embedded file, given as `name.hil` or `stdlib/name.hil`.
pub fn get(path: &str) -> Option<&'static str> {
    let name = path.strip_prefix("./").unwrap_or(path);
    let name = name.strip_prefix("stdlib/").unwrap_or(name);
    FILES
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, text)| *text)
}

#[cfg(test)]
mod tests {
    #[test]
    fn lookup_with_and_without_prefix() {
        assert!(super::get("stdlib/ligaments.hil").is_some());
        assert!(super::get("implant.hil").is_some());
        assert!(super::get("nothing.hil").is_none());
    }
}
