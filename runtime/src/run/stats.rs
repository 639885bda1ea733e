//! The statistics of a run's steps: compute times in histograms, by
//! whether a step recorded, and the moments they are measured between.

use super::RecordSteps;
use crate::record::RecordSink;
use std::time::{Duration, Instant};

/// A distribution of step compute times in a fixed log-spaced histogram
/// (no allocation while recording): 200 buckets per decade from 10 ns to
/// 10 s, so a quantile is known to within ±0.6 % (fine enough to tell a
/// 5 % change of a p99 from none).
#[derive(Clone, Debug)]
pub struct StepTimes {
    buckets: [u64; StepTimes::BUCKETS],
    count: u64,
    max_ns: f64,
}

impl Default for StepTimes {
    fn default() -> StepTimes {
        StepTimes {
            buckets: [0; StepTimes::BUCKETS],
            count: 0,
            max_ns: 0.0,
        }
    }
}

impl StepTimes {
    const PER_DECADE: f64 = 200.0;
    const BUCKETS: usize = 1800;

    /// Adds one step time, ns.
    pub fn add(&mut self, ns: f64) {
        let k = if ns <= 10.0 {
            0.0
        } else {
            ((ns / 10.0).log10() * Self::PER_DECADE).floor()
        };
        self.buckets[(k as usize).min(Self::BUCKETS - 1)] += 1;
        self.count += 1;
        self.max_ns = self.max_ns.max(ns);
    }

    /// The `p`-quantile (0..1), ns: the geometric middle of its bucket.
    pub fn quantile(&self, p: f64) -> f64 {
        let target = (p * self.count as f64).ceil().max(1.0) as u64;
        let mut seen = 0;
        for (k, n) in self.buckets.iter().enumerate() {
            seen += n;
            if seen >= target {
                return (10.0 * 10f64.powf((k as f64 + 0.5) / Self::PER_DECADE)).min(self.max_ns);
            }
        }
        self.max_ns
    }

    pub fn max(&self) -> f64 {
        self.max_ns
    }

    pub fn count(&self) -> u64 {
        self.count
    }
}

/// The compute times of a run's steps, as [`super::RunSummary`] reports
/// them, and the last one (the next record's `step_time`).
#[derive(Clone, Debug, Default)]
pub(crate) struct StepStats {
    pub(crate) all: StepTimes,
    pub(crate) unrecorded: StepTimes,
    pub(crate) recorded: StepTimes,
    pub(crate) less_recording: StepTimes,
    /// The compute time of the last step, ns (0 before the first).
    pub(crate) last_ns: f64,
}

impl StepStats {
    /// Adds step `k` (0 for the first), which took `ns` of compute time,
    /// `recording_ns` of it its own recording work when timed. `recording`:
    /// the run has a recording; `steps`: which of its steps record.
    pub(crate) fn add(
        &mut self,
        k: u64,
        ns: f64,
        recording_ns: Option<f64>,
        recording: bool,
        steps: RecordSteps,
    ) {
        self.last_ns = ns;
        self.all.add(ns);
        // Compared, the steps that record or not as the step before.
        let record = steps.records(k);
        let settled = recording && steps.settled(k);
        if settled && !record {
            self.unrecorded.add(ns);
        }
        if settled && record {
            self.recorded.add(ns);
        }
        if let Some(took) = recording_ns.filter(|_| settled && record) {
            self.less_recording.add(ns - took);
        }
    }
}

/// A moment of a step, with the time the sink's pushes had waited for the
/// writer by then (an offline run's waits are left out of compute times).
#[derive(Clone, Copy)]
pub(crate) struct Mark {
    at: Instant,
    waited: Duration,
}

impl Mark {
    pub(crate) fn now(sink: Option<&RecordSink>) -> Mark {
        Mark {
            at: Instant::now(),
            waited: sink.map_or(Duration::ZERO, RecordSink::waited),
        }
    }

    /// The compute time from `self` to `later`: the time between, less
    /// the waits for the writer.
    pub(crate) fn until(self, later: Mark) -> Duration {
        later
            .at
            .saturating_duration_since(self.at)
            .saturating_sub(later.waited.saturating_sub(self.waited))
    }
}

#[cfg(test)]
mod tests {
    use super::StepTimes;

    #[test]
    fn quantiles_of_the_step_time_histogram() {
        let mut h = StepTimes::default();
        for k in 1..=1000 {
            h.add(f64::from(k) * 10.0); // 10 ns … 10 µs, uniform
        }
        for (p, exact) in [(0.5, 5000.0), (0.99, 9900.0), (0.01, 100.0)] {
            let q = h.quantile(p);
            assert!((q / exact - 1.0).abs() < 0.007, "p{p}: {q} vs {exact}");
        }
        assert_eq!(h.max(), 10_000.0);
        assert_eq!(h.count(), 1000);
        assert_eq!(StepTimes::default().quantile(0.5), 0.0);
    }
}
