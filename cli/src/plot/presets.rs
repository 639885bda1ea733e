//! Named figures: `--preset NAME` picks channels of a recording by what
//! they are, not by name, so a preset fits every model.

use hilc_runtime::record::Recording;

use super::channels::Channel;

/// A named choice of channels.
#[derive(Clone, Copy, Debug)]
pub struct Preset {
    pub name: &'static str,
    /// What it shows, for `--help` and `--list`.
    pub about: &'static str,
    /// The topic it takes its channels from.
    topic: &'static str,
    /// Only the coordinates of `/state`: not the fields that are another
    /// field's rate or acceleration (`F_rate`, `F_acceleration`).
    coordinates_only: bool,
}

/// Every preset, in the order `--help` lists them.
pub const PRESETS: &[Preset] = &[
    Preset {
        name: "joints",
        about: "the coordinates over time: every free q and measured z̄ of `/state`, not their rates",
        topic: "/state",
        coordinates_only: true,
    },
    Preset {
        name: "reactions",
        about: "the generalised reactions along the measured coordinates (`/reactions`)",
        topic: "/reactions",
        coordinates_only: false,
    },
    Preset {
        name: "loops",
        about: "the loops' multipliers and residuals (`/loops`), one panel per unit",
        topic: "/loops",
        coordinates_only: false,
    },
    Preset {
        name: "outputs",
        about: "every component of every `output` of the model (`/outputs`)",
        topic: "/outputs",
        coordinates_only: false,
    },
    Preset {
        name: "muscles",
        about: "the muscle forces of an inverse run (`/muscle_forces`)",
        topic: "/muscle_forces",
        coordinates_only: false,
    },
    Preset {
        name: "ligaments",
        about: "the ligament forces (`/ligament_forces`)",
        topic: "/ligament_forces",
        coordinates_only: false,
    },
];

/// The preset called `name`.
pub fn named(name: &str) -> Option<&'static Preset> {
    PRESETS.iter().find(|p| p.name == name)
}

impl Preset {
    /// Its channels in `rec`, or `None` when `rec` has not its topic.
    pub fn channels(&self, rec: &Recording) -> Option<Vec<Channel>> {
        let topic = rec.topics.iter().position(|t| t.topic.name == self.topic)?;
        let fields = &rec.topics[topic].topic.fields;
        let derived = |name: &str| {
            ["_rate", "_acceleration"].iter().any(|suffix| {
                name.strip_suffix(suffix)
                    .is_some_and(|base| fields.iter().any(|f| f.name == base))
            })
        };
        let picked: Vec<Channel> = fields
            .iter()
            .enumerate()
            .filter(|(_, f)| !(self.coordinates_only && derived(&f.name)))
            .map(|(field, _)| Channel { topic, field })
            .collect();
        (!picked.is_empty()).then_some(picked)
    }

    /// The topic it needs.
    pub fn topic(&self) -> &'static str {
        self.topic
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hilc_runtime::record::{Topic, TopicData};

    #[test]
    fn joints_are_the_coordinates_without_their_rates() {
        let fields = [
            ("hip_flex", "rad"),
            ("knee_flex", "rad"),
            ("hip_flex_rate", "rad/s"),
            ("knee_flex_rate", "rad/s"),
            ("hip_flex_acceleration", "rad/s^2"),
            ("knee_flex_acceleration", "rad/s^2"),
            ("z1", "m"),
            // a coordinate whose own name ends in `_rate`
            ("flow_rate", "m"),
        ];
        let rec = Recording {
            topics: vec![TopicData {
                topic: Topic::new("/state", fields),
                time_ns: vec![],
                values: vec![],
            }],
            ..Recording::default()
        };
        let picked: Vec<String> = named("joints")
            .and_then(|p| p.channels(&rec))
            .expect("joints")
            .iter()
            .map(|c| c.name(&rec))
            .collect();
        assert_eq!(
            picked,
            [
                "/state.hip_flex",
                "/state.knee_flex",
                "/state.z1",
                "/state.flow_rate"
            ]
        );
        assert!(named("reactions").and_then(|p| p.channels(&rec)).is_none());
    }
}
