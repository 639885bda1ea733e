//! The channels of a recording and how a user names them.
//!
//! A channel is one field of one topic, named `/TOPIC.FIELD`: the name
//! Foxglove's plot panel gives it, and the one `hilc export` gives it — the
//! field `theta` of `/state` is the column `theta [rad]` of `state.csv`, so
//! `state.theta` is accepted too (`rig.forces.x` for `/rig/forces`). A
//! field alone (`theta`) is accepted where only one topic has it, and a
//! topic alone (`/outputs`) stands for all its fields. Neither a topic nor
//! a field name holds a `.`, so the last `.` separates them.

use hilc_lang::diag::edit_distance;
use hilc_runtime::record::Recording;

/// Field `field` of topic `topic` (indices into [`Recording::topics`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Channel {
    pub topic: usize,
    pub field: usize,
}

impl Channel {
    /// `/TOPIC.FIELD`.
    pub fn name(self, rec: &Recording) -> String {
        let topic = &rec.topics[self.topic].topic;
        format!("{}.{}", topic.name, topic.fields[self.field].name)
    }

    /// The recorded unit (SI).
    pub fn unit(self, rec: &Recording) -> &str {
        &rec.topics[self.topic].topic.fields[self.field].unit
    }

    /// Every sample: time in nanoseconds and value, in file order.
    pub fn samples(self, rec: &Recording) -> impl Iterator<Item = (u64, f64)> + '_ {
        rec.topics[self.topic]
            .rows()
            .map(move |(t, row)| (t, row.get(self.field).copied().unwrap_or(f64::NAN)))
    }
}

/// Every channel of `rec`, topic by topic, fields in order.
pub fn all(rec: &Recording) -> impl Iterator<Item = Channel> + '_ {
    rec.topics.iter().enumerate().flat_map(|(topic, data)| {
        (0..data.topic.fields.len()).map(move |field| Channel { topic, field })
    })
}

/// Why a name finds no channel.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum NotFound {
    /// No channel has it; the closest names, best first.
    Missing { closest: Vec<String> },
    /// A field name that several topics have; their channels.
    Ambiguous { candidates: Vec<String> },
}

/// The channels `spelled` names in `rec` (one, or all of a topic's).
pub fn find(rec: &Recording, spelled: &str) -> Result<Vec<Channel>, NotFound> {
    let spelled = spelled.trim();
    let topic_index = |name: &str| {
        let name = format!("/{}", name.trim_start_matches('/').replace('.', "/"));
        rec.topics.iter().position(|t| t.topic.name == name)
    };
    let field_of = |topic: usize, field: &str| {
        rec.topics[topic]
            .topic
            .fields
            .iter()
            .position(|f| f.name == field)
            .map(|field| Channel { topic, field })
    };
    if let Some((topic, field)) = spelled.rsplit_once('.')
        && let Some(t) = topic_index(topic)
        && let Some(channel) = field_of(t, field)
    {
        return Ok(vec![channel]);
    }
    if !spelled.contains('.')
        && let Some(t) = topic_index(spelled)
    {
        let fields = rec.topics[t].topic.fields.len();
        return Ok((0..fields)
            .map(|field| Channel { topic: t, field })
            .collect());
    }
    if !spelled.contains(['.', '/']) {
        let matches: Vec<Channel> = (0..rec.topics.len())
            .filter_map(|t| field_of(t, spelled))
            .collect();
        match matches.len() {
            0 => {}
            1 => return Ok(matches),
            _ => {
                return Err(NotFound::Ambiguous {
                    candidates: matches.iter().map(|c| c.name(rec)).collect(),
                });
            }
        }
    }
    Err(NotFound::Missing {
        closest: closest(rec, spelled, 3),
    })
}

