//! Located diagnostics for what cannot be imported.
