//! The binary UDP protocol of `docs/protocol.md`: packet encoding and decoding.