/// The `n` channel names nearest to `spelled` by the checker's edit
/// distance (a swap of neighbours is one edit), compared
/// as a whole name and by field alone; ties in recording order.
pub fn closest(rec: &Recording, spelled: &str, n: usize) -> Vec<String> {
    // A name longer than any channel's says nothing more past this.
    let spelled: String = spelled.chars().take(128).collect();
    let whole = format!("/{}", spelled.trim_start_matches('/'));
    let field = spelled.rsplit('.').next().unwrap_or(&spelled);
    let mut scored: Vec<(usize, usize, String)> = all(rec)
        .enumerate()
        .map(|(order, c)| {
            let name = c.name(rec);
            let own_field = &rec.topics[c.topic].topic.fields[c.field].name;
            let score = edit_distance(&whole, &name).min(edit_distance(field, own_field) + 1);
            (score, order, name)
        })
        .collect();
    scored.sort();
    scored
        .into_iter()
        .take(n)
        .map(|(_, _, name)| name)
        .collect()
}

/// What `--list` prints: every topic with its sample count, then each of
/// its channels with its unit, aligned.
pub fn list(rec: &Recording) -> String {
    let width = all(rec).map(|c| c.name(rec).len()).max().unwrap_or(0);
    let mut text = String::new();
    for (t, data) in rec.topics.iter().enumerate() {
        text += &format!("{} ({} samples)\n", data.topic.name, data.len());
        for field in 0..data.topic.fields.len() {
            let c = Channel { topic: t, field };
            text += &format!("  {:width$}  {}\n", c.name(rec), c.unit(rec));
        }
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use hilc_runtime::record::{Topic, TopicData};

    fn recording() -> Recording {
        let topic = |name: &str, fields: &[(&str, &str)]| TopicData {
            topic: Topic::new(
                name,
                fields.iter().map(|&(n, u)| (n.to_string(), u.to_string())),
            ),
            time_ns: vec![0, 1_000_000],
            values: vec![0.0; 2 * fields.len()],
        };
        Recording {
            topics: vec![
                topic("/state", &[("theta", "rad"), ("theta_rate", "rad/s")]),
                topic("/applied", &[("theta", "N*m")]),
                topic("/outputs", &[("angle", "rad")]),
                topic("/rig/forces", &[("x", "N")]),
            ],
            ..Recording::default()
        }
    }

    fn names(rec: &Recording, found: Result<Vec<Channel>, NotFound>) -> Vec<String> {
        found.expect("found").iter().map(|c| c.name(rec)).collect()
    }

    #[test]
    fn every_spelling_export_and_foxglove_use_names_the_channel() {
        let rec = recording();
        for spelled in [
            "/state.theta_rate",
            "state.theta_rate",
            "theta_rate",
            " /state.theta_rate ",
        ] {
            assert_eq!(
                names(&rec, find(&rec, spelled)),
                ["/state.theta_rate"],
                "{spelled}"
            );
        }
        for spelled in ["/rig/forces.x", "rig.forces.x", "x"] {
            assert_eq!(
                names(&rec, find(&rec, spelled)),
                ["/rig/forces.x"],
                "{spelled}"
            );
        }
        assert_eq!(
            names(&rec, find(&rec, "/state")),
            ["/state.theta", "/state.theta_rate"]
        );
        assert_eq!(names(&rec, find(&rec, "outputs")), ["/outputs.angle"]);
    }

    #[test]
    fn a_field_of_two_topics_is_ambiguous_and_a_typo_gets_the_nearest() {
        let rec = recording();
        assert_eq!(
            find(&rec, "theta"),
            Err(NotFound::Ambiguous {
                candidates: vec!["/state.theta".into(), "/applied.theta".into()]
            })
        );
        let Err(NotFound::Missing { closest }) = find(&rec, "/state.thetaa") else {
            panic!("a typo is missing")
        };
        assert_eq!(closest[0], "/state.theta");
        let Err(NotFound::Missing { closest }) = find(&rec, "angel") else {
            panic!("a typo is missing")
        };
        assert_eq!(closest[0], "/outputs.angle");
    }
}
