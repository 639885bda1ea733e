//! `hilc run --rig udp://HOST:PORT` beyond loopback needs a key: without
//! one the run is refused before any packet is sent, as `hilc rig serve`
//! refuses to listen there without one.

use crate::support::hilc;
use std::path::Path;

#[test]
fn a_remote_rig_without_a_key_is_refused_before_the_run() {
    let model = Path::new(env!("CARGO_MANIFEST_DIR")).join("../models/thr_lever_out.hil");
    // TEST-NET addresses: nothing listens there, so an attempt to connect
    // would fail for another reason, after waiting for an answer.
    for rig in ["udp://192.0.2.10:5005", "udp://[2001:db8::1]:5005"] {
        let out = hilc(&[
            "run",
            model.to_str().expect("a UTF-8 path"),
            "--rig",
            rig,
            "--no-record",
        ]);
        let err = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(2), "{rig}: {err}");
        assert!(
            err.contains("beyond loopback every packet must be authenticated")
                && err.contains("no key is given")
                && err.contains("--key FILE"),
            "{rig}: {err}"
        );
    }
}
