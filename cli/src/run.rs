//! `hilc run` and `hilc export`: run a scenario of a model at its fixed
//! step, record every step to MCAP, and turn a recording into CSV files.

use crate::{Failure, LoadedModel, load_model, print_out};
use hilc_compiler::{CompileOptions, CompiledModel, compile_with};
use hilc_lang::diag::suggest;
use hilc_lang::eval::eval;
use hilc_lang::model::{Integrator as ModelIntegrator, Model, ScenarioKind, Value};
use hilc_lang::units::Dim;
use hilc_runtime::integrate::{Integrator, State};
use hilc_runtime::record::{RecorderConfig, export_csv, start};
use hilc_runtime::run::{ChannelUnits, ForwardRun, Pacing, Progress, RunSummary, StopReason, run_forward, topics};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// A scenario ready to run: the compiled model and what to do with it.
pub struct Prepared {
    pub loaded: LoadedModel,
    pub compiled: CompiledModel,
    pub scenario: String,
    pub run: ForwardRun,
    pub units: ChannelUnits,
    /// Key/value metadata for the recording.
    pub metadata: Vec<(String, String)>,
}

fn model_error(message: String) -> Failure {
    Failure { message, status: 1 }
}

/// Picks the scenario `name` (or the only one).
fn scenario_index(model: &Model, name: Option<&str>, file: &Path) -> Result<usize, Failure> {
    let names: Vec<&str> = model.scenarios.iter().map(|s| s.name.as_str()).collect();
    match name {
        Some(name) => model.scenarios.iter().position(|s| s.name == name).ok_or_else(|| {
            let hint = match suggest(name, names.iter().copied()) {
                Some(s) => format!("did you mean `{s}`?"),
                None if names.is_empty() => "the model defines no scenario; add a `scenario NAME { … }` block".into(),
                None => format!("the scenarios are {}", names.iter().map(|n| format!("`{n}`")).collect::<Vec<_>>().join(", ")),
            };
            Failure::usage(format!("error: `{}` has no scenario `{name}`\n  = hint: {hint}", file.display()))
        }),
        None if names.len() == 1 => Ok(0),
        None => Err(Failure::usage(format!(
            "error: `{}` has {} scenarios; choose one with `--scenario NAME`{}",
            file.display(),
            names.len(),
            if names.is_empty() { String::new() } else { format!(" ({})", names.join(", ")) }
        ))),
    }
}

fn constant(model: &Model, id: hilc_lang::model::ExprId) -> Result<Value, Failure> {
    let params: Vec<Value> = model.params.iter().map(|p| p.value).collect();
    eval(&model.exprs, &model.fns, &params, id).map_err(|_| model_error("error: a scenario value is not constant".into()))
}

fn unit_of(dim: Dim) -> String {
    if dim.is_none() { "rad".to_string() } else { dim.si_unit() }
}

/// FNV-1a (64 bit) over every source text of the model: identifies the
/// exact model a recording came from.
fn source_hash(loaded: &LoadedModel) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for i in 0..loaded.sources.len() {
        let file = loaded.sources.file(hilc_lang::FileId(i as u32));
        for b in file.name.bytes().chain([0]).chain(file.text.bytes()).chain([0]) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("fnv1a64:{h:016x}")
}

