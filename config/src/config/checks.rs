//! The checks a configuration must pass, each a named function: [`CHECKS`] lists them in
//! the order they run, and [`RunConfig::validate`] is nothing but that list. The one
//! check that asks the machine (core ids) is not here: it is
//! `edrm_os::rt::check_host`, called by the process that launches a run.

use super::*;

/// The largest RK4 sub-step h as a multiple of the fastest motor mode's time constant
/// (h × [`crate::params::MotorParams::fastest_rate_per_s`]): RK4's real-axis stability limit is 2.79;
/// 2 leaves room for the nonlinear coupling. The paper's default (1 kHz, 10 sub-steps)
/// is at 0.13.
pub const MAX_STEP_TIMES_RATE: f64 = 2.0;

/// The fewest `hold_periods` accepted [periods].
pub const MIN_HOLD_PERIODS: u32 = 10;

/// The largest voltage limit accepted [V].
pub const MAX_V_MAX_V: f64 = 1000.0;

/// One named check of a configuration.
pub type Check = fn(&RunConfig) -> Result<(), ConfigError>;

/// Every check, by name, in order.
pub const CHECKS: &[(&str, Check)] = &[
    ("run_id", run_id),
    ("timing", timing),
    ("plant_input", plant_input),
    ("rms_window", rms_window),
    ("waiting", waiting),
    ("real_time", real_time),
    ("joints", joints),
    ("failover", failover),
    ("actuation", actuation),
    ("swaps", swaps),
    ("laws", laws),
    ("arm_and_motor", arm_and_motor),
    ("integration_step", integration_step),
    ("fallback_damping", fallback_damping),
    ("gains", gains),
];

/// The run id names the IPC services.
fn run_id(c: &RunConfig) -> Result<(), ConfigError> {
    let id_ok = !c.run_id.is_empty()
        && c.run_id.len() <= 32
        && c.run_id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    if !id_ok {
        return Err(out_of_range(
            "run_id",
            format!("{:?}", c.run_id),
            "use 1 to 32 ASCII letters, digits, '-' or '_'",
        ));
    }
    Ok(())
}

/// Rate, length and sub-steps give whole periods.
fn timing(c: &RunConfig) -> Result<(), ConfigError> {
    if c.rate_hz == 0 || 1_000_000_000 % c.rate_hz != 0 {
        return Err(out_of_range(
            "rate_hz",
            c.rate_hz,
            "the period must be a whole number of nanoseconds: pick a rate that divides 1e9 (e.g. 500, 1000, 2000, 5000, 10000)",
        ));
    }
    if c.rate_hz > 100_000 {
        return Err(out_of_range(
            "rate_hz",
            c.rate_hz,
            "at most 100000 Hz is supported",
        ));
    }
    positive("duration_s", c.duration_s)?;
    if c.periods() == 0 {
        return Err(out_of_range(
            "duration_s",
            c.duration_s,
            "the run is shorter than one control period: lengthen it or raise --rate-hz",
        ));
    }
    if c.periods() > MAX_PERIODS {
        return Err(out_of_range(
            "duration_s",
            c.duration_s,
            format!(
                "duration × rate = {} periods; at most {MAX_PERIODS} (the supervisor keeps every period of the run in memory, ≈ 0.5 KB each): shorten the run or lower --rate-hz",
                c.periods()
            ),
        ));
    }
    if c.substeps == 0 || c.substeps > 1000 {
        return Err(out_of_range(
            "substeps",
            c.substeps,
            "use 1 to 1000 RK4 sub-steps per period",
        ));
    }
    Ok(())
}

/// The input limit, disturbance and initial state are finite.
fn plant_input(c: &RunConfig) -> Result<(), ConfigError> {
    positive("v_max_v", c.v_max_v)?;
    if c.v_max_v > MAX_V_MAX_V {
        return Err(out_of_range(
            "v_max_v",
            format!("{:e}", c.v_max_v),
            format!("at most {MAX_V_MAX_V} V: the gain and bump bounds scale with the limit, so a larger one lets any gain through (the paper's motors use ±40 V)"),
        ));
    }
    if let Disturbance::Chirp {
        amplitude,
        f0_hz,
        f1_hz,
    } = c.disturbance
    {
        if !amplitude.is_finite() {
            return Err(out_of_range(
                "disturbance.amplitude",
                amplitude,
                "it must be finite",
            ));
        }
        for (name, f) in [("disturbance.f0_hz", f0_hz), ("disturbance.f1_hz", f1_hz)] {
            if !(f.is_finite() && f >= 0.0) {
                return Err(out_of_range(
                    name,
                    f,
                    "a frequency must be finite and ≥ 0 Hz",
                ));
            }
        }
    }
    if !c.initial_q_rad.is_finite() {
        return Err(out_of_range(
            "initial_q_rad",
            c.initial_q_rad,
            "it must be finite",
        ));
    }
    Ok(())
}

