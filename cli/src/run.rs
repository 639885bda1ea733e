//! `hilc run` and `hilc export`: run a scenario of a model at its fixed
//! step, record every step to MCAP, and turn a recording into CSV files.

use crate::{Failure, LoadedModel, load_model, print_out};
use hilc_compiler::{CompileOptions, CompiledModel};
use hilc_lang::diag::suggest;
use hilc_lang::diag::{Diagnostic, codes, render};
use hilc_lang::eval::eval;
use hilc_lang::model::MotionFile;
use hilc_lang::model::{Integrator as ModelIntegrator, Model, ScenarioKind, Value};
use hilc_lang::units::{Dim, si_unit_of};
use hilc_lang::{SourceMap, Span};
use hilc_runtime::integrate::{Integrator, State};
use hilc_runtime::inverse_run::{
    InverseRun, inverse_topics_with_loops, run_inverse_coupled, step_records, worst_loop_violation,
};
use hilc_runtime::motion::{ColumnMap, MotionError, Smoothing, Table, Trajectory};
use hilc_runtime::realtime::{CpuSetAside, RealTime, SpinMode};
use hilc_runtime::record::{RecordStats, RecorderConfig, export_csv, start_deriving};
use hilc_runtime::rig::coupling::RigStop;
use hilc_runtime::rig::coupling::{Coupling, Limits, RigBinding, Sequence};
use hilc_runtime::rig::sim::{self, SimKind, SimOptions};
use hilc_runtime::rig::udp::{UdpRig, UdpRigOptions};
use hilc_runtime::rig::{Channel, Rig, RigSetup};
use hilc_runtime::run::{
    ChannelUnits, ForwardRun, Pacing, Progress, RecordSteps, RunSummary, StopReason, rig_topics,
    run_forward_coupled, topics_with_loops,
};
use std::io::IsTerminal;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// What a scenario runs.
pub enum Job {
    Forward(ForwardRun),
    Inverse(InverseRun),
}

impl Job {
    /// The model step, s.
    pub fn step(&self) -> f64 {
        match self {
            Job::Forward(r) => r.step,
            Job::Inverse(r) => r.motion.uniform_step().unwrap_or(0.0),
        }
    }
    /// The simulated duration, s.
    pub fn duration(&self) -> f64 {
        match self {
            Job::Forward(r) => r.duration,
            Job::Inverse(r) => {
                let (first, last) = r.motion.span();
                last - first
            }
        }
    }
    /// What runs the step (the integrator, or static optimisation).
    pub fn method(&self) -> &'static str {
        match self {
            Job::Forward(r) => r.integrator.name(),
            Job::Inverse(_) => "inverse dynamics",
        }
    }
}

/// The rig a scenario names, mapped onto the exchange.
pub struct RigPlan {
    /// The rig block's name (`thr`, …).
    pub name: String,
    pub binding: RigBinding,
    /// The model's parameters a simulated rig may take (SI), by name.
    pub params: Vec<(String, f64)>,
}