/// Checks and compiles `file` for `scenario` with `--set` overrides; the
/// scenario's own `set` statements apply first, the command line's win.
pub fn prepare(file: &Path, scenario: Option<&str>, sets: &[(String, String)]) -> Result<Prepared, Failure> {
    let first = load_model(file, sets)?;
    let index = scenario_index(&first.model, scenario, file)?;
    let sc = &first.model.scenarios[index];
    let loaded = if sc.sets.is_empty() {
        first
    } else {
        let mut all: Vec<(String, String)> = sc
            .sets
            .iter()
            .filter(|(p, _)| !sets.iter().any(|(n, _)| *n == first.model.params[p.index()].name))
            .map(|(p, e)| (first.model.params[p.index()].name.clone(), first.sources.text(first.model.exprs.span(*e)).to_string()))
            .collect();
        all.extend(sets.iter().cloned());
        load_model(file, &all)?
    };
    let model = &loaded.model;
    let sc = &model.scenarios[index];
    let warnings = loaded.warnings_rendered();
    if !warnings.is_empty() {
        eprint!("{warnings}");
    }
    let duration = match &sc.kind {
        ScenarioKind::Forward { duration } => constant(model, *duration)?.scalar(),
        ScenarioKind::Inverse { .. } => {
            return Err(model_error(format!(
                "error: scenario `{}` runs inverse dynamics, which this version of hilc cannot run yet; only `forward for …` scenarios run",
                sc.name
            )));
        }
    };
    let integrator = match sc.integrator {
        ModelIntegrator::Euler => Integrator::Euler,
        ModelIntegrator::SemiImplicitEuler => Integrator::SemiImplicitEuler,
        ModelIntegrator::Rk4 => Integrator::Rk4,
        ModelIntegrator::LinearImplicitEuler => Integrator::LinearImplicitEuler,
    };
    let step = constant(model, sc.step)?.scalar();
    if !(step > 0.0 && step.is_finite() && duration >= 0.0 && duration.is_finite()) {
        return Err(model_error(format!("error: scenario `{}` needs a positive step and a non-negative duration", sc.name)));
    }
    // The force Jacobians only for the scheme that uses them: they are the
    // largest part of the code.
    let options = CompileOptions { force_jacobians: integrator == Integrator::LinearImplicitEuler };
    let compiled = compile_with(model, &options).map_err(|e| model_error(format!("error: cannot compile `{}`: {e}", file.display())))?;
    let free = model.free_coords();
    let mut q = compiled.initial_q().to_vec();
    for (coord, value) in &sc.initial {
        if let Some(i) = free.iter().position(|c| c == coord) {
            q[i] = constant(model, *value)?.scalar();
        }
    }
    let initial = State { t: 0.0, q, qd: vec![0.0; free.len()], z: vec![0.0; model.measured_coords().len()] };
    let units = ChannelUnits {
        free: free.iter().map(|c| unit_of(model.coord(*c).dim)).collect(),
        measured: model.measured_coords().iter().map(|c| unit_of(model.coord(*c).dim)).collect(),
    };
    let mut metadata = vec![
        ("hilc_version".to_string(), env!("CARGO_PKG_VERSION").to_string()),
        ("model".to_string(), model.name.clone()),
        ("model_file".to_string(), file.display().to_string()),
        ("model_source_hash".to_string(), source_hash(&loaded)),
        ("scenario".to_string(), sc.name.clone()),
        ("integrator".to_string(), integrator.name().to_string()),
        ("step".to_string(), format!("{step:e} s")),
        ("duration".to_string(), format!("{duration:e} s")),
    ];
    for p in &model.params {
        let v = p.value.components().iter().map(|x| format!("{x:e}")).collect::<Vec<_>>().join(" ");
        metadata.push((format!("param.{}", p.name), format!("{v} {}", p.ty.dim.si_unit())));
    }
    if let Some(rig) = sc.rig {
        metadata.push(("rig".to_string(), model.rigs[rig.index()].name.clone()));
    }
    let scenario = sc.name.clone();
    Ok(Prepared {
        compiled,
        scenario,
        run: ForwardRun { step, duration, integrator, initial: Some(initial), pacing: Pacing::Offline },
        units,
        metadata,
        loaded,
    })
}

/// Prints progress to stderr while a run lasts longer than a second, only
/// when stderr is a terminal.
fn progress_thread(progress: Arc<Progress>, done: Arc<AtomicBool>, duration: f64) -> Option<std::thread::JoinHandle<()>> {
    if !std::io::stderr().is_terminal() {
        return None;
    }
    std::thread::Builder::new()
        .name("hilc-progress".into())
        .spawn(move || {
            let started = Instant::now();
            let mut shown = false;
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
                let elapsed = started.elapsed().as_secs_f64();
                if elapsed < 1.0 {
                    continue;
                }
                let rate = progress.steps() as f64 / elapsed;
                eprint!("\r  t = {:.3} s of {:.3} s, {:.0} steps/s   ", progress.time(), duration, rate);
                shown = true;
            }
            if shown {
                eprintln!();
            }
        })
        .ok()
}