/// The RMS window (44) lies in the run.
fn rms_window(c: &RunConfig) -> Result<(), ConfigError> {
    let [from, to] = c.rms_window_s;
    if !(from.is_finite() && to.is_finite() && from >= 0.0 && from < to) {
        return Err(out_of_range(
            "rms_window_s",
            format!("[{from}, {to}]"),
            "it must satisfy 0 ≤ from < to",
        ));
    }
    if from >= c.duration_s {
        return Err(out_of_range(
            "rms_window_s",
            format!("[{from}, {to}]"),
            format!(
                "it starts at or after the end of the run ({} s): lengthen the run or start the window earlier (--rms-from)",
                c.duration_s
            ),
        ));
    }
    Ok(())
}

/// The miss limit trips and the spin budget fits the period.
fn waiting(c: &RunConfig) -> Result<(), ConfigError> {
    if c.miss_limit_periods() == 0 {
        return Err(out_of_range(
            "miss_limit",
            0,
            "at least 1 missed period must be allowed before the plant faults",
        ));
    }
    if c.wake == WakeMode::Spin
        && (c.spin_budget_us == 0 || c.spin_budget_us as u64 * 1000 >= c.period_ns())
    {
        return Err(out_of_range(
            "spin_budget_us",
            c.spin_budget_us,
            format!(
                "with --wake spin it must be at least 1 µs and shorter than the period ({} µs)",
                c.period_ns() / 1000
            ),
        ));
    }
    Ok(())
}

/// Spinning processes at one SCHED_FIFO priority on one core: a spinner keeps the core
/// until its budget ends and the next process of the chain, at the same priority, waits
/// behind it — measured on the 2-vCPU VM (issue 37): 49.6 % of 5 kHz periods missed and
/// 100 % at 10 kHz, where the bench printed a row of NaN. Refused, with what to use
/// (the bench leaves such a case out and says so).
pub fn fifo_spinners(c: &RunConfig) -> Result<(), ConfigError> {
    if c.rt.fifo_priority.is_some() && c.spinners_share_a_core() {
        return Err(out_of_range(
            "wake",
            "spin",
            "spinning processes at one SCHED_FIFO priority on one core starve each other (each keeps the core for its spin budget while the next of the chain waits: 49.6 % of 5 kHz periods missed, 100 % at 10 kHz): use --wake blocking with --rt-priority, or --placement os to spread them over the cores",
        ));
    }
    Ok(())
}

/// Real-time settings are consistent with each other.
fn real_time(c: &RunConfig) -> Result<(), ConfigError> {
    fifo_spinners(c)?;
    if let (crate::config::Scheduler::Normal, Some(p)) = (c.rt.scheduler, c.rt.fifo_priority) {
        return Err(out_of_range(
            "rt.fifo_priority",
            p,
            "a SCHED_FIFO priority with rt.scheduler = \"normal\" (--scheduler normal): give one of the two",
        ));
    }
    if let Some(p) = c.rt.fifo_priority {
        if !(1..=98).contains(&p) {
            return Err(out_of_range(
                "rt.fifo_priority",
                p,
                "SCHED_FIFO priorities run from 1 to 99 and the plant runs one above the rest: use 1 to 98",
            ));
        }
        if c.wake == WakeMode::Poll {
            return Err(out_of_range(
                "rt.fifo_priority",
                p,
                "busy polling under SCHED_FIFO trips the kernel's RT throttling and stalls the loop for tens of ms: use --wake blocking or spin with --rt-priority, or drop --rt-priority",
            ));
        }
    }
    if !(-20..=19).contains(&c.rt.nice) {
        return Err(out_of_range(
            "rt.nice",
            c.rt.nice,
            "nice values run from -20 (the highest weight) to 19",
        ));
    }
    if let Some(q) = c.rt.controller_cpu_quota {
        if !(0.01..=1.0).contains(&q) {
            return Err(out_of_range(
                "rt.controller_cpu_quota",
                q,
                "a controller's CPU share per scheduler period: from 0.01 to 1 (a controller is one thread; 1 CPU does not limit it), e.g. 0.3",
            ));
        }
    }
    if c.rt.placement == Placement::OneCore && c.wake == WakeMode::Poll {
        return Err(out_of_range(
            "rt.placement",
            "one-core",
            "busy-polling processes on one core take it from each other and every period misses: use --placement os (or auto) with --wake poll",
        ));
    }
    Ok(())
}

