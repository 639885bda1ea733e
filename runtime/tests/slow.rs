//! The slow tier of this crate's integration tests (the UDP protocol in real time against the wall clock): one
//! binary, built and run with `--features slow-tests` (the README's test
//! command passes `--all-features`); `cargo test --workspace` leaves it out.

mod protocol_udp;
