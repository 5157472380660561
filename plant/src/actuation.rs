//! When a command acts on the arm.
//!
//! The paper's sampled loop (and this stack's default) holds command k over the whole
//! period [t_k, t_{k+1}) that it answers: the loop's latency does not reach the arm as
//! long as the command arrives before the next tick. On hardware a motor gets a new
//! voltage when it arrives and keeps the old one until then. Here a period's input is a
//! short list of [`Pieces`]: the input in force at the tick, then each command from the
//! instant it arrives. [`crate::Plant::step_pieces`] integrates them in turn; one piece
//! from the tick is exactly [`crate::Plant::step`].
//!
//! [`DelayLine`] decides the pieces when the arrival instants are emulated (lockstep and
//! `simulate`): command k, computed from state k, arrives `d_k` after t_k. A command
//! that arrives after a newer one is stale and is dropped, as the supervisor's gate
//! does; with [`Late::Drop`] one that arrives after the next tick is dropped too, as the
//! realtime plant does (the previous input is held).

use ::model::JVec;
use edrm_config::config::LatencyEmulation;
use std::path::Path;

/// Most pieces a period is cut into (the input at the tick and up to
/// `MAX_PIECES − 1` arrivals); arrivals beyond that in one period take the last piece's
/// place (the newest wins).
pub const MAX_PIECES: usize = 8;

/// One period's input, piecewise constant: `u[i]` from `from_s[i]` (seconds after the
/// tick, increasing, the first 0) to the next piece or the period's end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pieces {
    n: usize,
    from_s: [f64; MAX_PIECES],
    u: [JVec; MAX_PIECES],
}

impl Pieces {
    /// `u` over the whole period (the zero-order hold).
    pub fn held(u: &JVec) -> Self {
        let mut p = Pieces {
            n: 1,
            from_s: [0.0; MAX_PIECES],
            u: [JVec::zeros(); MAX_PIECES],
        };
        p.u[0] = *u;
        p
    }

    /// `before` from the tick, `after` from `at_s` on: the command that arrives `at_s`
    /// into the period. At 0 (or before) this is [`Self::held`]`(after)`.
    pub fn switched(before: &JVec, after: &JVec, at_s: f64) -> Self {
        let mut p = Self::held(before);
        p.push(at_s, after);
        p
    }

    /// Adds `u` from `at_s` on (not before the last piece's start; at the same instant,
    /// or when full, it replaces the last piece's input).
    pub fn push(&mut self, at_s: f64, u: &JVec) {
        let last = self.n - 1;
        let at_s = at_s.max(self.from_s[last]);
        if at_s <= self.from_s[last] || self.n == MAX_PIECES {
            self.u[last] = *u;
        } else {
            self.from_s[self.n] = at_s;
            self.u[self.n] = *u;
            self.n += 1;
        }
    }

    /// How many pieces.
    pub fn len(&self) -> usize {
        self.n
    }

    /// Never empty (there is always the input at the tick).
    pub fn is_empty(&self) -> bool {
        false
    }

    /// Piece `i`: its start [s after the tick] and input.
    pub fn piece(&self, i: usize) -> (f64, &JVec) {
        (self.from_s[i], &self.u[i])
    }

    /// The input in force at the period's end (the last piece's).
    pub fn last(&self) -> &JVec {
        &self.u[self.n - 1]
    }
}

/// What a command later than the next tick does (the configuration's
/// [`LateCommand`]).
pub use edrm_config::config::LateCommand as Late;

/// Commands in flight, capacity [`DelayLine::CAPACITY`] (more than
/// [`edrm_config::config::MAX_EMULATED_DELAY_PERIODS`]): the emulated arrival of each.
#[derive(Debug, Clone)]
pub struct DelayLine {
    late: Late,
    period_s: f64,
    /// In flight: (state it answers, arrival [s], input), by arrival
    pending: Vec<(u64, f64, JVec)>,
    /// The input in force and the state it answered
    in_force: JVec,
    in_force_k: Option<u64>,
    /// Commands dropped: stale (a newer one was in force) or late ([`Late::Drop`])
    pub dropped: u64,
}

