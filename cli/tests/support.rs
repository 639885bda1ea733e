//! What the test modules of the `hilc` binary share.

use std::path::PathBuf;
use std::process::{Command, Output};

/// Runs `hilc` with `args` in [`scratch_cwd`].
pub fn hilc(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hilc"))
        .args(args)
        .current_dir(scratch_cwd())
        .output()
        .expect("the hilc binary runs")
}

/// The working directory of the commands, where a run without `--out`
/// records.
pub fn scratch_cwd() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilc-cwd-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("scratch dir");
    dir
}
