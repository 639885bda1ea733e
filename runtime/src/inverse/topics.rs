//! The topics an inverse run records and their ids.

use crate::optimize::MuscleStatus;
use crate::record::{Topic, TopicId, field_name};
use crate::rig::RigSetup;
use crate::run::ChannelUnits;
use crate::run::topics::{
    RigTopics, TopicList, loops_topic, outputs_topic, per_free_coordinate, reactions_topic,
    state_topic, status_fields,
};
use hilc_compiler::CompiledModel;

/// The ids of an inverse run's topics ([`topics`]); `None` for a topic the
/// model has nothing for.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct InverseTopics {
    pub state: TopicId,
    pub net_torques: TopicId,
    pub muscle_torques: TopicId,
    pub activations: TopicId,
    pub muscle_forces: TopicId,
    pub reserves: TopicId,
    pub ligament_forces: Option<TopicId>,
    pub reactions: Option<TopicId>,
    pub loops: Option<TopicId>,
    pub outputs: Option<TopicId>,
    pub status: TopicId,
    pub rig: Option<RigTopics>,
}

/// The topics an inverse run records, in [`TopicId`] order, with their ids
/// (the fields are those of [`crate::forward::topics`] where the names
/// agree):
///
/// - `/state`: q, q̇, q̈, z̄ as in a forward run;
/// - `/net_torques`: τ_needed, the generalised force the motion needs
///   (`N*m` or `N`); `/muscle_torques`: τm;
/// - `/activations` and `/muscle_forces`: one field per muscle;
/// - `/reserves`: the reserve actuators' torques, zero unless the step was
///   infeasible;
/// - `/ligament_forces`, when the model has ligaments;
/// - `/reactions`: f^r along each measured coordinate, muscles and loops
///   included;
/// - `/loops`, when the model has loops: λc and the motion's residual g per
///   constraint row;
/// - `/outputs`;
/// - `/status`: `step_time`, `constraint_error` (‖g‖ of the motion),
///   `flags` ([`crate::run::flags`]), `solver` ([`status_code`]),
///   `kkt_residual`, `iterations`, `reserve_norm`;
/// - with `rig`, `/rig` and `/rig_sequence` ([`RigTopics`]).
pub fn topics(
    model: &CompiledModel,
    units: &ChannelUnits,
    rig: Option<&RigSetup>,
) -> (Vec<Topic>, InverseTopics) {
    let names = model.names();
    let per_muscle = |name: &str, unit: &str| {
        let fields = names
            .muscles
            .iter()
            .map(|m| (field_name(m), unit.to_string()));
        Topic::new(name, fields)
    };
    let ligaments = (!names.ligaments.is_empty()).then(|| {
        let fields = names.ligaments.iter().map(|l| (field_name(l), "N"));
        Topic::new("/ligament_forces", fields)
    });
    let mut status = status_fields(model, units);
    for (n, u) in [
        ("solver", "1"),
        ("kkt_residual", "1"),
        ("iterations", "1"),
        ("reserve_norm", "N*m"),
    ] {
        status.push((n.to_string(), u.to_string()));
    }
    let mut list = TopicList::new();
    let ids = InverseTopics {
        state: list.add(state_topic(model, units)),
        net_torques: list.add(per_free_coordinate("/net_torques", model, units)),
        muscle_torques: list.add(per_free_coordinate("/muscle_torques", model, units)),
        activations: list.add(per_muscle("/activations", "1")),
        muscle_forces: list.add(per_muscle("/muscle_forces", "N")),
        reserves: list.add(per_free_coordinate("/reserves", model, units)),
        ligament_forces: list.add_some(ligaments),
        reactions: list.add_some(reactions_topic(model, units)),
        loops: list.add_some(loops_topic(model, units)),
        outputs: list.add_some(outputs_topic(model)),
        status: list.add(Topic::new("/status", status)),
        rig: rig.map(|setup| RigTopics::add(&mut list, setup)),
    };
    (list.into_topics(), ids)
}

/// Solver status codes of the `/status` topic's `solver` field.
pub fn status_code(status: MuscleStatus) -> f64 {
    match status {
        MuscleStatus::Solved => 0.0,
        MuscleStatus::InfeasibleWithReserves => 1.0,
        MuscleStatus::IterationLimit => 2.0,
        MuscleStatus::NumericalFailure => 3.0,
    }
}