/// The joint count and the miss-fraction limit.
fn joints(c: &RunConfig) -> Result<(), ConfigError> {
    let n = c.joints();
    if n == 0 || n > MAX_JOINTS {
        return Err(out_of_range(
            "joints",
            n,
            format!("use 1 to {MAX_JOINTS} joints"),
        ));
    }
    if let Some(f) = c.max_miss_fraction {
        if !(f.is_finite() && (0.0..=1.0).contains(&f)) {
            return Err(out_of_range(
                "max_miss_fraction",
                f,
                "a fraction of the periods, from 0 to 1 (e.g. 0.01 for 1 %)",
            ));
        }
    }
    Ok(())
}

/// Failover and the watchdogs: every limit is finite and actually trips.
fn failover(c: &RunConfig) -> Result<(), ConfigError> {
    let f = &c.failover;
    if !(f.damping_v_s_per_rad.is_finite() && f.damping_v_s_per_rad > 0.0) {
        return Err(out_of_range(
            "failover.damping_v_s_per_rad",
            f.damping_v_s_per_rad,
            "the damping fallback applies V = −b·q̇ and needs b > 0 (a negative b pushes the arm away; 10 V·s/rad is the default)",
        ));
    }
    let hold = c.hold_periods();
    if hold < MIN_HOLD_PERIODS {
        return Err(out_of_range(
            "failover.hold_periods",
            hold,
            format!("at least {MIN_HOLD_PERIODS} periods: a controller that has not answered for the hold is declared failed and killed, and one late wake-up (this kind of machine's timer is late by milliseconds at times) would kill healthy controllers"),
        ));
    }
    if hold > MAX_WATCHDOG_PERIODS {
        return Err(out_of_range(
            "failover.hold_periods",
            hold,
            format!("at most {MAX_WATCHDOG_PERIODS} periods; the default is 20 ms of periods (20 at 1 kHz)"),
        ));
    }
    if c.miss_limit_periods() > MAX_WATCHDOG_PERIODS {
        return Err(out_of_range(
            "miss_limit",
            c.miss_limit_periods(),
            format!("a watchdog that never trips protects nothing: use 1 to {MAX_WATCHDOG_PERIODS} periods (default: 20 ms of periods, 20 at 1 kHz)"),
        ));
    }
    spare_counts(c)?;
    if let Some(b) = f.swap_bump_v {
        if !(b.is_finite() && b > 0.0 && b <= 2.0 * c.v_max_v) {
            return Err(out_of_range(
                "failover.swap_bump_v",
                b,
                format!("the bump bound must be > 0 and at most 2 × v-max ({} V): no command can differ from the applied one by more", 2.0 * c.v_max_v),
            ));
        }
    }
    Ok(())
}

/// The warm spares: at most MAX_JOINTS in all, the stack's and the executables'.
fn spare_counts(c: &RunConfig) -> Result<(), ConfigError> {
    if let Some(n) = c.failover.spares {
        if n as usize > MAX_JOINTS {
            return Err(out_of_range(
                "failover.spares",
                n,
                format!("at most {MAX_JOINTS} warm spares (one per joint is the default; each holds a slot of the command service)"),
            ));
        }
    }
    let exec_spares: usize = c.exec_spare_pools().iter().map(|p| p.2).sum::<usize>()
        + c.extra_spare_executables()
            .iter()
            .map(|p| p.1)
            .sum::<usize>();
    if c.spares() + exec_spares > MAX_JOINTS {
        return Err(out_of_range(
            "failover.exec_spares",
            exec_spares,
            format!(
                "{} warm spares of the stack's controller and {exec_spares} of your executables: at most {MAX_JOINTS} in all (each holds a slot of the command service); lower failover.spares or failover.exec_spares (or list fewer failover.spares_exec)",
                c.spares()
            ),
        ));
    }
    Ok(())
}

