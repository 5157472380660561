//! Fault injection for the tests of the supervisor's validation and fault handling
//! (`controller --inject KIND`): deliberately bad commands, chatter, an early exit, a
//! CPU hog. The effects are compiled only with the `inject` feature (the test suite's
//! builds); without it a controller refuses `--inject` and these functions do nothing.

use wire::messages::JointCommand;

/// A deliberately bad command sent before every good one (fault injection for tests).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Inject {
    /// value = NaN
    Nan,
    /// value = +∞
    Inf,
    /// the joint field names another joint
    WrongJoint,
    /// answers the previous state's sequence
    Stale,
    /// carries an instance id the supervisor never registered
    Impostor,
    /// no bad command: the process exits with status 0 after answering
    /// [`EXIT_EARLY_AFTER`] states, as a buggy controller that "finished" would
    ExitEarly,
    /// no bad command: the process starts a CPU hog (a busy `sh` loop) that stays in
    /// its process group, as a controller that forks a helper gone wrong would
    ForkHog,
    /// as `ForkHog`, but the hog leaves the process group (`setsid`): only a cgroup
    /// catches it
    EscapeHog,
    /// no bad command: ±[`CHATTER_V`] alternately added to every command, as a
    /// controller with a wrong sign or a noisy input would chatter (back-calculation
    /// cannot align it with the applied voltage)
    Chatter,
    /// no bad command: every command is ±(v_max + [`CHATTER_V`]), alternately
    Saturate,
    /// no bad command: after answering [`EXIT_EARLY_AFTER`] states the process spins
    /// without ever blocking again, as a law stuck in a loop would (under SCHED_FIFO
    /// the kernel ends it: `rt::RUNAWAY_RT_US`)
    Spin,
}

/// The chatter amplitude of [`Inject::Chatter`] and [`Inject::Saturate`] [V].
pub const CHATTER_V: f64 = 5.0;

impl Inject {
    /// True for the kinds that alter commands (sent before each good one).
    #[cfg_attr(not(feature = "inject"), allow(dead_code))]
    fn sends_bad_command(self) -> bool {
        !matches!(
            self,
            Inject::ExitEarly
                | Inject::ForkHog
                | Inject::EscapeHog
                | Inject::Chatter
                | Inject::Saturate
                | Inject::Spin
        )
    }
}

/// Starts the CPU hog of [`Inject::ForkHog`] / [`Inject::EscapeHog`]; says its pid.
#[cfg(feature = "inject")]
pub fn start_hog(escape: bool) -> std::io::Result<u32> {
    use std::os::unix::process::CommandExt as _;
    let mut cmd = std::process::Command::new("/bin/sh");
    cmd.args(["-c", "while :; do :; done"])
        .stdin(std::process::Stdio::null())
        .stdout(std::process::Stdio::null());
    if escape {
        // Out of the controller's process group: a group kill misses it.
        cmd.process_group(0);
    }
    let pid = cmd.spawn()?.id();
    edrm_os::say!(
        "controller: inject: started a CPU hog (pid {pid}{})",
        if escape {
            ", its own process group"
        } else {
            ""
        }
    );
    Ok(pid)
}

/// States answered before `Inject::ExitEarly` exits.
pub const EXIT_EARLY_AFTER: u64 = 1000;

/// Whether this build has the effects (feature `inject`).
pub const BUILT: bool = cfg!(feature = "inject");

/// The deliberately bad command of `inject` sent before `good`, if it sends one.
#[inline]
pub fn bad_command(
    inject: Option<Inject>,
    good: &JointCommand,
    joints: usize,
) -> Option<JointCommand> {
    #[cfg(feature = "inject")]
    {
        let mut b = *good;
        match inject.filter(|i| i.sends_bad_command())? {
            Inject::Nan => b.value = f64::NAN,
            Inject::Inf => b.value = f64::INFINITY,
            Inject::WrongJoint => b.joint = ((b.joint as usize + 1) % joints) as u32,
            Inject::Stale => b.seq = b.seq.wrapping_sub(1),
            Inject::Impostor => b.instance_id = u64::MAX,
            Inject::ExitEarly
            | Inject::ForkHog
            | Inject::EscapeHog
            | Inject::Chatter
            | Inject::Saturate
            | Inject::Spin => return None,
        }
        Some(b)
    }
    #[cfg(not(feature = "inject"))]
    {
        let _ = (inject, good, joints);
        None
    }
}

/// A joint law's output `value` for state `seq` as `inject` alters it (chatter,
/// saturation), given the run's limit `v_max_v`.
#[inline]
pub fn alter_value(inject: Option<Inject>, value: f64, seq: u64, v_max_v: f64) -> f64 {
    #[cfg(feature = "inject")]
    {
        let sign = if seq.is_multiple_of(2) { 1.0 } else { -1.0 };
        match inject {
            Some(Inject::Chatter) => value + sign * CHATTER_V,
            Some(Inject::Saturate) => sign * (v_max_v + CHATTER_V),
            _ => value,
        }
    }
    #[cfg(not(feature = "inject"))]
    {
        let _ = (inject, seq, v_max_v);
        value
    }
}

/// Whether `inject` ends the process after `answered` states (an early exit).
#[inline]
pub fn exits_now(inject: Option<Inject>, answered: u64) -> bool {
    cfg!(feature = "inject") && inject == Some(Inject::ExitEarly) && answered == EXIT_EARLY_AFTER
}

/// Spins forever once `inject` is [`Inject::Spin`] and `answered` states are answered.
#[inline]
pub fn spin_if_due(inject: Option<Inject>, answered: u64) {
    if cfg!(feature = "inject") && inject == Some(Inject::Spin) && answered == EXIT_EARLY_AFTER {
        edrm_os::say!("controller: inject: spinning from now on, never blocking");
        loop {
            std::hint::spin_loop();
        }
    }
}
