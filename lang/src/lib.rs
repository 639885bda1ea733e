//! hilc-lang
