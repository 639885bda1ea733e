//! The integration tests of hilc-import, one binary.
