//! The tutorial's step against `hilc rig serve` (`docs/tutorial.md`, a
//! `sh tested slow` block): a real-time run across UDP. The port the text
//! shows is replaced by a free one, so that runs of the tests in parallel
//! do not meet.

use crate::tutorial_steps::{follow, scratch};

#[test]
fn tutorial_rig_step_runs_against_hilc_rig_serve() {
    let port = std::net::UdpSocket::bind("127.0.0.1:0")
        .and_then(|s| s.local_addr())
        .expect("a free port")
        .port();
    let dir = scratch("slow");
    let ran = follow(
        &dir,
        |slow| slow,
        |script| script.replace("127.0.0.1:5005", &format!("127.0.0.1:{port}")),
    );
    assert!(
        ran >= 1,
        "the tutorial has no step against `hilc rig serve`"
    );
    assert!(
        dir.join("hil.mcap").is_file(),
        "the run against the rig recorded nothing"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