impl DelayLine {
    /// Most commands in flight at once; a delay of more than this many periods is
    /// refused by the configuration.
    pub const CAPACITY: usize = 1024;

    /// An empty line (0 in force) at `period_s` per period.
    pub fn new(period_s: f64, late: Late) -> Self {
        DelayLine {
            late,
            period_s,
            pending: Vec::with_capacity(Self::CAPACITY),
            in_force: JVec::zeros(),
            in_force_k: None,
            dropped: 0,
        }
    }

    /// Command `u` answering state `k` (sent at t_k = `t_k_s`) arrives `delay_s` later;
    /// false when it will never act (later than the next tick with [`Late::Drop`]). When
    /// the line is full the oldest in flight is dropped.
    pub fn send(&mut self, k: u64, t_k_s: f64, delay_s: f64, u: &JVec) -> bool {
        let arrival = t_k_s + delay_s.max(0.0);
        // A command that never came (an infinite delay) never acts, whatever `late`.
        if !delay_s.is_finite() || (self.late == Late::Drop && delay_s > self.period_s) {
            self.dropped += 1;
            return false;
        }
        if self.pending.len() == Self::CAPACITY {
            self.pending.remove(0);
            self.dropped += 1;
        }
        // By arrival; a fixed delay appends (the search runs from the back).
        let at = self
            .pending
            .iter()
            .rposition(|p| p.1 <= arrival)
            .map_or(0, |i| i + 1);
        self.pending.insert(at, (k, arrival, *u));
        true
    }

    /// The pieces of the period [t0_s, t0_s + period): the input in force at t0_s, then
    /// every arrival before the period's end that is newer than the one in force.
    pub fn period(&mut self, t0_s: f64) -> Pieces {
        let end = t0_s + self.period_s;
        let mut p = Pieces::held(&self.in_force);
        let mut taken = 0;
        for &(k, at, u) in &self.pending {
            if at >= end {
                break;
            }
            taken += 1;
            if self.in_force_k.is_some_and(|f| k <= f) {
                self.dropped += 1;
                continue;
            }
            p.push(at - t0_s, &u);
            self.in_force = u;
            self.in_force_k = Some(k);
        }
        self.pending.drain(..taken);
        p
    }

    /// The input in force now (after the last [`Self::period`]).
    pub fn in_force(&self) -> &JVec {
        &self.in_force
    }
}

/// Where an emulated run's delays come from ([`LatencyEmulation`]).
#[derive(Debug, Clone)]
pub enum DelaySource {
    /// `delay_s` + U[0, `jitter_s`), seeded
    Drawn {
        /// Fixed part [s]
        delay_s: f64,
        /// Jitter span [s]
        jitter_s: f64,
        /// The generator
        rng: SplitMix64,
    },
    /// A recorded run's delays, one per period in order (a profile shorter than the
    /// run is refused by [`DelaySource::check_covers`]; cycled if ever called past it)
    Recorded {
        /// Every period's delay [s]
        delays_s: Vec<f64>,
        /// The next one's index
        next: usize,
    },
}

impl DelaySource {
    /// The source `e` describes; an error names a profile that cannot be read.
    pub fn new(e: &LatencyEmulation) -> Result<Self, String> {
        Ok(match &e.profile {
            Some(path) => DelaySource::Recorded {
                delays_s: read_profile(path)?,
                next: 0,
            },
            None => DelaySource::Drawn {
                delay_s: e.delay_us * 1e-6,
                jitter_s: e.jitter_us * 1e-6,
                rng: SplitMix64::new(e.seed),
            },
        })
    }

