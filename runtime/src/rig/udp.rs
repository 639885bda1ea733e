//! A remote rig over the UDP protocol ([`super::protocol`]).
