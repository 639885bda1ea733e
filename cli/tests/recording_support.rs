//! What the recording tests of both tiers share: the shipped models, a
//! scratch directory per test, a prepared scenario and a recorded run.

use hilc_driver::{Job, Prepared, prepare};
use hilc_runtime::forward::{ForwardRun, run_forward};
use hilc_runtime::record::{self, RecorderConfig, Recording, TopicData};
use hilc_runtime::run::{Progress, RunSummary};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

pub fn model(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../models")
        .join(name)
}

pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("hilc-recording-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

pub fn prepared(file: &Path, scenario: &str) -> Prepared {
    prepare(file, Some(scenario), &[]).unwrap_or_else(|f| panic!("{}", f.message))
}

pub fn forward_run(p: &Prepared) -> ForwardRun {
    match &p.job {
        Job::Forward(run) => run.clone(),
        Job::Inverse(_) => panic!("{}: expected a forward scenario", p.scenario),
    }
}

/// Records `run` of `p` through `run_forward` into `path` with `cfg`.
pub fn record_run(
    p: &Prepared,
    run: &ForwardRun,
    path: &Path,
    cfg: RecorderConfig,
) -> (RunSummary, record::RecordStats) {
    // The recorder only ever creates a file.
    let _ = std::fs::remove_file(path);
    let (recorder, mut sink) =
        record::start(path, p.topics(None), p.metadata.clone(), cfg).expect("recorder");
    let summary = run_forward(
        &p.compiled,
        run,
        Some(&mut sink),
        &AtomicBool::new(false),
        &Progress::default(),
    );
    drop(sink);
    (summary, recorder.finish().expect("the recording closes"))
}

pub fn topic<'r>(rec: &'r Recording, name: &str) -> &'r TopicData {
    rec.topics
        .iter()
        .find(|t| t.topic.name == name)
        .unwrap_or_else(|| panic!("no topic `{name}`"))
}