/// `hilc run FILE --scenario NAME --out RUN.mcap`.
pub fn run(file: &Path, scenario: Option<&str>, out: Option<&Path>, sets: &[(String, String)], rig: &str) -> Result<(), Failure> {
    if rig != "sim" {
        return Err(Failure::usage(format!(
            "error: unknown rig `{rig}`\n  = hint: this version of hilc runs `--rig sim` (the model alone, measured coordinates held at zero)"
        )));
    }
    let prepared = prepare(file, scenario, sets)?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        // A second handler cannot be installed in the same process (tests);
        // the run then simply cannot be interrupted by Ctrl-C.
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed));
    }
    let topics = topics(&prepared.compiled, &prepared.units);
    let mut recorder = match out {
        Some(path) => {
            let (recorder, sink) = start(path, topics, prepared.metadata.clone(), RecorderConfig::default())
                .map_err(|e| Failure::usage(format!("error: cannot record to `{}`: {e}", path.display())))?;
            Some((recorder, sink))
        }
        None => None,
    };
    let progress = Arc::new(Progress::default());
    let done = Arc::new(AtomicBool::new(false));
    let printer = progress_thread(Arc::clone(&progress), Arc::clone(&done), prepared.run.duration);
    let started = Instant::now();
    let summary = run_forward(&prepared.compiled, &prepared.run, recorder.as_mut().map(|(_, s)| s), &stop, &progress);
    let wall = started.elapsed();
    done.store(true, Ordering::Relaxed);
    if let Some(p) = printer {
        let _ = p.join();
    }
    let mut report = summarise(&prepared, &summary, wall);
    if let Some((recorder, sink)) = recorder {
        drop(sink);
        let path: PathBuf = recorder.path().to_path_buf();
        match recorder.finish() {
            Ok(stats) => {
                report += &format!(
                    "\nrecorded {} records in {} chunks, {:.2} MB to {} ({} dropped)",
                    stats.records,
                    stats.chunks,
                    stats.bytes as f64 / 1e6,
                    path.display(),
                    stats.dropped
                )
            }
            Err(e) => return Err(Failure::usage(format!("error: the recording `{}` failed: {e}", path.display()))),
        }
    }
    print_out(&report)?;
    match summary.reason {
        StopReason::Completed | StopReason::Interrupted => Ok(()),
        StopReason::DynamicsFailed(_) => Err(Failure { message: String::new(), status: 1 }),
    }
}

/// The process's peak resident memory in bytes (Linux; `None` elsewhere).
fn peak_resident_bytes() -> Option<u64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb * 1024)
}

fn summarise(p: &Prepared, s: &RunSummary, wall: Duration) -> String {
    let times = &s.step_times;
    let mut text = format!(
        "{} / {}: {} after {} steps, t = {:.6} s ({} at {:.3e} s)\nstep compute time: median {:.2} µs, p99 {:.2} µs, max {:.2} µs; {:.0} steps/s",
        p.loaded.model.name,
        p.scenario,
        s.reason,
        s.steps,
        s.time,
        p.run.integrator.name(),
        p.run.step,
        times.quantile(0.5) * 1e-3,
        times.quantile(0.99) * 1e-3,
        times.max() * 1e-3,
        s.steps as f64 / wall.as_secs_f64().max(1e-9)
    );
    if p.compiled.constraint_count() > 0 {
        text += &format!("\nlargest loop residual ‖g‖: {:.3e}", s.max_constraint_error);
    }
    if let Some(bytes) = peak_resident_bytes() {
        text += &format!("\npeak resident memory: {:.1} MB", bytes as f64 / 1e6);
    }
    text
}

/// `hilc export RUN.mcap --csv DIR`.
pub fn export(recording: &Path, dir: &Path) -> Result<(), Failure> {
    let stats = export_csv(recording, dir)
        .map_err(|e| Failure::usage(format!("error: cannot export `{}`: {e}", recording.display())))?;
    let mut text = format!("wrote {} rows to {} files in {}", stats.rows, stats.files.len(), dir.display());
    if !stats.complete {
        text += "\nnote: the recording was not closed (the run was killed); exported what it holds";
    }
    print_out(&text)
}
