//! The import's diagnostic codes, one kind of problem each (the `E06xx`
//! range of the language's catalogue, `hilc_lang::diag::codes`). Errors stop
//! the import; the same codes as warnings name what was left out or
//! changed, so nothing is dropped silently.

/// The file is not well-formed XML.
pub const XML: &str = "E0601";
/// The XML is not an OpenSim 4.x model document.
pub const NOT_OSIM: &str = "E0602";
/// A value the import needs is missing or is not a number.
pub const VALUE: &str = "E0603";
/// An element hilc cannot import: an error where the model would be wrong
/// without it (a joint type, a constraint), a warning where it is left out
/// (a force, a contact geometry).
pub const UNSUPPORTED: &str = "E0604";
/// A frame, body or coordinate path refers to nothing in the model.
pub const REFERENCE: &str = "E0605";
/// A name is not a hilc identifier and was changed.
pub const NAME: &str = "E0606";
/// A path wraps over a surface hilc does not wrap over yet: it takes its
/// straight path.
pub const WRAP: &str = "E0607";
/// An element left out by the selection (`--bodies`, `--muscles`,
/// `--side`) or because what is kept cannot carry it.
pub const LEFT_OUT: &str = "E0608";