/// Scripted swaps name a joint of the arm and a time within the run.
fn swaps(c: &RunConfig) -> Result<(), ConfigError> {
    let n = c.joints();
    for s in &c.swaps {
        let per_joint = s
            .law
            .builtin()
            .map_or(s.exec.is_some(), |k| k.is_voltage_law());
        if !per_joint {
            return Err(out_of_range(
                "swaps",
                format!("{}s:{}:{}", s.at_s, s.joint, s.law.name()),
                match s.law.builtin() {
                    Some(_) => "law (45) runs centralised: a swap brings a per-joint voltage law (pbvc1, pbvc2, or an external one with its exec)".to_string(),
                    None => format!("{} is not a law of this stack: name the executable of its controller in the swap's exec", s.law),
                },
            ));
        }
        if s.joint >= n {
            return Err(out_of_range(
                "swaps",
                format!("{}s:{}:{}", s.at_s, s.joint, s.law.name()),
                format!(
                    "joint {} does not exist: the arm has joints 0 to {}",
                    s.joint,
                    n - 1
                ),
            ));
        }
        if !(s.at_s.is_finite() && s.at_s >= 0.0 && s.at_s < c.duration_s) {
            return Err(out_of_range(
                "swaps",
                format!("{}s:{}:{}", s.at_s, s.joint, s.law.name()),
                format!("the time must lie within the run (0 to {} s)", c.duration_s),
            ));
        }
    }
    swap_spacing(c)
}

/// Each swap needs MIN_SWAP_PERIODS periods before the end and after the joint's
/// previous one (issue 36 #21: a swap at 2.999 s of 3 s, or 5 000 swaps 1 ms apart, were
/// taken and could not finish); a run takes at most MAX_SCRIPTED_SWAPS.
fn swap_spacing(c: &RunConfig) -> Result<(), ConfigError> {
    let n = c.joints();
    let spell =
        |s: &crate::config::ScriptedSwap| format!("{}s:{}:{}", s.at_s, s.joint, s.law.name());
    if c.swaps.len() > crate::config::MAX_SCRIPTED_SWAPS {
        return Err(out_of_range(
            "swaps",
            format!("{} swaps", c.swaps.len()),
            format!(
                "a run takes at most {} scripted swaps",
                crate::config::MAX_SCRIPTED_SWAPS
            ),
        ));
    }
    let min_s = crate::config::MIN_SWAP_PERIODS as f64 / c.rate_hz.max(1) as f64;
    for s in &c.swaps {
        if s.at_s + min_s > c.duration_s {
            return Err(out_of_range(
                "swaps",
                spell(s),
                format!("a swap takes at least {} periods ({:.4} s at {} Hz) from its request to the new controller in charge: request it by {:.4} s, or lengthen the run", crate::config::MIN_SWAP_PERIODS, min_s, c.rate_hz, c.duration_s - min_s),
            ));
        }
    }
    for j in 0..n {
        let mut at: Vec<&crate::config::ScriptedSwap> =
            c.swaps.iter().filter(|s| s.joint == j).collect();
        at.sort_by(|a, b| a.at_s.total_cmp(&b.at_s));
        for w in at.windows(2) {
            if w[1].at_s - w[0].at_s < min_s {
                return Err(out_of_range(
                    "swaps",
                    spell(w[1]),
                    format!("it comes {:.4} s after {} on the same joint: swaps of one joint must be at least {} periods ({min_s:.4} s) apart", w[1].at_s - w[0].at_s, spell(w[0]), crate::config::MIN_SWAP_PERIODS),
                ));
            }
        }
    }
    Ok(())
}

