//! The faults of a soak, drawn from its seed: what, when, on which joint, for how long.
//! Pure: one seed gives one plan on every machine.

use plant::actuation::SplitMix64;
use serde::{Deserialize, Serialize};

/// A kind of fault the soak injects.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    PartialOrd,
    Ord,
    Hash,
    Serialize,
    Deserialize,
    clap::ValueEnum,
)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// `kill -9` of the joint's controller in charge
    KillActive,
    /// SIGSTOP of the controller in charge, SIGCONT after the fault's length (shorter
    /// and longer than the hold)
    StopActive,
    /// `kill -9` of the joint's standby
    KillStandby,
    /// SIGSTOP of the standby, SIGCONT after the fault's length
    StopStandby,
    /// A swap to the law in charge (its default gains)
    SwapSameLaw,
    /// A swap to the other voltage law, (24) ↔ (33)
    SwapCrossLaw,
    /// A swap request with a gain of 1e300 (sent raw, past the client's own checks)
    SwapHostileGains,
    /// A swap request naming a file that is not executable (sent raw)
    SwapNotExecutable,
    /// A process of the same user publishing forged commands for the joint
    Rogue,
    /// A process spinning on the chain's core at normal priority
    CpuHog,
    /// SIGSTOP of the plant, SIGCONT after the fault's length (within `--miss-limit`)
    PlantStall,
}

impl FaultKind {
    /// Every kind, in table order.
    pub const ALL: [FaultKind; 11] = [
        FaultKind::KillActive,
        FaultKind::StopActive,
        FaultKind::KillStandby,
        FaultKind::StopStandby,
        FaultKind::SwapSameLaw,
        FaultKind::SwapCrossLaw,
        FaultKind::SwapHostileGains,
        FaultKind::SwapNotExecutable,
        FaultKind::Rogue,
        FaultKind::CpuHog,
        FaultKind::PlantStall,
    ];

    /// Its name (as in the table and `soak.json`).
    pub fn name(self) -> &'static str {
        match self {
            FaultKind::KillActive => "kill -9 in charge",
            FaultKind::StopActive => "SIGSTOP in charge",
            FaultKind::KillStandby => "kill -9 standby",
            FaultKind::StopStandby => "SIGSTOP standby",
            FaultKind::SwapSameLaw => "swap same-law",
            FaultKind::SwapCrossLaw => "swap cross-law",
            FaultKind::SwapHostileGains => "swap hostile gains",
            FaultKind::SwapNotExecutable => "swap non-executable",
            FaultKind::Rogue => "rogue publisher",
            FaultKind::CpuHog => "CPU hog",
            FaultKind::PlantStall => "plant stall",
        }
    }

    /// Whether it is a swap request (answered by the supervisor).
    pub fn is_swap(self) -> bool {
        matches!(
            self,
            FaultKind::SwapSameLaw
                | FaultKind::SwapCrossLaw
                | FaultKind::SwapHostileGains
                | FaultKind::SwapNotExecutable
        )
    }

    /// Whether the stack must refuse it.
    pub fn is_hostile(self) -> bool {
        matches!(
            self,
            FaultKind::SwapHostileGains | FaultKind::SwapNotExecutable
        )
    }

    /// The range its length is drawn from [ms] (0: instantaneous), for a run whose
    /// hold lasts `hold_ms` and whose plant watch trips after `miss_limit_ms`.
    fn length_range_ms(self, hold_ms: f64, miss_limit_ms: f64) -> (f64, f64) {
        match self {
            // Half the hold (the standby answers, the controller comes back) to three
            // holds (declared failed and killed).
            FaultKind::StopActive => (0.5 * hold_ms, 3.0 * hold_ms),
            // Well within the 3 s after which a silent shadow is abandoned.
            FaultKind::StopStandby => (50.0, 800.0),
            FaultKind::Rogue => (200.0, 1000.0),
            FaultKind::CpuHog => (100.0, 800.0),
            // 15 to 40 % of the plant watch, at most 3 to 8 ms: a stall, not a dead
            // plant.
            FaultKind::PlantStall => {
                let watch_ms = miss_limit_ms.min(20.0);
                (0.15 * watch_ms, 0.4 * watch_ms)
            }
            _ => (0.0, 0.0),
        }
    }
}

/// One planned fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Fault {
    /// When, after the run's state 0 [s]
    pub at_s: f64,
    /// What
    pub kind: FaultKind,
    /// On which joint (for the plant stall and the hog: none in particular)
    pub joint: usize,
    /// How long it lasts [ms] (0: instantaneous)
    pub length_ms: f64,
}

