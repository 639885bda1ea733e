//! `docs/tutorial.md` followed as a reader would: its files written, its
//! commands run (`tutorial_steps`), each with the exit status the text
//! promises; the step against `hilc rig serve` is in the slow tier
//! (`tutorial_rig.rs`).

use crate::tutorial_steps::{follow, scratch};

#[test]
fn tutorial_commands_run_as_written() {
    let dir = scratch("fast");
    let ran = follow(&dir, |slow| !slow, str::to_string);
    assert!(ran >= 8, "ran {ran} command blocks of the tutorial");
    // What the commands left behind: the recordings and their exports.
    for file in [
        "drop.mcap",
        "heavy.mcap",
        "lift.mcap",
        "sim.mcap",
        "lift/outputs.csv",
    ] {
        assert!(dir.join(file).is_file(), "the tutorial made no `{file}`");
    }
    assert!(
        !dir.join("wrong.mcap").exists(),
        "a refused `--set` recorded nothing"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
