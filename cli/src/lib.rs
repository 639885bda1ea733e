//! hilc CLI library
