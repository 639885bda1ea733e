//! The exchange a scenario's rig block describes (channels, limits, the
//! dislocation threshold, the parameters a simulated rig takes) and the
//! rig `--rig` opens for it.

use crate::motion::diagnostic;
use crate::scenario::{Prepared, constant, unit_of};
use crate::{Failure, LoadedModel};
use hilc_lang::diag::{Diagnostic, codes};
use hilc_lang::model::Value;
use hilc_runtime::rig::coupling::{Coupling, Limits, RigBinding, Sequence};
use hilc_runtime::rig::protocol::Key;
use hilc_runtime::rig::sim::{self, SimKind, SimOptions};
use hilc_runtime::rig::udp::{UdpRig, UdpRigOptions};
use hilc_runtime::rig::{Channel, Rig, RigSetup};

/// The rig a scenario names, mapped onto the exchange.
pub struct RigPlan {
    /// The rig block's name (`thr`, …).
    pub name: String,
    pub binding: RigBinding,
    /// The model's parameters a simulated rig may take (SI), by name.
    pub params: Vec<(String, f64)>,
}

/// The exchange a model's rig block describes.
pub(crate) fn rig_plan(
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
    // The checker made each a positive constant of its limit's dimension.
    for &(limit, value) in &rig.limits {
        let v = constant(model, value)?.scalar();
        limits.set(limit.name(), v).map_err(|e| {
            diagnostic(
                loaded,
                Diagnostic::error(
                    codes::RANGE,
                    model.exprs.span(value),
                    format!("rig `{}`: {e}", rig.name),
                )
                .label("this limit"),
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
pub enum RigChoice {
    /// The model alone: z̄ = 0, τ̄f = 0.
    None,
    /// A simulated rig in this process.
    Sim(Option<SimKind>),
    /// A rig across the UDP protocol.
    Udp(std::net::SocketAddr),
}

impl RigChoice {
    /// Reads `--rig`: `none`, `sim`, `sim:KIND` or `udp://HOST:PORT`.
    pub fn parse(rig: &str) -> Result<RigChoice, Failure> {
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
}

/// The rig `hilc run` uses by default: the simulated rig the scenario's rig
/// block names, seed 0 (`None` for a scenario without a rig).
pub fn default_coupling(prepared: &Prepared) -> Result<Option<Coupling>, Failure> {
    open_rig(prepared, RigChoice::Sim(None), 0, &[], None)
}

/// Opens the scenario's rig as `--rig` asks (`None`: run the model alone).
pub fn open_rig(
    prepared: &Prepared,
    choice: RigChoice,
    seed: u64,
    rig_sets: &[(String, f64)],
    key: Option<&Key>,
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
            Box::new(UdpRig::new(
                addr,
                UdpRigOptions {
                    key: key.cloned(),
                    ..UdpRigOptions::default()
                },
            ))
        }
    };
    let f = prepared.compiled.free_count();
    let bz = prepared.compiled.names().measured_coords.len();
    let name = rig.name();
    Coupling::connect(rig, binding, f, bz)
        .map(Some)
        .map_err(|e| Failure::usage(format!("error: cannot connect to the rig `{name}`: {e}")))
}

#[cfg(test)]
mod tests {
    use hilc_lang::model::RigLimit;
    use hilc_runtime::rig::coupling::Limits;

    /// The checker's catalogue of rig limits is the runtime's.
    #[test]
    fn rig_limit_names_are_the_runtimes() {
        let checked: Vec<&str> = RigLimit::ALL.iter().map(|l| l.name()).collect();
        assert_eq!(checked, Limits::NAMES);
        let mut limits = Limits::default();
        for l in RigLimit::ALL {
            assert!(limits.set(l.name(), 1.0).is_ok(), "{}", l.name());
        }
    }
}
