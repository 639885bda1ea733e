//! hilc-runtime