/// The joints' laws agree on the plant's input: voltage laws (any mix of (24), (33)
/// and external ones) or the centralised torque law (45) on every joint; an external
/// law comes with its controller's executable, and only an executable takes
/// `exec_gains`.
fn laws(c: &RunConfig) -> Result<(), ConfigError> {
    let voltage = c.voltage_input();
    for (j, jc) in c.joints.iter().enumerate() {
        if jc.law.builtin().is_none() && jc.exec.is_none() {
            return Err(out_of_range(
                format!("joints[{j}].law"),
                jc.law.name(),
                format!(
                    "{} is not a law of this stack (pbvc1, pbvc2, torque): name the executable of its controller in joints[{j}].exec",
                    jc.law.name()
                ),
            ));
        }
        if let Some(other) = c.joints[..j]
            .iter()
            .map(|o| &o.law)
            .find(|l| **l != jc.law && l.code() == jc.law.code())
        {
            return Err(out_of_range(
                format!("joints[{j}].law"),
                jc.law.name(),
                format!("its wire code is that of {other}, another law of this run (the names' hashes collide): rename one"),
            ));
        }
        if jc.exec_gains.is_some() && jc.exec.is_none() {
            return Err(out_of_range(
                format!("joints[{j}].exec_gains"),
                jc.exec_gains.clone().unwrap_or_default(),
                format!("exec_gains are passed to joints[{j}].exec, which is not set (a built-in law's gains are joints[{j}].gains)"),
            ));
        }
        if jc.exec.is_some() && jc.law.builtin() == Some(crate::kinds::LawKind::Torque) {
            return Err(out_of_range(
                format!("joints[{j}].exec"),
                jc.exec.as_ref().map(|e| e.display().to_string()).unwrap_or_default(),
                "law (45) runs centralised in the stack's own controller; an executable of your own runs a per-joint voltage law",
            ));
        }
        if jc.law.is_voltage_law() != voltage {
            return Err(out_of_range(
                format!("joints[{j}].law"),
                jc.law.name(),
                format!(
                    "joint 0 runs {}: law (45) (torque) is centralised and drives torque actuators, so either every joint runs it or none does",
                    c.law_of(0).name()
                ),
            ));
        }
    }
    Ok(())
}

/// Every link and motor is physical; a planar arm has each joint's link, a URDF's arm
/// none (the URDF's own refusals, which need the file, are `model::urdf`'s).
fn arm_and_motor(c: &RunConfig) -> Result<(), ConfigError> {
    let home = &c.arm.home_rad;
    if !home.is_empty() {
        if c.arm.urdf.is_none() {
            return Err(out_of_range(
                "arm.home_rad",
                format!("{home:?}"),
                "a home applies to a URDF's arm (arm.urdf); the planar arm's q = 0 is every link horizontal: drop it",
            ));
        }
        if home.len() != c.joints.len() || home.iter().any(|h| !h.is_finite()) {
            return Err(out_of_range(
                "arm.home_rad",
                format!("{home:?}"),
                format!(
                    "give one finite position [rad] per joint ({} joints), or none",
                    c.joints.len()
                ),
            ));
        }
    }
    for (j, jc) in c.joints.iter().enumerate() {
        match (&jc.link, &c.arm.urdf) {
            (Some(link), None) => planar_link(j, link)?,
            (None, Some(_)) => {}
            (None, None) => {
                return Err(out_of_range(
                    format!("joints[{j}].link"),
                    "none",
                    "a planar arm needs each joint's link (length_m, com_m, mass_kg, inertia_kgm2), or set arm.urdf to take the links from a URDF",
                ))
            }
            (Some(_), Some(urdf)) => {
                return Err(out_of_range(
                    format!("joints[{j}].link"),
                    "a link",
                    format!("the arm's links come from arm.urdf = {}: drop joints[{j}].link (its motor, law and gains stay)", urdf.display()),
                ))
            }
        }
        motor(j, &jc.motor)?;
    }
    Ok(())
}

/// Joint `j`'s planar link is physical.
fn planar_link(j: usize, link: &LinkParams) -> Result<(), ConfigError> {
    positive(&format!("joints[{j}].link.length_m"), link.length_m)?;
    positive(&format!("joints[{j}].link.mass_kg"), link.mass_kg)?;
    positive(&format!("joints[{j}].link.inertia_kgm2"), link.inertia_kgm2)?;
    if !(link.com_m.is_finite() && link.com_m >= 0.0) {
        return Err(out_of_range(
            format!("joints[{j}].link.com_m"),
            link.com_m,
            "it must be finite and ≥ 0",
        ));
    }
    Ok(())
}

