//! Recordings of runs paced in real time, against the wall clock (the
//! slow tier): a paced run records what an unpaced one does, and a
//! real-time run whose writer falls behind drops, counts, flags and says
//! so.

use crate::recording_support::{forward_run, model, prepared, record_run, temp_dir, topic};
use hilc_cli::run::recording_report;
use hilc_driver::{Job, Prepared, default_coupling};
use hilc_runtime::forward::{ForwardRun, run_forward_coupled};
use hilc_runtime::inverse::{InverseRun, run_inverse_coupled};
use hilc_runtime::record::{self, EVENT_RECORDS_DROPPED, RecorderConfig};
use hilc_runtime::rig::coupling::Sequence;
use hilc_runtime::run::{Pacing, Progress, RunSummary, StopReason, flags};
use std::path::Path;
use std::sync::atomic::AtomicBool;

/// A run paced in real time evaluates its model while it waits for each
/// cycle (to warm the caches) and warms the recording's ring; neither may
/// change what it computes or records: the oscillator and the THR walking
/// motion on their in-process rigs, paced at their cycle, record what the
/// unpaced runs record, bit for bit but the wall-clock fields.
#[test]
fn a_paced_run_computes_and_records_what_an_unpaced_run_does() {
    let dir = temp_dir("paced");
    for (file, scenario) in [
        ("oscillator_hil.hil", "ring_down"),
        ("thr_hip.hil", "walk_single_support"),
    ] {
        let mut p = prepared(&model(file), scenario);
        let plan = p.rig.as_mut().expect("a rig");
        plan.binding.sequence = Sequence::immediate();
        let record = |p: &Prepared, pacing: Pacing, out: &Path| -> RunSummary {
            let mut coupling = default_coupling(p).unwrap_or_else(|f| panic!("{}", f.message));
            let topics = p.topics(Some(
                &coupling.as_ref().expect("a coupling").binding().setup,
            ));
            let _ = std::fs::remove_file(out);
            let (recorder, mut sink) =
                record::start(out, topics, Vec::new(), RecorderConfig::default())
                    .expect("recorder");
            let stop = AtomicBool::new(false);
            let summary = match &p.job {
                Job::Forward(run) => {
                    let run = ForwardRun {
                        duration: 0.3,
                        pacing,
                        ..run.clone()
                    };
                    run_forward_coupled(
                        &p.compiled,
                        &run,
                        coupling.as_mut(),
                        Some(&mut sink),
                        &stop,
                        &Progress::default(),
                    )
                }
                Job::Inverse(run) => run_inverse_coupled(
                    &p.compiled,
                    &InverseRun {
                        pacing,
                        ..run.clone()
                    },
                    coupling.as_mut(),
                    Some(&mut sink),
                    &stop,
                    &Progress::default(),
                ),
            };
            drop(sink);
            recorder.finish().expect("the recording closes");
            summary
        };
        let offline = record(&p, Pacing::Offline, &dir.join("offline.mcap"));
        p.rig.as_mut().unwrap().binding.real_time = true;
        let paced = record(&p, Pacing::RealTime, &dir.join("paced.mcap"));
        assert_eq!(
            (paced.steps, &paced.reason),
            (offline.steps, &offline.reason),
            "{file}"
        );
        let (a, b) = (
            record::read_recording(&dir.join("offline.mcap")).unwrap(),
            record::read_recording(&dir.join("paced.mcap")).unwrap(),
        );
        assert_eq!(a.topics.len(), b.topics.len());
        let late = paced.rig.as_ref().map_or(0, |r| r.deadline_misses);
        // `/status` step_time at t_k: the whole compute time of step k−1
        // (0 at the first), in both runs.
        for rec in [&a, &b] {
            let status = rec
                .topics
                .iter()
                .find(|t| t.topic.name == "/status")
                .expect("/status");
            let times: Vec<f64> = (0..status.time_ns.len())
                .map(|i| status.row(i)[0])
                .collect();
            assert_eq!(times[0], 0.0, "{file}");
            assert!(
                times[1..].iter().all(|&t| t > 0.0 && t < 0.1),
                "{file}: {:?}",
                &times[..5]
            );
            let slowest = offline.step_times.max().max(paced.step_times.max()) * 1e-9;
            assert!(
                times.iter().all(|&t| t <= slowest * 1.0001),
                "{file}: a step_time beyond the slowest step, {slowest} s"
            );
        }
        for (x, y) in a.topics.iter().zip(&b.topics) {
            let name = &x.topic.name;
            assert_eq!(x.time_ns, y.time_ns, "{file} {name}");
            let wall_clock: Vec<usize> = (0..x.topic.fields.len())
                .filter(|&k| {
                    ["step_time", "round_trip", "flags"]
                        .iter()
                        .any(|w| x.topic.fields[k].name.starts_with(w))
                })
                .collect();
            for i in 0..x.time_ns.len() {
                let keep = |row: &[f64]| -> Vec<u64> {
                    row.iter()
                        .enumerate()
                        .filter(|(k, _)| !wall_clock.contains(k))
                        .map(|(_, v)| v.to_bits())
                        .collect()
                };
                assert_eq!(
                    keep(x.row(i)),
                    keep(y.row(i)),
                    "{file} {name} row {i} ({late} deadlines missed)"
                );
            }
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_real_time_run_whose_writer_falls_behind_drops_counts_flags_and_says_so() {
    let dir = temp_dir("drops");
    let path = dir.join("behind.mcap");
    let p = prepared(&model("pendulum.hil"), "swing");
    // Paced in real time with room for one record in the queue: a step's
    // four records never all fit before the writer (polling every
    // millisecond) takes them, and the loop does not wait.
    let run = ForwardRun {
        duration: 100.0,
        pacing: Pacing::RealTime,
        ..forward_run(&p)
    };
    let cfg = RecorderConfig {
        queue_capacity: 1,
        ..RecorderConfig::default()
    };
    let (summary, stats) = record_run(&p, &run, &path, cfg);
    assert_eq!(summary.reason, StopReason::Completed);
    assert_eq!(summary.steps, 100_000, "the loop ran every step");
    assert!(summary.dropped_records > 0, "nothing was dropped");
    assert_eq!(stats.dropped, summary.dropped_records);

    let rec = record::read_recording(&path).expect("reads");
    assert_eq!(rec.dropped, Some(stats.dropped));
    let status = topic(&rec, "/status");
    let state = topic(&rec, "/state");
    assert!(
        state.len() < 100_001,
        "{} /state rows of 100001 steps",
        state.len()
    );
    assert_eq!(
        stats.records + stats.dropped,
        4 * 100_001,
        "every record is written or counted"
    );
    // The flag is raised from the first drop on: once set in a recorded
    // row it stays set, and the rows written after the drops carry it.
    let flag = |i: usize| status.row(i)[2] as u32 & flags::RECORD_DROPPED != 0;
    let first = (0..status.len())
        .find(|&i| flag(i))
        .expect("a recorded /status row flags the drops");
    assert!(
        (first..status.len()).all(flag),
        "the flag stays set after row {first}"
    );
    // The writer notes the drops as events; together they count them all.
    let noted: u64 = rec
        .events
        .iter()
        .filter(|e| e.code == EVENT_RECORDS_DROPPED)
        .map(|e| {
            e.text
                .strip_suffix(" records dropped, queue full")
                .expect(&e.text)
                .parse::<u64>()
                .expect("a count")
        })
        .sum();
    assert_eq!(noted, stats.dropped);
    // What `hilc run` prints about it.
    let report = recording_report(&stats, &path);
    assert!(
        report.contains(&format!("({} dropped)", stats.dropped)),
        "{report}"
    );
    assert!(
        report.contains(&format!(
            "warning: the recorder fell behind the real-time loop and dropped {} records",
            stats.dropped
        )),
        "{report}"
    );
    assert!(report.contains("`/status` flags bit 1"), "{report}");

    // Offline, the same queue drops nothing: the loop waits for the writer
    // (about a poll interval per step here).
    let run = ForwardRun {
        duration: 0.5,
        pacing: Pacing::Offline,
        ..forward_run(&p)
    };
    let cfg = RecorderConfig {
        queue_capacity: 1,
        ..RecorderConfig::default()
    };
    let (summary, stats) = record_run(&p, &run, &dir.join("offline.mcap"), cfg);
    assert_eq!(
        (summary.dropped_records, stats.dropped, stats.records),
        (0, 0, 4 * 501)
    );
    let report = recording_report(&stats, &dir.join("offline.mcap"));
    assert!(report.ends_with("(0 dropped)"), "{report}");
}
