//! Latency distributions of a run, built by the supervisor from the timestamps every hop
//! writes into the messages: hdrhistograms at nanosecond resolution, 3 significant digits,
//! with fixed bounds (1 ns … 60 s) so recording never allocates.
//!
//! Hops, per period k:
//! - `plant_wake_late`: plant wake-up − its absolute deadline (realtime)
//! - `plant_period`: plant wake-up k − wake-up k−1 (realtime)
//! - `state_to_controller[j]`: state published → controller j received it
//! - `controller_compute[j]`: controller j's law step
//! - `controller_to_supervisor[j]`: controller j published → supervisor received
//! - `supervisor_to_plant`: supervisor published the plant command → plant received it
//! - `loop`: state k published → the plant received the command answering k

use hdrhistogram::serialization::interval_log::{IntervalLogWriterBuilder, Tag};
use hdrhistogram::serialization::V2Serializer;
use hdrhistogram::Histogram;
use serde::Serialize;
use std::path::Path;

/// Highest trackable value [ns].
pub const MAX_NS: u64 = 60_000_000_000;

/// One named distribution.
#[derive(Debug, Clone)]
pub struct Hop {
    /// Hop name (with `[j]` for per-joint hops)
    pub name: String,
    /// Values [ns]
    pub hist: Histogram<u64>,
}

impl Hop {
    /// An empty distribution named `name`.
    pub fn new(name: impl Into<String>) -> Self {
        Hop {
            name: name.into(),
            hist: Histogram::new_with_bounds(1, MAX_NS, 3).expect("valid histogram bounds"),
        }
    }

    /// Records `ns` (saturating at the bounds). Allocation-free.
    pub fn record(&mut self, ns: u64) {
        self.hist.saturating_record(ns.max(1));
    }

    /// The summary row.
    pub fn summary(&self) -> Summary {
        let h = &self.hist;
        let us = |v: u64| v as f64 / 1000.0;
        let q = |p: f64| {
            if h.is_empty() {
                0.0
            } else {
                us(h.value_at_quantile(p))
            }
        };
        Summary {
            hop: self.name.clone(),
            count: h.len(),
            min_us: if h.is_empty() { 0.0 } else { us(h.min()) },
            p50_us: q(0.50),
            p90_us: q(0.90),
            p99_us: q(0.99),
            p999_us: q(0.999),
            p9999_us: q(0.9999),
            max_us: if h.is_empty() { 0.0 } else { us(h.max()) },
        }
    }
}

/// count, min, p50, p90, p99, p99.9, p99.99, max of one hop [µs].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Summary {
    /// Hop name
    pub hop: String,
    /// Samples
    pub count: u64,
    /// Minimum [µs]
    pub min_us: f64,
    /// Median [µs]
    pub p50_us: f64,
    /// 90th percentile [µs]
    pub p90_us: f64,
    /// 99th percentile [µs]
    pub p99_us: f64,
    /// 99.9th percentile [µs]
    pub p999_us: f64,
    /// 99.99th percentile [µs]
    pub p9999_us: f64,
    /// Maximum [µs]
    pub max_us: f64,
}

/// A hop of one period, by name; [`HopId::index`] is its place in a telemetry
/// snapshot ([`wire::messages::hop_name`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HopId {
    /// Plant wake-up lateness
    WakeLate,
    /// Plant period
    Period,
    /// Supervisor published → plant received
    SupervisorToPlant,
    /// State published → plant received the answering command
    Loop,
    /// State published → controller j received
    StateToController(usize),
    /// Controller j's compute time
    Compute(usize),
    /// Controller j published → supervisor received
    ControllerToSupervisor(usize),
}

impl HopId {
    /// The hop's index in [`wire::messages::Telemetry`]'s arrays.
    pub const fn index(self) -> usize {
        use wire::messages::HOP_PER_JOINT as J;
        match self {
            HopId::WakeLate => 0,
            HopId::Period => 1,
            HopId::SupervisorToPlant => 2,
            HopId::Loop => 3,
            HopId::StateToController(j) => J + 3 * j,
            HopId::Compute(j) => J + 3 * j + 1,
            HopId::ControllerToSupervisor(j) => J + 3 * j + 2,
        }
    }
}

/// Every hop of a run.
#[derive(Debug, Clone)]
pub struct Latency {
    /// Plant wake-up lateness
    pub wake_late: Hop,
    /// Plant period
    pub period: Hop,
    /// State published → controller received, per joint
    pub state_to_controller: Vec<Hop>,
    /// Controller compute time, per joint
    pub compute: Vec<Hop>,
    /// Controller published → supervisor received, per joint
    pub controller_to_supervisor: Vec<Hop>,
    /// Supervisor published → plant received
    pub supervisor_to_plant: Hop,
    /// State published → plant received the answering command
    pub loop_: Hop,
}

impl Latency {
    /// Empty histograms for `joints` joints.
    pub fn new(joints: usize) -> Self {
        let per = |name: &str| {
            (0..joints)
                .map(|j| Hop::new(format!("{name}[{j}]")))
                .collect()
        };
        Latency {
            wake_late: Hop::new("plant_wake_late"),
            period: Hop::new("plant_period"),
            state_to_controller: per("state_to_controller"),
            compute: per("controller_compute"),
            controller_to_supervisor: per("controller_to_supervisor"),
            supervisor_to_plant: Hop::new("supervisor_to_plant"),
            loop_: Hop::new("loop"),
        }
    }