/// Joint `j`'s motor is physical.
fn motor(j: usize, m: &MotorParams) -> Result<(), ConfigError> {
    let field = |name: &str| format!("joints[{j}].motor.{name}");
    positive(&field("resistance_ohm"), m.resistance_ohm)?;
    positive(&field("inductance_h"), m.inductance_h)?;
    positive(&field("rotor_inertia"), m.rotor_inertia)?;
    positive(&field("back_emf_vs"), m.back_emf_vs)?;
    positive(&field("gear_ratio"), m.gear_ratio)?;
    if !(m.rotor_damping.is_finite() && m.rotor_damping >= 0.0) {
        return Err(out_of_range(
            field("rotor_damping"),
            m.rotor_damping,
            "it must be finite and ≥ 0",
        ));
    }
    Ok(())
}

/// RK4 sub-steps are short enough for every motor: the sub-step h = 1 / (rate ×
/// substeps) times the motor's fastest rate ([`crate::params::MotorParams::fastest_rate_per_s`], about
/// 1/(L/R)) is at most [`MAX_STEP_TIMES_RATE`]. Classical RK4 is stable up to 2.79 on
/// the negative real axis; past it the current grows without bound (at 10 Hz with 10
/// sub-steps, h = 10 ms against L/R = 0.625 ms, the plant's state reached 1e12 A).
/// Torque mode integrates no motor.
fn integration_step(c: &RunConfig) -> Result<(), ConfigError> {
    if !c.voltage_input() {
        return Ok(());
    }
    let h_s = 1.0 / (c.rate_hz as f64 * c.substeps as f64);
    for (j, jc) in c.joints.iter().enumerate() {
        let rate = jc.motor.fastest_rate_per_s();
        if h_s * rate <= MAX_STEP_TIMES_RATE {
            continue;
        }
        let needed = (rate / (MAX_STEP_TIMES_RATE * c.rate_hz as f64)).ceil();
        let fix = if needed <= 1000.0 {
            format!("use --substeps {needed} or more at {} Hz", c.rate_hz)
        } else {
            let rate_hz = (rate / (MAX_STEP_TIMES_RATE * 1000.0)).ceil();
            format!("no sub-step count up to 1000 does at {} Hz: raise --rate-hz to at least {rate_hz} (a divisor of 1e9)", c.rate_hz)
        };
        return Err(out_of_range(
            "substeps",
            c.substeps,
            format!(
                "the RK4 sub-step 1/(rate × substeps) = {:.4} ms is too long for joint {j}'s motor: its electrical time constant L/R is {:.4} ms and its fastest mode {:.4} ms, and the step may be at most {MAX_STEP_TIMES_RATE} × that (RK4 diverges past 2.79 ×); {fix}",
                h_s * 1e3,
                jc.motor.electrical_time_constant_s() * 1e3,
                1e3 / rate,
            ),
        ));
    }
    Ok(())
}

/// The damping fallback V = −b q̇ damps, it does not ring: b is at most the joint's
/// own back-EMF constant K_b/r. Sampled once a period, the velocity loop's pole is
/// about a − (1 − a)·b/(K_b/r) with a = e^(−T/τ_m) ∈ (0, 1) (τ_m the mechanical time
/// constant), which stays above −1 at every rate only while b ≤ K_b/r; past it the
/// fallback can flip between ±v_max (b = 1000 V·s/rad on the paper's motors: 1 277 sign
/// changes in 2 300 periods). The paper's motors allow 26 V·s/rad.
fn fallback_damping(c: &RunConfig) -> Result<(), ConfigError> {
    let b = c.failover.damping_v_s_per_rad;
    if !c.voltage_input() {
        return Ok(());
    }
    for (j, jc) in c.joints.iter().enumerate() {
        let max = jc.motor.joint_back_emf_v_s_per_rad();
        if b > max {
            return Err(out_of_range(
                "failover.damping_v_s_per_rad",
                if b < 1e6 { b.to_string() } else { format!("{b:e}") },
                format!("at most K_b/r = {max} V·s/rad for joint {j}'s motor: more damping than the motor's own back-EMF makes the sampled fallback ring between the voltage limits (10 V·s/rad is the default)"),
            ));
        }
    }
    Ok(())
}