    /// Whether this source gives `periods` periods their own delay, each within
    /// `max_s` (a recorded profile: as many rows as periods, no delay past the line's
    /// bound); an error says what to change.
    pub fn check_covers(&self, periods: u64, max_s: f64) -> Result<(), String> {
        let DelaySource::Recorded { delays_s, .. } = self else {
            return Ok(());
        };
        if (delays_s.len() as u64) < periods {
            return Err(format!(
                "the latency profile has {} periods and this run {periods}: a profile is replayed period by period, never repeated; record a run at least as long, or shorten --duration to {:.3} s or less at this rate",
                delays_s.len(),
                delays_s.len() as f64 * max_s / edrm_config::config::MAX_EMULATED_DELAY_PERIODS
            ));
        }
        if let Some((k, d)) = delays_s
            .iter()
            .take(periods as usize)
            .enumerate()
            .find(|(_, d)| d.is_finite() && **d > max_s)
        {
            return Err(format!(
                "the latency profile's period {k} has a delay of {:e} µs, more than {} periods ({:e} µs at this rate): is it a periods.csv of a run at this rate?",
                d * 1e6,
                edrm_config::config::MAX_EMULATED_DELAY_PERIODS,
                max_s * 1e6
            ));
        }
        Ok(())
    }

    /// The next command's delay [s].
    pub fn next_s(&mut self) -> f64 {
        match self {
            DelaySource::Drawn {
                delay_s,
                jitter_s,
                rng,
            } => {
                if *jitter_s > 0.0 {
                    *delay_s + *jitter_s * rng.next_f64()
                } else {
                    *delay_s
                }
            }
            DelaySource::Recorded { delays_s, next } => {
                let d = delays_s[*next % delays_s.len()];
                *next += 1;
                d
            }
        }
    }
}

/// Every period's delay [s] from a realtime run's `periods.csv` (`path` may be the
/// run's directory), one per row and so per period, in order: the tick → the plant's
/// receipt of its command (`arrival_us`), or where that column is missing (older runs)
/// the wake-up lateness plus the loop (`wake_late_us + loop_us`). A row with an empty
/// field is a period whose command never came: its delay is infinite, and the
/// emulation drops that command, as the realtime plant missed it (issue 36 #11: those
/// rows were skipped, so every later period took the next one's delay). A field that
/// is not a number, or a negative or non-finite one, is an error naming its line.
pub fn read_profile(path: &Path) -> Result<Vec<f64>, String> {
    let file = if path.is_dir() {
        path.join("periods.csv")
    } else {
        path.to_path_buf()
    };
    let text = std::fs::read_to_string(&file).map_err(|e| {
        format!(
            "the latency profile {}: {e} (give a realtime run's periods.csv or its directory)",
            file.display()
        )
    })?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name);
    // Which columns give a period's delay: arrival_us, or wake_late_us + loop_us.
    let cols = match (col("arrival_us"), col("wake_late_us"), col("loop_us")) {
        (Some(a), _, _) => vec![a],
        (None, Some(w), Some(l)) => vec![w, l],
        _ => {
            return Err(format!(
                "the latency profile {} has no arrival_us column (nor wake_late_us and loop_us): is it a periods.csv?",
                file.display()
            ))
        }
    };
    let mut delays = Vec::new();
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let mut us = 0.0;
        for &c in &cols {
            let field = f.get(c).copied().unwrap_or("").trim();
            if field.is_empty() {
                us = f64::INFINITY;
                break;
            }
            match field.parse::<f64>() {
                Ok(v) if v.is_finite() && v >= 0.0 => us += v,
                _ => {
                    return Err(format!(
                        "the latency profile {}, line {}: {:?} = {field:?} is not a delay in µs (a finite number ≥ 0, or empty where the command never came)",
                        file.display(),
                        i + 2,
                        header[c]
                    ))
                }
            }
        }
        delays.push(us * 1e-6);
    }
    if !delays.iter().any(|d| d.is_finite()) {
        return Err(format!(
            "the latency profile {} has no period with a known delay",
            file.display()
        ));
    }
    Ok(delays)
}