/// A scenario ready to run: the compiled model and what to do with it.
pub struct Prepared {
    /// The scenario's rig, if it names one.
    pub rig: Option<RigPlan>,
    pub loaded: LoadedModel,
    /// Shared with the recording's writer thread where it derives records
    /// ([`Prepared::derive`]).
    pub compiled: Arc<CompiledModel>,
    pub scenario: String,
    pub job: Job,
    pub units: ChannelUnits,
    /// Unit of each loop-constraint row's residual (`m` for a `hold
    /// translate`, `rad` for a `hold rotate`), in the compiled order.
    pub loop_units: Vec<String>,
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
        Some(name) => model
            .scenarios
            .iter()
            .position(|s| s.name == name)
            .ok_or_else(|| {
                let hint = match suggest(name, names.iter().copied()) {
                    Some(s) => format!("did you mean `{s}`?"),
                    None if names.is_empty() => {
                        "the model defines no scenario; add a `scenario NAME { … }` block".into()
                    }
                    None => format!(
                        "the scenarios are {}",
                        names
                            .iter()
                            .map(|n| format!("`{n}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                };
                Failure::usage(format!(
                    "error: `{}` has no scenario `{name}`\n  = hint: {hint}",
                    file.display()
                ))
            }),
        None if names.len() == 1 => Ok(0),
        None => Err(Failure::usage(format!(
            "error: `{}` has {} scenarios; choose one with `--scenario NAME`{}",
            file.display(),
            names.len(),
            if names.is_empty() {
                String::new()
            } else {
                format!(" ({})", names.join(", "))
            }
        ))),
    }
}

fn constant(model: &Model, id: hilc_lang::model::ExprId) -> Result<Value, Failure> {
    let params: Vec<Value> = model.params.iter().map(|p| p.value).collect();
    eval(&model.exprs, &model.fns, &params, id)
        .map_err(|_| model_error("error: a scenario value is not constant".into()))
}

fn unit_of(dim: Dim) -> String {
    if dim.is_none() {
        "rad".to_string()
    } else {
        dim.si_unit()
    }
}

/// FNV-1a (64 bit) over the text of every file the model was read from
/// (the model, its imports and tables, in the order they were read; NUL
/// after each): identifies the exact model a recording came from, wherever
/// its files lie. `--set` overrides are not part of the source (the
/// recording lists every parameter's value apart).
fn source_hash(loaded: &LoadedModel) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for i in 0..loaded.sources.len() {
        let file = loaded.sources.file(hilc_lang::FileId(i as u32));
        if file.name.starts_with("--set ") {
            continue;
        }
        for b in file.text.bytes().chain([0]) {
            h ^= u64::from(b);
            h = h.wrapping_mul(0x0100_0000_01b3);
        }
    }
    format!("fnv1a64:{h:016x}")
}

/// Checks and compiles `file` for `scenario` with `--set` overrides; the
/// scenario's own `set` statements apply first, the command line's win.
pub fn prepare(
    file: &Path,
    scenario: Option<&str>,
    sets: &[(String, String)],
) -> Result<Prepared, Failure> {
    let first = load_model(file, sets)?;
    let index = scenario_index(&first.model, scenario, file)?;
    let sc = &first.model.scenarios[index];
    let loaded = if sc.sets.is_empty() {
        first
    } else {
        let mut all: Vec<(String, String)> = sc
            .sets
            .iter()
            .filter(|(p, _)| {
                !sets
                    .iter()
                    .any(|(n, _)| *n == first.model.params[p.index()].name)
            })
            .map(|(p, e)| {
                (
                    first.model.params[p.index()].name.clone(),
                    first.sources.text(first.model.exprs.span(*e)).to_string(),
                )
            })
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
        ScenarioKind::Inverse { .. } => 0.0,
    };
    let integrator = match sc.integrator {
        ModelIntegrator::Euler => Integrator::Euler,
        ModelIntegrator::SemiImplicitEuler => Integrator::SemiImplicitEuler,
        ModelIntegrator::Rk4 => Integrator::Rk4,
        ModelIntegrator::LinearImplicitEuler => Integrator::LinearImplicitEuler,
    };
    let step = constant(model, sc.step)?.scalar();
    if !(step > 0.0 && step.is_finite() && duration >= 0.0 && duration.is_finite()) {
        return Err(model_error(format!(
            "error: scenario `{}` needs a positive step and a non-negative duration",
            sc.name
        )));
    }
    let cycle = constant(model, sc.cycle)?.scalar();
    let span = |e: hilc_lang::model::ExprId| model.exprs.span(e);
    for (what, value, id, lo, hi) in [
        ("model step", step, sc.step, 1e-7, 10.0),
        ("control cycle", cycle, sc.cycle, 1e-6, 10.0),
    ] {
        if !(lo..=hi).contains(&value) {
            return Err(diagnostic(
                &loaded,
                Diagnostic::error(
                    codes::RANGE,
                    span(id),
                    format!("expected a {what} between {lo:e} s and {hi} s, found {value:e} s"),
                )
                .label(format!("the {what}"))
                .hint("a real-time step is typically 1 ms; the robot cycle 1–8 ms"),
            ));
        }
    }
    // At most 10⁸ steps: a run, not a number the step was mistyped into.
    if duration / step > 1e8 {
        return Err(model_error(format!(
            "error: scenario `{}` would take {:.3e} steps; at most 1e8\n  = hint: a longer step or a shorter duration",
            sc.name,
            duration / step
        )));
    }
    // The force Jacobians only for the scheme that uses them: they are the
    // largest part of the code.
    let options = CompileOptions {
        force_jacobians: integrator == Integrator::LinearImplicitEuler,
    };
    let compiled = crate::compile_model(&loaded, &options)?;
    let free = model.free_coords();
    let mut q = compiled.initial_q().to_vec();
    for (coord, value) in &sc.initial {
        if let Some(i) = free.iter().position(|c| c == coord) {
            q[i] = constant(model, *value)?.scalar();
        }
    }
    let initial = State {
        t: 0.0,
        q,
        qd: vec![0.0; free.len()],
        z: vec![0.0; model.measured_coords().len()],
    };
    let units = ChannelUnits {
        free: free.iter().map(|c| unit_of(model.coord(*c).dim)).collect(),
        measured: model
            .measured_coords()
            .iter()
            .map(|c| unit_of(model.coord(*c).dim))
            .collect(),
    };
    let loop_units = loop_units(model);
    let mut metadata = vec![
        (
            "hilc_version".to_string(),
            env!("CARGO_PKG_VERSION").to_string(),
        ),
        ("model".to_string(), model.name.clone()),
        ("model_file".to_string(), file.display().to_string()),
        ("model_source_hash".to_string(), source_hash(&loaded)),
        ("scenario".to_string(), sc.name.clone()),
        ("integrator".to_string(), integrator.name().to_string()),
        ("step".to_string(), format!("{step:e} s")),
        ("duration".to_string(), format!("{duration:e} s")),
    ];
    for p in &model.params {
        let v = p
            .value
            .components()
            .iter()
            .map(|x| format!("{x:e}"))
            .collect::<Vec<_>>()
            .join(" ");
        metadata.push((
            format!("param.{}", p.name),
            format!("{v} {}", si_unit_of(p.ty.dim, p.angle)),
        ));
    }
    if let Some(rig) = sc.rig {
        metadata.push(("rig".to_string(), model.rigs[rig.index()].name.clone()));
    }
    let job = match &sc.kind {
        ScenarioKind::Forward { .. } => Job::Forward(ForwardRun {
            step,
            duration,
            integrator,
            initial: Some(initial),
            pacing: Pacing::Offline,
            record_steps: RecordSteps::ALL,
            time_recording: false,
        }),
        ScenarioKind::Inverse { motion } => {
            let mf = &model.motions[motion.index()];
            metadata.retain(|(k, _)| k != "integrator" && k != "duration");
            metadata.push(("motion".to_string(), mf.name.clone()));
            metadata.push(("motion_file".to_string(), mf.path.clone()));
            let run = inverse_job(&loaded, mf, step, initial)?;
            check_loops(&loaded, &compiled, mf, &run)?;
            Job::Inverse(run)
        }
    };
    let rig = match sc.rig {
        Some(r) => Some(rig_plan(&loaded, r, step, cycle)?),
        None => None,
    };
    let scenario = sc.name.clone();
    Ok(Prepared {
        rig,
        compiled: Arc::new(compiled),
        scenario,
        job,
        units,
        loop_units,
        metadata,
        loaded,
    })
}

/// The unit of each loop-constraint row's residual, in the order the
/// compiler stacks them (the model's loops, each loop's holds in order).
fn loop_units(model: &Model) -> Vec<String> {
    model
        .loops
        .iter()
        .flat_map(|l| &l.holds)
        .map(|h| {
            if h.kind == hilc_lang::model::MotionKind::Translate {
                "m"
            } else {
                "rad"
            }
            .to_string()
        })
        .collect()
}

impl Prepared {
    /// The topics a run of this scenario records (before a rig's).
    pub fn topics(&self) -> Vec<hilc_runtime::record::Topic> {
        match &self.job {
            Job::Forward(_) => topics_with_loops(&self.compiled, &self.units, &self.loop_units),
            Job::Inverse(_) => {
                inverse_topics_with_loops(&self.compiled, &self.units, &self.loop_units)
            }
        }
    }

    /// What a recording of this scenario makes on its writer thread rather
    /// than in the step: an inverse run's records, from one sample per
    /// step ([`step_records`]).
    pub fn derive(&self) -> Option<Box<dyn hilc_runtime::record::Derive>> {
        match &self.job {
            Job::Forward(_) => None,
            Job::Inverse(_) => Some(step_records(Arc::clone(&self.compiled))),
        }
    }
}

/// The exchange a model's rig block describes.
fn rig_plan(
    loaded: &LoadedModel,
    id: hilc_lang::model::RigId,
    step: f64,
    cycle: f64,
) -> Result<RigPlan, Failure> {
    let model = &loaded.model;
    let rig = &model.rigs[id.index()];
    let free = model.free_coords();
    let measured = model.measured_coords();
    let channel = |c: hilc_lang::model::CoordId| {
        Channel::new(model.coord(c).name.clone(), unit_of(model.coord(c).dim))
    };
    let position: Vec<usize> = rig
        .position
        .iter()
        .filter_map(|c| free.iter().position(|x| x == c))
        .collect();
    let force: Vec<usize> = rig
        .force
        .iter()
        .filter_map(|c| measured.iter().position(|x| x == c))
        .collect();
    let setup = RigSetup {
        cycle,
        position: rig.position.iter().map(|&c| channel(c)).collect(),
        force: rig.force.iter().map(|&c| channel(c)).collect(),
        torque_feedback: rig.torque_feedback,
    };
    let mut limits = Limits::default();
    for (key, value) in &rig.limits {
        // The dimension each limit is given in.
        let want = match key.as_str() {
            "max_angle" | "late_hold" | "late_stop" | "bad_stop" => Some(Dim::NONE),
            "max_translation" => Some(Dim::LENGTH),
            "max_angular_rate" => Some(Dim::FREQUENCY),
            "max_linear_rate" => Some(Dim::VELOCITY),
            "max_force" => Some(Dim::FORCE),
            "max_torque" => Some(Dim::TORQUE),
            "max_force_rate" => Some(Dim::FORCE.div(Dim::TIME)),
            "max_torque_rate" => Some(Dim::TORQUE.div(Dim::TIME)),
            _ => None,
        };
        let found = model.exprs.ty(*value).dim;
        if let Some(want) = want
            && want != found
        {
            return Err(diagnostic(
                loaded,
                Diagnostic::error(
                    codes::DIMENSION,
                    model.exprs.span(*value),
                    format!("expected {}, found {}", want.name(), found.name()),
                )
                .label(format!("the rig limit `{key}`"))
                .hint(match key.as_str() {
                    "max_angle" => "an angle, e.g. `max_angle 150 deg;`".to_string(),
                    "late_hold" | "late_stop" | "bad_stop" => {
                        format!("a count of cycles, e.g. `{key} 5;`")
                    }
                    _ => format!("a value in a unit of {}", want.name()),
                }),
            ));
        }
        let v = constant(model, *value)?.scalar();
        limits.set(key, v).map_err(|e| {
            diagnostic(
                loaded,
                Diagnostic::error(
                    codes::STATEMENT,
                    rig.span,
                    format!("rig `{}`: {e}", rig.name),
                )
                .label("in this rig")
                .hint(format!("the limits are {}", Limits::NAMES.join(", "))),
            )
        })?;
    }
    let dislocation = rig
        .dislocation
        .map(|d| constant(model, d))
        .transpose()?
        .map(|v| v.scalar());
    let mut params: Vec<(String, f64)> = model
        .params
        .iter()
        .filter_map(|p| match p.value.components().as_slice() {
            [v] => Some((p.name.clone(), *v)),
            _ => None,
        })
        .collect();
    // How the implant is mounted: the rotation axes of the position
    // channels, in the joint's order, for a simulated THR (`axes` 0: the
    // thr_hip chain −y, −x, −z; 1: z, x, y).
    let joint = model.joint(rig.joint);
    let mut axes = Vec::new();
    for m in &joint.motions {
        if let (hilc_lang::model::MotionKind::Rotate, hilc_lang::model::Amount::Coord(c)) =
            (m.kind, m.amount)
            && rig.position.contains(&c)
            && let Ok(Value::Vec3(a)) = constant(model, m.axis)
        {
            let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
            axes.push(a.map(|x| x / n));
        }
    }
    let close = |a: &[[f64; 3]], b: [[f64; 3]; 3]| {
        a.len() == 3
            && a.iter()
                .zip(b)
                .all(|(x, y)| (0..3).all(|i| (x[i] - y[i]).abs() < 1e-12))
    };
    if close(
        &axes,
        [[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]],
    ) {
        params.push(("axes".to_string(), 0.0));
    } else if close(&axes, [[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]) {
        params.push(("axes".to_string(), 1.0));
    }
    Ok(RigPlan {
        name: rig.name.clone(),
        binding: RigBinding {
            setup,
            position,
            force,
            dislocation,
            limits,
            sequence: Sequence::default(),
            step,
            real_time: false,
        },
        params,
    })
}

/// What `--rig` asks for.
enum RigChoice {
    /// The model alone: z̄ = 0, τ̄f = 0.
    None,
    /// A simulated rig in this process.
    Sim(Option<SimKind>),
    /// A rig across the UDP protocol.
    Udp(std::net::SocketAddr),
}

fn rig_choice(rig: &str) -> Result<RigChoice, Failure> {
    let kinds = || {
        SimKind::NAMES
            .iter()
            .map(|n| format!("`sim:{n}`"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    match rig {
        "none" => Ok(RigChoice::None),
        "sim" => Ok(RigChoice::Sim(None)),
        _ if rig.starts_with("sim:") => SimKind::from_name(&rig[4..])
            .map(|k| RigChoice::Sim(Some(k)))
            .ok_or_else(|| {
                Failure::usage(format!(
                    "error: there is no simulated rig `{}`\n  = hint: choose one of {}",
                    &rig[4..],
                    kinds()
                ))
            }),
        _ if rig.starts_with("udp://") => {
            use std::net::ToSocketAddrs;
            let addr = rig[6..].to_socket_addrs().ok().and_then(|mut a| a.next()).ok_or_else(|| {
                Failure::usage(format!("error: `{rig}` is not an address\n  = hint: write `--rig udp://127.0.0.1:5005`"))
            })?;
            Ok(RigChoice::Udp(addr))
        }
        _ => Err(Failure::usage(format!(
            "error: unknown rig `{rig}`\n  = hint: `--rig sim` (the simulated rig the scenario names), {}, `--rig udp://HOST:PORT` or `--rig none`",
            kinds()
        ))),
    }
}

/// The rig `hilc run` uses by default: the simulated rig the scenario's rig
/// block names, seed 0 (`None` for a scenario without a rig).
pub fn default_coupling(prepared: &Prepared) -> Result<Option<Coupling>, Failure> {
    open_rig(prepared, RigChoice::Sim(None), 0, &[])
}

/// Opens the scenario's rig as `--rig` asks (`None`: run the model alone).
fn open_rig(
    prepared: &Prepared,
    choice: RigChoice,
    seed: u64,
    rig_sets: &[(String, f64)],
) -> Result<Option<Coupling>, Failure> {
    let Some(plan) = &prepared.rig else {
        return match choice {
            RigChoice::None | RigChoice::Sim(None) => Ok(None),
            _ => Err(Failure::usage(format!(
                "error: scenario `{}` names no rig\n  = hint: add `rig NAME;` to the scenario, or run without `--rig`",
                prepared.scenario
            ))),
        };
    };
    let mut binding = plan.binding.clone();
    let rig: Box<dyn Rig> = match choice {
        RigChoice::None => return Ok(None),
        RigChoice::Sim(kind) => {
            let kind = match kind.or_else(|| SimKind::from_name(&plan.name)) {
                Some(k) => k,
                None => {
                    return Err(Failure::usage(format!(
                        "error: no simulated rig is called `{}`\n  = hint: choose one with {}, or `--rig none`",
                        plan.name,
                        SimKind::NAMES
                            .iter()
                            .map(|n| format!("`--rig sim:{n}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    )));
                }
            };
            // The model's implant parameters the sim knows (head and cup
            // geometry, …), then the command line's.
            let mut params: Vec<(String, f64)> = plan
                .params
                .iter()
                .filter(|(n, _)| kind.params().contains(&n.as_str()))
                .cloned()
                .collect();
            params.extend(rig_sets.iter().cloned());
            let options = SimOptions {
                seed,
                params,
                ..SimOptions::default()
            };
            sim::create(kind, &options).map_err(|e| {
                Failure::usage(format!("error: cannot build the simulated rig: {e}"))
            })?
        }
        RigChoice::Udp(addr) => {
            binding.real_time = true;
            Box::new(UdpRig::new(addr, UdpRigOptions::default()))
        }
    };
    let f = prepared.compiled.free_count();
    let bz = prepared.compiled.names().measured_coords.len();
    let name = rig.name();
    Coupling::connect(rig, binding, f, bz)
        .map(Some)
        .map_err(|e| Failure::usage(format!("error: cannot connect to the rig `{name}`: {e}")))
}

/// Largest ‖g‖ a motion may show at any sample of an inverse run, in the
/// coordinates' SI units (m, rad): far above the round-off of a motion
/// computed on the model, far below a motion of another model.
pub const LOOP_TOLERANCE: f64 = 1e-6;

/// A diagnostic in the model, rendered, as an exit-1 failure.
fn diagnostic(loaded: &LoadedModel, d: Diagnostic) -> Failure {
    model_error(render(&d, &loaded.sources).trim_end().to_string())
}

/// A motion-file error, rendered against the file itself when it has a
/// place there (`path:line:col` with the cell underlined).
fn motion_error(loaded: &LoadedModel, mf: &MotionFile, text: &str, e: &MotionError) -> Failure {
    let Some(line) = e.line else {
        let mut d = Diagnostic::error(
            codes::SCENARIO,
            mf.span,
            format!("motion `{}`: {}", mf.name, e.message()),
        )
        .label(format!("reading `{}`", mf.path));
        if let Some(h) = e.hint() {
            d = d.hint(h);
        }
        return diagnostic(loaded, d);
    };
    let mut sources = SourceMap::new();
    let file = sources.add(mf.resolved_path.clone(), text.to_string());
    let start = text
        .split_inclusive('\n')
        .take(line - 1)
        .map(str::len)
        .sum::<usize>();
    let line_text = text[start..]
        .split('\n')
        .next()
        .unwrap_or("")
        .trim_end_matches('\r');
    let (lo, hi) = match e.column {
        Some(col) => {
            let lo = line_text
                .char_indices()
                .nth(col.saturating_sub(1))
                .map_or(line_text.len(), |(i, _)| i);
            let cell = line_text[lo..]
                .find([',', '\t', ' '])
                .unwrap_or(line_text.len() - lo);
            (start + lo, start + lo + cell.max(1))
        }
        None => (start, start + line_text.len().max(1)),
    };
    let mut d = Diagnostic::error(
        codes::SCENARIO,
        Span::new(file, lo, hi.min(text.len()).max(lo)),
        e.message(),
    )
    .label(format!("in motion `{}`", mf.name));
    if let Some(h) = e.hint() {
        d = d.hint(h);
    }
    model_error(render(&d, &sources).trim_end().to_string())
}

/// Reads, maps, smooths and resamples the motion of an inverse scenario.
fn inverse_job(
    loaded: &LoadedModel,
    mf: &MotionFile,
    step: f64,
    initial: State,
) -> Result<InverseRun, Failure> {
    let model = &loaded.model;
    let text = std::fs::read_to_string(&mf.resolved_path).map_err(|e| {
        diagnostic(
            loaded,
            Diagnostic::error(
                codes::SCENARIO,
                mf.span,
                format!("cannot read the motion file `{}`: {e}", mf.resolved_path),
            )
            .label(format!("motion `{}`", mf.name))
            .hint("the path is relative to the model file"),
        )
    })?;
    let table = Table::parse(&text).map_err(|e| motion_error(loaded, mf, &text, &e))?;
    let free = model.free_coords();
    let mut maps = Vec::new();
    for m in &mf.maps {
        let Some(index) = free.iter().position(|c| *c == m.coord) else {
            continue;
        };
        let coord = model.coord(m.coord);
        if table.in_degrees() == Some(true) && coord.dim.is_none() && m.scale.abs() == 1.0 {
            return Err(diagnostic(
                loaded,
                Diagnostic::error(
                    codes::DIMENSION,
                    m.span,
                    format!("`{}` would read degrees as radians", m.column),
                )
                .label("no unit on an angle column")
                .hint(format!(
                    "the file's header says `inDegrees=yes`; write `{} = {} deg;`",
                    coord.name, m.column
                )),
            ));
        }
        if table.column_index(&m.column).is_none() {
            let suggestion = suggest(&m.column, table.data_labels().iter().map(String::as_str));
            return Err(diagnostic(
                loaded,
                Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    m.span,
                    format!("expected a column of `{}`, found `{}`", mf.path, m.column),
                )
                .label("no such column")
                .hint(match suggestion {
                    Some(s) => format!("did you mean `{s}`?"),
                    None => format!(
                        "the file has {} columns, e.g. {}",
                        table.data_labels().len(),
                        table
                            .data_labels()
                            .iter()
                            .take(4)
                            .map(|l| format!("`{l}`"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                }),
            ));
        }
        maps.push(ColumnMap::new(index, m.column.clone(), m.scale));
    }
    let smoothing = match mf.smooth {
        Some(id) => Smoothing::Butterworth {
            cutoff_hz: constant(model, id)?.scalar(),
        },
        None => Smoothing::None,
    };
    let fail = |e: MotionError| {
        let mut d = Diagnostic::error(
            codes::SCENARIO,
            mf.span,
            format!("motion `{}`: {}", mf.name, e.message()),
        )
        .label(format!("`{}`", mf.path));
        if let Some(h) = e.hint() {
            d = d.hint(h);
        }
        diagnostic(loaded, d)
    };
    let trajectory = Trajectory::new(&table, &maps, free.len(), smoothing).map_err(fail)?;
    let samples = (trajectory.end() - trajectory.start()) / step;
    if !(samples <= 1e8) {
        return Err(diagnostic(
            loaded,
            Diagnostic::error(
                codes::SCENARIO,
                mf.span,
                format!(
                    "motion `{}` spans {samples:.3e} model steps; at most 1e8",
                    mf.name
                ),
            )
            .label("this motion")
            .hint("a longer step, or a shorter motion file"),
        ));
    }
    let motion = trajectory.resample(step).map_err(fail)?;
    Ok(InverseRun {
        motion,
        rest: initial.q,
        measured: initial.z,
        loop_tolerance: LOOP_TOLERANCE,
        pacing: Pacing::Offline,
        record_steps: RecordSteps::ALL,
        time_recording: false,
    })
}

/// Refuses a motion that violates the model's loop constraints beyond
/// [`LOOP_TOLERANCE`], naming the worst time and constraint.
fn check_loops(
    loaded: &LoadedModel,
    compiled: &CompiledModel,
    mf: &MotionFile,
    run: &InverseRun,
) -> Result<(), Failure> {
    let Some(worst) = worst_loop_violation(compiled, run) else {
        return Ok(());
    };
    if worst.residual.abs() <= LOOP_TOLERANCE {
        return Ok(());
    }
    let model = &loaded.model;
    // The constraint's loop and hold, in the order the compiler numbers them.
    let mut at = 0;
    let mut place = (mf.span, format!("constraint {}", worst.constraint));
    let mut residual_unit = "";
    for l in &model.loops {
        for h in &l.holds {
            if at == worst.constraint {
                let unit = if h.kind == hilc_lang::model::MotionKind::Translate {
                    "m"
                } else {
                    "rad"
                };
                place = (
                    h.span,
                    format!(
                        "`{}` of loop `{}`",
                        loaded.sources.text(h.span).trim_end_matches(';'),
                        l.name
                    ),
                );
                residual_unit = unit;
            }
            at += 1;
        }
    }
    let d = Diagnostic::error(
        codes::SCENARIO,
        mf.span,
        format!(
            "motion `{}` violates {} by {:.3e} {residual_unit} at t = {:.4} s (tolerance {:.0e})",
            mf.name, place.1, worst.residual, worst.time, LOOP_TOLERANCE
        ),
    )
    .label("this motion")
    .note(place.0, "the constraint")
    .hint("an inverse run needs a motion that closes the model's loops: prescribe coordinates computed on this model (e.g. by inverse kinematics with the same loop)");
    Err(diagnostic(loaded, d))
}

/// How the loop of a paced run waits for its next cycle (`--spin`; see
/// [`SpinMode`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum SpinChoice {
    Auto,
    Short,
    Long,
}

impl From<SpinChoice> for SpinMode {
    fn from(c: SpinChoice) -> SpinMode {
        match c {
            SpinChoice::Auto => SpinMode::Auto,
            SpinChoice::Short => SpinMode::Short,
            SpinChoice::Long => SpinMode::Long,
        }
    }
}

/// When `hilc run` shows its progress on stderr (`--progress`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ProgressMode {
    /// Every 0.1 s from the start and once at the end, terminal or not: a
    /// line each time when stderr is not a terminal.
    Always,
    /// Only on a terminal, only once the run has lasted a second.
    Auto,
    /// Never.
    Never,
}

/// One progress line: the simulated time of the last step handed to the
/// recorder, the steps done and the average rate.
fn progress_line(progress: &Progress, duration: f64, elapsed: f64) -> String {
    let steps = progress.steps();
    let time = progress.time();
    format!(
        "t = {time:.3} s of {duration:.3} s, {steps} steps, {:.0} steps/s",
        steps as f64 / elapsed.max(1e-9)
    )
}

/// Prints progress to stderr as `mode` asks, every 0.1 s until `done`.
fn progress_thread(
    mode: ProgressMode,
    progress: Arc<Progress>,
    done: Arc<AtomicBool>,
    duration: f64,
) -> Option<std::thread::JoinHandle<()>> {
    let terminal = std::io::stderr().is_terminal();
    let (delay, show) = match mode {
        ProgressMode::Never => return None,
        ProgressMode::Auto if !terminal => return None,
        ProgressMode::Auto => (1.0, false),
        ProgressMode::Always => (0.0, true),
    };
    std::thread::Builder::new()
        .name("hilc-progress".into())
        .spawn(move || {
            let started = Instant::now();
            // `show`: a last line at the end even if none was due yet.
            let mut shown = show;
            let print = |line: String| {
                if terminal {
                    eprint!("\r  {line}   ");
                } else {
                    eprintln!("{line}");
                }
            };
            while !done.load(Ordering::Relaxed) {
                std::thread::sleep(Duration::from_millis(100));
                let elapsed = started.elapsed().as_secs_f64();
                if elapsed < delay || done.load(Ordering::Relaxed) {
                    continue;
                }
                print(progress_line(&progress, duration, elapsed));
                shown = true;
            }
            if shown {
                print(progress_line(
                    &progress,
                    duration,
                    started.elapsed().as_secs_f64(),
                ));
                if terminal {
                    eprintln!();
                }
            }
        })
        .ok()
}

/// What `hilc run` was asked besides the file.
pub struct RunOptions<'a> {
    pub scenario: Option<&'a str>,
    pub out: Option<&'a Path>,
    /// `--set NAME=VALUE` (with units).
    pub sets: &'a [(String, String)],
    /// `--rig`, as given.
    pub rig: &'a str,
    /// The seed of a simulated rig's noise.
    pub seed: u64,
    /// `--rig-set NAME=VALUE`, SI units.
    pub rig_sets: &'a [(String, f64)],
    pub progress: ProgressMode,
    /// `SCHED_FIFO` priority of a real-time loop; 0 leaves the scheduling.
    pub priority: u8,
    /// The CPU for a real-time loop (`None`: chosen).
    pub cpu: Option<usize>,
    /// How a real-time loop waits for its cycles.
    pub spin: SpinMode,
}

/// `hilc run FILE --scenario NAME --out RUN.mcap [--rig …]`.
pub fn run(file: &Path, options: &RunOptions) -> Result<(), Failure> {
    let &RunOptions {
        scenario,
        out,
        sets,
        rig,
        seed,
        rig_sets,
        progress: progress_mode,
        priority,
        cpu,
        spin,
    } = options;
    let choice = rig_choice(rig)?;
    let prepared = prepare(file, scenario, sets)?;
    let mut coupling = open_rig(&prepared, choice, seed, rig_sets)?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = Arc::clone(&stop);
        // A second handler cannot be installed in the same process (tests);
        // the run then simply cannot be interrupted by Ctrl-C.
        let _ = ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed));
    }
    let mut topics = prepared.topics();
    let mut metadata = prepared.metadata.clone();
    if let Some(c) = &coupling {
        topics.extend(rig_topics(c));
        metadata.push(("rig_link".to_string(), c.rig_name()));
        metadata.push((
            "cycle".to_string(),
            format!("{:e} s", c.binding().setup.cycle),
        ));
    }
    let real_time = coupling.as_ref().is_some_and(|c| c.binding().real_time);
    // A CPU for the loop alone, taken before the writer and the progress
    // printer are started so that they run on the others.
    let aside = if real_time && priority > 0 {
        CpuSetAside::take(cpu)
    } else {
        None
    };
    if let Some(c) = cpu
        && real_time
        && priority > 0
        && aside.is_none()
    {
        eprintln!(
            "warning: the loop cannot have CPU {c} to itself (not one of the process's CPUs, or the only one); it runs on any"
        );
    }
    let mut recorder = match out {
        Some(path) => {
            let (recorder, sink) = start_deriving(
                path,
                topics,
                metadata,
                RecorderConfig::default(),
                prepared.derive(),
            )
            .map_err(|e| {
                Failure::usage(format!("error: cannot record to `{}`: {e}", path.display()))
            })?;
            Some((recorder, sink))
        }
        None => None,
    };
    let progress = Arc::new(Progress::default());
    let done = Arc::new(AtomicBool::new(false));
    let printer = progress_thread(
        progress_mode,
        Arc::clone(&progress),
        Arc::clone(&done),
        prepared.job.duration(),
    );
    let started = Instant::now();
    let sink = recorder.as_mut().map(|(_, s)| s);
    let pacing = if real_time {
        Pacing::RealTime
    } else {
        Pacing::Offline
    };
    // The loop's thread only, and after the writer and the progress printer
    // are started (they must not inherit SCHED_FIFO); left after the loop.
    let rt = real_time.then(|| RealTime::enter(priority, aside.as_ref().map(CpuSetAside::cpu)));
    let mut spin_report = String::new();
    if let Some(rt) = &rt {
        for problem in rt.problems() {
            eprintln!("warning: {problem}");
        }
        if let Some(c) = coupling.as_mut() {
            let cycle = Duration::from_secs_f64(c.binding().setup.cycle);
            c.set_spin(rt.spin(spin, cycle));
            spin_report = format!(
                ", spinning the last {} µs of each {} µs cycle",
                c.spin().as_micros(),
                cycle.as_micros()
            );
        }
    }
    let summary = match &prepared.job {
        Job::Forward(run) => {
            let run = ForwardRun {
                pacing,
                ..run.clone()
            };
            run_forward_coupled(
                &prepared.compiled,
                &run,
                coupling.as_mut(),
                sink,
                &stop,
                &progress,
            )
        }
        Job::Inverse(run) => {
            let run = InverseRun {
                pacing,
                ..run.clone()
            };
            run_inverse_coupled(
                &prepared.compiled,
                &run,
                coupling.as_mut(),
                sink,
                &stop,
                &progress,
            )
        }
    };
    let wall = started.elapsed();
    let rt_report = rt.map(|rt| format!("\nreal time: {}{spin_report}", rt.describe()));
    drop(aside);
    done.store(true, Ordering::Relaxed);
    if let Some(p) = printer {
        let _ = p.join();
    }
    let mut report = summarise(&prepared, &summary, wall);
    report += rt_report.as_deref().unwrap_or_default();
    if let Some((recorder, sink)) = recorder {
        drop(sink);
        let path: PathBuf = recorder.path().to_path_buf();
        match recorder.finish() {
            Ok(stats) => report += &format!("\n{}", recording_report(&stats, &path)),
            Err(e) => {
                return Err(Failure::usage(format!(
                    "error: the recording `{}` failed: {e}",
                    path.display()
                )));
            }
        }
    }
    print_out(&report)?;
    match summary.reason {
        StopReason::Completed | StopReason::Interrupted => Ok(()),
        // A dislocation is a result of the test, not a failure of the tool.
        StopReason::Rig(RigStop::Dislocation { .. }) => Ok(()),
        StopReason::DynamicsFailed(_) | StopReason::Rig(_) => Err(Failure {
            message: String::new(),
            status: 1,
        }),
    }
}

/// What `hilc run` says about a finished recording: its size and, if the
/// recorder fell behind (a real-time run only; an offline run waits for
/// it), how many records are missing and where the recording says so.
pub fn recording_report(stats: &RecordStats, path: &Path) -> String {
    let mut text = format!(
        "recorded {} records in {} chunks, {:.2} MB to {} ({} dropped)",
        stats.records,
        stats.chunks,
        stats.bytes as f64 / 1e6,
        path.display(),
        stats.dropped
    );
    if stats.dropped > 0 {
        text += &format!(
            "\nwarning: the recorder fell behind the real-time loop and dropped {} records; `/status` flags bit {} marks every step from the first drop on, and `/events` notes the drops\n  = hint: a faster disk, `--out` on a local file system, or a machine with fewer other loads",
            stats.dropped,
            hilc_runtime::run::flags::RECORD_DROPPED
        );
    }
    text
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
        p.job.method(),
        p.job.step(),
        times.quantile(0.5) * 1e-3,
        times.quantile(0.99) * 1e-3,
        times.max() * 1e-3,
        s.steps as f64 / wall.as_secs_f64().max(1e-9)
    );
    if p.compiled.constraint_count() > 0 {
        text += &format!(
            "\nlargest loop residual ‖g‖: {:.3e}",
            s.max_constraint_error
        );
    }
    if let Some(inv) = &s.inverse {
        text += &format!(
            "\nstatic optimisation: {} steps solved, {} with reserves (largest ‖r‖ {:.3e} N·m), {} at the iteration limit; largest KKT residual {:.3e}",
            inv.solved, inv.with_reserves, inv.max_reserve_norm, inv.iteration_limit, inv.max_kkt
        );
    }
    if let Some(r) = &s.rig {
        text += &format!(
            "\nrig: {} cycles, {} late, {} held, {} saturated, {} rate-limited, {} non-finite commands held back; latency up to {} cycles, round trip up to {:.1} µs",
            r.cycles,
            r.late,
            r.held,
            r.saturated,
            r.rate_limited,
            r.not_finite,
            r.max_latency_ticks,
            r.max_round_trip * 1e6
        );
        if r.deadline_misses > 0 {
            text += &format!(
                "; {} deadlines missed (worst by {:.3} ms)",
                r.deadline_misses,
                r.max_lateness * 1e3
            );
        }
        let l = &r.link;
        let dropped =
            l.bad_crc + l.bad_length + l.wrong_session + l.old_sequence + l.stranger + l.other;
        if dropped > 0 {
            text += &format!(
                "\nrig link: {dropped} packets dropped ({} bad CRC, {} bad length, {} wrong session, {} old, {} from strangers, {} other)",
                l.bad_crc, l.bad_length, l.wrong_session, l.old_sequence, l.stranger, l.other
            );
        }
    }
    if let Some(bytes) = peak_resident_bytes() {
        text += &format!("\npeak resident memory: {:.1} MB", bytes as f64 / 1e6);
    }
    text
}

/// `hilc export RUN.mcap --csv DIR`.
pub fn export(recording: &Path, dir: &Path) -> Result<(), Failure> {
    let stats = export_csv(recording, dir).map_err(|e| {
        Failure::usage(format!(
            "error: cannot export `{}`: {e}",
            recording.display()
        ))
    })?;
    let mut text = format!(
        "wrote {} rows to {} files in {}",
        stats.rows,
        stats.files.len(),
        dir.display()
    );
    if !stats.complete {
        text += "\nnote: the recording was not closed (the run was killed); exported what it holds";
    }
    print_out(&text)
}