/// An error this small alone may demand at most the voltage limit from a feedback gain
/// of laws (24) and (33) (K, K₁ [V/rad], K₂ [V·s/rad], K₃ [V/(rad·s)]) [rad, rad/s,
/// rad·s]: a larger gain only turns sensor noise into saturated commands.
pub const GAIN_SATURATING_ERROR: f64 = 1e-3;
/// Every other gain (Γ, Ψ, the passivating K of (33), k_p, k_d, τ̄) lies within this
/// range: the paper's values span 0.001 to 1000.
pub const GAIN_RANGE: [f64; 2] = [1e-6, 1e6];

/// A gain that is positive and within its magnitude bound.
fn gain(field: &str, v: f64, feedback: bool, v_max_v: f64) -> Result<(), ConfigError> {
    positive(field, v)?;
    // 1e300 reads better than its 301 digits.
    let shown = if (1e-3..1e6).contains(&v) {
        v.to_string()
    } else {
        format!("{v:e}")
    };
    if feedback {
        let max = v_max_v / GAIN_SATURATING_ERROR;
        if v > max {
            return Err(out_of_range(
                field,
                shown,
                format!("at most {max} (v-max / {GAIN_SATURATING_ERROR}): a {GAIN_SATURATING_ERROR} error alone would demand more than the ±{v_max_v} V limit; the paper uses 100 to 550"),
            ));
        }
    } else if !(GAIN_RANGE[0]..=GAIN_RANGE[1]).contains(&v) {
        return Err(out_of_range(
            field,
            shown,
            format!(
                "it must lie within {:e} to {:e} (the paper's gains span 0.001 to 1000)",
                GAIN_RANGE[0], GAIN_RANGE[1]
            ),
        ));
    }
    Ok(())
}

/// Every joint's gains of every law are positive and within their magnitude bounds.
fn gains(c: &RunConfig) -> Result<(), ConfigError> {
    let v = c.v_max_v;
    for (j, jc) in c.joints.iter().enumerate() {
        for law in crate::kinds::BUILTIN_LAWS {
            for (spec, value) in jc.gains.of(law.kind) {
                let field = format!("joints[{j}].gains.{}.{}", law.name, spec.name);
                let feedback = spec.bound == crate::kinds::GainBound::Feedback;
                gain(&field, value, feedback, v)?;
            }
        }
    }
    Ok(())
}

/// Arrival actuation is realtime's; an emulated latency is lockstep's (a realtime run
/// has its own), finite, within the delay line, and either a profile or numbers.
fn actuation(c: &RunConfig) -> Result<(), ConfigError> {
    let a = &c.actuation;
    if a.realtime == ActuationMode::Arrival && c.mode != ClockMode::Realtime {
        return Err(out_of_range(
            "actuation.realtime",
            "arrival",
            "arrival actuation uses the plant's real receipt of each command: a realtime run's; in lockstep emulate a latency instead (actuation.emulate, --delay-us/--jitter-us/--latency-profile)",
        ));
    }
    let Some(e) = &a.emulate else { return Ok(()) };
    if c.mode == ClockMode::Realtime {
        return Err(out_of_range(
            "actuation.emulate",
            "set",
            "a realtime run has its own latency: use --actuation arrival to make it act on the arm, or run in lockstep (--mode lockstep) to emulate one",
        ));
    }
    let period_us = 1e6 / c.rate_hz.max(1) as f64;
    let max_us = MAX_EMULATED_DELAY_PERIODS * period_us;
    for (field, v) in [
        ("actuation.emulate.delay_us", e.delay_us),
        ("actuation.emulate.jitter_us", e.jitter_us),
    ] {
        if !(v.is_finite() && v >= 0.0) {
            return Err(out_of_range(
                field,
                v,
                "a delay is a finite number of µs ≥ 0",
            ));
        }
    }
    if e.delay_us + e.jitter_us > max_us {
        return Err(out_of_range(
            "actuation.emulate.delay_us",
            e.delay_us + e.jitter_us,
            format!("delay + jitter at most {MAX_EMULATED_DELAY_PERIODS} periods ({max_us} µs at this rate)"),
        ));
    }
    if e.profile.is_some() && (e.delay_us > 0.0 || e.jitter_us > 0.0) {
        return Err(out_of_range(
            "actuation.emulate.profile",
            "with delay_us or jitter_us",
            "a recorded profile gives every period's delay: drop delay_us and jitter_us, or the profile",
        ));
    }
    Ok(())
}