/// An emulated latency at work: each command through a [`DelayLine`] after its
/// [`DelaySource`] delay.
#[derive(Debug, Clone)]
pub struct Emulator {
    line: DelayLine,
    source: DelaySource,
}

impl Emulator {
    /// For `e` at `period_s` per period; an error names a profile that cannot be read.
    pub fn new(e: &LatencyEmulation, period_s: f64) -> Result<Self, String> {
        Ok(Emulator {
            line: DelayLine::new(period_s, e.late()),
            source: DelaySource::new(e)?,
        })
    }

    /// Command `u` answering state `k` (at `t_k_s`) is sent; the period's pieces, and
    /// whether `u` will act at all (false: dropped as late, [`Late::Drop`]).
    pub fn period(&mut self, k: u64, t_k_s: f64, u: &JVec) -> (Pieces, bool) {
        let d = self.source.next_s();
        let accepted = self.line.send(k, t_k_s, d, u);
        (self.line.period(t_k_s), accepted)
    }

    /// Commands dropped so far (stale or late).
    pub fn dropped(&self) -> u64 {
        self.line.dropped
    }
}

/// A deterministic generator (SplitMix64) for seeded jitter: one seed, one sequence, on
/// every machine and version.
#[derive(Debug, Clone)]
pub struct SplitMix64(u64);

impl SplitMix64 {
    /// Seeded.
    pub fn new(seed: u64) -> Self {
        SplitMix64(seed)
    }

