//! The topics a forward run records and their ids.

use crate::record::{Topic, TopicId};
use crate::rig::RigSetup;
use crate::run::ChannelUnits;
use crate::run::topics::{
    RigTopics, TopicList, loops_topic, outputs_topic, per_free_coordinate, reactions_topic,
    state_topic, status_fields,
};
use hilc_compiler::CompiledModel;

/// The ids of a forward run's topics ([`topics`]); `None` for a topic the
/// model has nothing for.
#[derive(Copy, Clone, Debug, PartialEq, Eq)]
pub struct ForwardTopics {
    pub state: TopicId,
    pub applied: TopicId,
    pub reactions: Option<TopicId>,
    pub outputs: Option<TopicId>,
    pub loops: Option<TopicId>,
    pub status: TopicId,
    pub rig: Option<RigTopics>,
}

/// The topics a forward run records, in [`TopicId`] order, with their ids:
///
/// - `/state`: every q, q̇, q̈ (free coordinates, `rad`/`m` and their
///   rates), then z̄;
/// - `/applied`: the generalised forces applied from outside along each
///   free coordinate — the torques τ̄f a rig measures and feeds back; zero
///   without one (N·m or N);
/// - `/reactions`: the generalised force along each measured coordinate,
///   when there are any;
/// - `/outputs`: every component of every `output`, when there are any;
/// - `/loops`, when the model has loops: the multiplier
///   `lambda_<loop>_<row>` of each constraint row, in `N` (a `hold
///   translate`) or `N*m` (a `hold rotate`), then each row's residual
///   `residual_<loop>_<row>` in `m` or `rad` (see [`ChannelUnits::loops`]);
/// - `/status`: `step_time`, `constraint_error`, `flags`
///   ([`crate::run::flags`]);
/// - with `rig`, `/rig` and `/rig_sequence` ([`RigTopics`]).
///
/// The record of step k, at t_k, holds the state evaluated at t_k: q, q̇,
/// the q̈ of that evaluation, z̄, τ̄f, f^r, outputs, λ and g at that state.
/// Its `step_time` is the compute time of the step that produced this
/// state, k−1 → k: the rig exchange, the evaluation at t_(k−1), its
/// outputs and records (less any wait of an offline run for the writer),
/// the integration and projection to t_k — only known once that step is
/// over, so it is 0 in the record at t_0. `constraint_error` is ‖g‖ at
/// t_k after the projection, over all rows in their own units
/// ([`crate::run::topics`]).
pub fn topics(
    model: &CompiledModel,
    units: &ChannelUnits,
    rig: Option<&RigSetup>,
) -> (Vec<Topic>, ForwardTopics) {
    let mut list = TopicList::new();
    let ids = ForwardTopics {
        state: list.add(state_topic(model, units)),
        applied: list.add(per_free_coordinate("/applied", model, units)),
        reactions: list.add_some(reactions_topic(model, units)),
        outputs: list.add_some(outputs_topic(model)),
        loops: list.add_some(loops_topic(model, units)),
        status: list.add(Topic::new("/status", status_fields(model, units))),
        rig: rig.map(|setup| RigTopics::add(&mut list, setup)),
    };
    (list.into_topics(), ids)
}