    /// The histogram of `hop` (`None`: a joint this run does not have).
    pub fn hop_mut(&mut self, hop: HopId) -> Option<&mut Hop> {
        match hop {
            HopId::WakeLate => Some(&mut self.wake_late),
            HopId::Period => Some(&mut self.period),
            HopId::SupervisorToPlant => Some(&mut self.supervisor_to_plant),
            HopId::Loop => Some(&mut self.loop_),
            HopId::StateToController(j) => self.state_to_controller.get_mut(j),
            HopId::Compute(j) => self.compute.get_mut(j),
            HopId::ControllerToSupervisor(j) => self.controller_to_supervisor.get_mut(j),
        }
    }

    /// Every hop, in table order.
    pub fn hops(&self) -> Vec<&Hop> {
        let mut v = vec![&self.wake_late, &self.period];
        v.extend(self.state_to_controller.iter());
        v.extend(self.compute.iter());
        v.extend(self.controller_to_supervisor.iter());
        v.push(&self.supervisor_to_plant);
        v.push(&self.loop_);
        v
    }

    /// Summary rows of every hop.
    pub fn summaries(&self) -> Vec<Summary> {
        self.hops().iter().map(|h| h.summary()).collect()
    }

    /// Writes every histogram, tagged with its hop name, in the HdrHistogram interval-log
    /// format (readable by HdrHistogram's `HistogramLogProcessor` and friends).
    pub fn write_log(&self, path: &Path, duration_s: f64) -> anyhow::Result<()> {
        let mut out = Vec::new();
        let mut ser = V2Serializer::new();
        {
            let mut log = IntervalLogWriterBuilder::new()
                .add_comment("edrm-stack latency histograms [ns], one tagged interval per hop")
                .begin_log_with(&mut out, &mut ser)?;
            for hop in self.hops() {
                let tag = hop.name.replace(['[', ']'], "_");
                log.write_histogram(
                    &hop.hist,
                    std::time::Duration::ZERO,
                    std::time::Duration::from_secs_f64(duration_s),
                    Tag::new(&tag),
                )
                .map_err(|e| anyhow::anyhow!("encoding histogram {tag}: {e:?}"))?;
            }
        }
        std::fs::write(path, out)?;
        Ok(())
    }
}

/// The summary table as printed.
pub fn table(rows: &[Summary]) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<30} {:>8} {:>9} {:>9} {:>9} {:>9} {:>9} {:>9}",
        "hop [µs]", "count", "min", "p50", "p90", "p99", "p99.9", "max"
    );
    for r in rows {
        let _ = writeln!(
            s,
            "{:<30} {:>8} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1} {:>9.1}",
            r.hop, r.count, r.min_us, r.p50_us, r.p90_us, r.p99_us, r.p999_us, r.max_us
        );
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summary_reports_percentiles_in_microseconds() {
        let mut h = Hop::new("x");
        for v in 1..=1000u64 {
            h.record(v * 1000); // 1 µs … 1000 µs
        }
        let s = h.summary();
        assert_eq!(s.count, 1000);
        assert!((s.p50_us - 500.0).abs() <= 0.5, "{}", s.p50_us);
        assert!((s.p99_us - 990.0).abs() <= 1.0, "{}", s.p99_us);
        assert!((s.max_us - 1000.0).abs() <= 1.0);
        assert!((s.min_us - 1.0).abs() < 0.01);
    }

    #[test]
    fn hop_ids_name_the_histograms_the_telemetry_names() {
        let mut l = Latency::new(3);
        let mut ids = vec![
            HopId::WakeLate,
            HopId::Period,
            HopId::SupervisorToPlant,
            HopId::Loop,
        ];
        for j in 0..3 {
            ids.extend([
                HopId::StateToController(j),
                HopId::Compute(j),
                HopId::ControllerToSupervisor(j),
            ]);
        }
        for (i, id) in ids.into_iter().enumerate() {
            assert_eq!(id.index(), i);
            let name = l.hop_mut(id).unwrap().name.clone();
            assert_eq!(name, wire::messages::hop_name(i));
        }
        assert!(l.hop_mut(HopId::Compute(3)).is_none());
    }

    #[test]
    fn interval_log_round_trips_through_the_hdrhistogram_reader() {
        use hdrhistogram::serialization::interval_log::{IntervalLogIterator, LogEntry};
        let mut l = Latency::new(2);
        l.loop_.record(42_000);
        l.compute[1].record(7_000);
        let dir = std::env::temp_dir().join(format!("edrm-hlog-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("latency.hlog");
        l.write_log(&path, 1.0).unwrap();
        let bytes = std::fs::read(&path).unwrap();
        let tags: Vec<String> = IntervalLogIterator::new(&bytes)
            .filter_map(|e| match e {
                Ok(LogEntry::Interval(h)) => h.tag().map(|t| t.as_str().to_string()),
                _ => None,
            })
            .collect();
        let _ = std::fs::remove_dir_all(&dir);
        assert_eq!(tags.len(), l.hops().len());
        assert!(
            tags.contains(&"loop".to_string())
                && tags.contains(&"controller_compute_1_".to_string())
        );
    }
}