    /// The next 64 bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1).
    pub fn next_f64(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn v(x: f64) -> JVec {
        let mut u = JVec::zeros();
        u[0] = x;
        u
    }

    #[test]
    fn pieces_keep_order_and_a_push_at_the_same_instant_replaces() {
        let mut p = Pieces::held(&v(1.0));
        p.push(0.0, &v(2.0));
        assert_eq!((p.len(), p.last()[0]), (1, 2.0));
        p.push(3e-4, &v(3.0));
        p.push(1e-4, &v(4.0)); // not before the last start: replaces it
        assert_eq!(p.len(), 2);
        assert_eq!(p.piece(1), (3e-4, &v(4.0)));
        for k in 0..20 {
            p.push(4e-4 + k as f64 * 1e-5, &v(k as f64));
        }
        assert_eq!(p.len(), MAX_PIECES);
        assert_eq!(p.last()[0], 19.0, "the newest wins when full");
    }

    #[test]
    fn a_delay_line_applies_each_command_at_its_arrival_and_drops_stale_ones() {
        let t = 1e-3;
        let mut d = DelayLine::new(t, Late::Apply);
        // Command 0 arrives 0.3 periods in, command 1 2.5 periods after t_1.
        d.send(0, 0.0, 0.3 * t, &v(1.0));
        let p = d.period(0.0);
        assert_eq!(p.len(), 2);
        assert!((p.piece(1).0 - 0.3 * t).abs() < 1e-15 && p.last()[0] == 1.0);
        d.send(1, t, 2.5 * t, &v(2.0));
        assert_eq!(d.period(t).len(), 1, "nothing arrives in period 1");
        // Command 2 overtakes command 1 (0.1 period late): 1 is stale when it arrives.
        d.send(2, 2.0 * t, 0.1 * t, &v(3.0));
        let p = d.period(2.0 * t);
        assert_eq!(p.last()[0], 3.0);
        let p = d.period(3.0 * t);
        assert_eq!((p.len(), p.last()[0], d.dropped), (1, 3.0, 1));
        // With Late::Drop a command a period or more late never acts.
        let mut d = DelayLine::new(t, Late::Drop);
        assert!(!d.send(0, 0.0, 1.2 * t, &v(5.0)));
        assert_eq!(d.period(0.0).last()[0], 0.0);
        assert_eq!(d.period(t).last()[0], 0.0);
        assert_eq!(d.dropped, 1);
    }

    #[test]
    fn zero_delay_is_the_zero_order_hold() {
        let t = 1e-3;
        let mut d = DelayLine::new(t, Late::Apply);
        for k in 0..5u64 {
            let tk = k as f64 * t;
            d.send(k, tk, 0.0, &v(k as f64));
            assert_eq!(d.period(tk), Pieces::held(&v(k as f64)));
        }
    }

    #[test]
    fn a_profile_reads_arrival_or_wake_plus_loop_and_refuses_what_is_not_one() {
        let dir = std::env::temp_dir().join(format!("edrm-profile-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let f = dir.join("periods.csv");
        std::fs::write(&f, "t_s,period_us,wake_late_us,loop_us,missed,arrival_us\n0,,20.0,100.0,0,130.5\n0.001,1000.0,30.0,,1,\n0.002,1000.0,25.0,90.0,0,1200.0\n").unwrap();
        // The directory stands for its periods.csv; the row whose command never came
        // keeps its place (issue 36 #11), as an infinite delay.
        assert_eq!(
            read_profile(&dir).unwrap(),
            vec![130.5e-6, f64::INFINITY, 1200.0e-6]
        );
        // An older periods.csv, without arrival_us: wake-up lateness plus the loop.
        std::fs::write(
            &f,
            "t_s,period_us,wake_late_us,loop_us,missed\n0,,20.0,100.0,0\n",
        )
        .unwrap();
        let d = read_profile(&f).unwrap();
        assert!(d.len() == 1 && (d[0] - 120.0e-6).abs() < 1e-15, "{d:?}");
        std::fs::write(&f, "a,b\n1,2\n").unwrap();
        assert!(read_profile(&f)
            .unwrap_err()
            .contains("is it a periods.csv?"));
        std::fs::write(&f, "t_s,arrival_us\n0,\n").unwrap();
        assert!(read_profile(&f)
            .unwrap_err()
            .contains("no period with a known delay"));
        std::fs::write(&f, "t_s,arrival_us\n0,12\n0.001,x\n").unwrap();
        let e = read_profile(&f).unwrap_err();
        assert!(e.contains("line 3: \"arrival_us\" = \"x\""), "{e}");
        // Shorter than the run, or a delay past the line: refused.
        std::fs::write(&f, "t_s,arrival_us\n0,12\n0.001,1e300\n").unwrap();
        let src = DelaySource::Recorded {
            delays_s: read_profile(&f).unwrap(),
            next: 0,
        };
        assert!(src
            .check_covers(3, 1.0)
            .unwrap_err()
            .contains("has 2 periods and this run 3"));
        let e = src.check_covers(2, 1.0).unwrap_err();
        assert!(e.contains("period 1 has a delay of 1e300 µs"), "{e}");
        assert!(src.check_covers(1, 1.0).is_ok());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn a_command_that_never_came_is_dropped_whatever_late_says() {
        let t = 1e-3;
        let mut d = DelayLine::new(t, Late::Apply);
        assert!(d.send(0, 0.0, 100e-6, &v(1.0)));
        assert_eq!(
            d.period(0.0),
            Pieces::switched(&JVec::zeros(), &v(1.0), 100e-6)
        );
        assert!(!d.send(1, t, f64::INFINITY, &v(2.0)));
        assert_eq!(d.period(t), Pieces::held(&v(1.0)));
        assert_eq!(d.dropped, 1);
    }

    #[test]
    fn splitmix_is_the_reference_sequence() {
        // The first outputs for seed 0 (Vigna's splitmix64.c).
        let mut g = SplitMix64::new(0);
        assert_eq!(g.next_u64(), 0xE220_A839_7B1D_CDAF);
        assert_eq!(g.next_u64(), 0x6E78_9E6A_A1B9_65F4);
        let x = SplitMix64::new(7).next_f64();
        assert!((0.0..1.0).contains(&x));
    }
}