/// What a plan is drawn for.
#[derive(Debug, Clone)]
pub struct PlanParams {
    /// The run's length [s]
    pub duration_s: f64,
    /// Joints of the arm
    pub joints: usize,
    /// Faults per minute, on average
    pub faults_per_minute: f64,
    /// The hold (`--hold-periods` at the rate) [ms]
    pub hold_ms: f64,
    /// The plant watch (`--miss-limit` at the rate) [ms]
    pub miss_limit_ms: f64,
    /// Kinds left out (`--without`)
    pub without: Vec<FaultKind>,
}

/// No fault in the first second (the stack warms up) nor in the last two (their
/// declarations must reach the recording before the end).
pub const QUIET_START_S: f64 = 1.0;
/// See [`QUIET_START_S`].
pub const QUIET_END_S: f64 = 2.0;

/// The faults of a soak: gaps drawn uniformly in ½–1½ × the mean gap; kinds dealt
/// from a shuffled deck of every kind (less those `without`), so each comes once in
/// every 11 faults; joints and lengths drawn uniformly.
pub fn plan(seed: u64, p: &PlanParams) -> Vec<Fault> {
    let mut rng = SplitMix64::new(seed);
    let mean_gap_s = 60.0 / p.faults_per_minute.max(1e-6);
    let end_s = p.duration_s - QUIET_END_S;
    let mut deck: Vec<FaultKind> = Vec::new();
    let mut out = Vec::new();
    let mut t = QUIET_START_S + mean_gap_s * rng.next_f64();
    while t < end_s {
        if deck.is_empty() {
            deck = FaultKind::ALL.to_vec();
            deck.retain(|k| !p.without.contains(k));
            if deck.is_empty() {
                return out;
            }
            // Fisher–Yates.
            for i in (1..deck.len()).rev() {
                let k = (rng.next_u64() % (i as u64 + 1)) as usize;
                deck.swap(i, k);
            }
        }
        let kind = deck.pop().expect("refilled above");
        let joint = (rng.next_u64() % p.joints.max(1) as u64) as usize;
        let (lo, hi) = kind.length_range_ms(p.hold_ms, p.miss_limit_ms);
        let length_ms = lo + (hi - lo) * rng.next_f64();
        out.push(Fault {
            at_s: t,
            kind,
            joint,
            length_ms,
        });
        t += mean_gap_s * (0.5 + rng.next_f64());
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> PlanParams {
        PlanParams {
            duration_s: 600.0,
            joints: 2,
            faults_per_minute: 40.0,
            hold_ms: 20.0,
            miss_limit_ms: 20.0,
            without: Vec::new(),
        }
    }

    #[test]
    fn kinds_left_out_never_come_and_the_rest_keep_their_deck() {
        let p = PlanParams {
            without: vec![FaultKind::CpuHog, FaultKind::Rogue],
            ..params()
        };
        let a = plan(7, &p);
        assert!(a.iter().all(|f| !p.without.contains(&f.kind)));
        for block in a.chunks_exact(9) {
            let mut kinds: Vec<_> = block.iter().map(|f| f.kind).collect();
            kinds.sort();
            kinds.dedup();
            assert_eq!(kinds.len(), 9);
        }
        let none = PlanParams {
            without: FaultKind::ALL.to_vec(),
            ..params()
        };
        assert!(plan(7, &none).is_empty());
    }

    #[test]
    fn one_seed_one_plan_and_every_kind_in_every_eleven() {
        let a = plan(7, &params());
        assert_eq!(a, plan(7, &params()));
        assert_ne!(a, plan(8, &params()));
        // 600 s at 40 a minute, less the quiet ends: about 398.
        assert!((380..=420).contains(&a.len()), "{}", a.len());
        for block in a.chunks_exact(FaultKind::ALL.len()) {
            let mut kinds: Vec<_> = block.iter().map(|f| f.kind).collect();
            kinds.sort();
            assert_eq!(kinds, FaultKind::ALL.to_vec());
        }
        for w in a.windows(2) {
            let gap = w[1].at_s - w[0].at_s;
            assert!((0.75..=2.25).contains(&gap), "gap {gap}");
        }
        assert!(a[0].at_s >= QUIET_START_S);
        assert!(a.last().unwrap().at_s < 600.0 - QUIET_END_S);
        for f in &a {
            assert!(f.joint < 2);
            match f.kind {
                FaultKind::PlantStall => assert!((3.0..=8.0).contains(&f.length_ms)),
                FaultKind::StopActive => assert!((10.0..=60.0).contains(&f.length_ms)),
                FaultKind::KillActive | FaultKind::SwapSameLaw => assert_eq!(f.length_ms, 0.0),
                _ => {}
            }
        }
    }
}
