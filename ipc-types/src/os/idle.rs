//! How deep the cores may sleep while a realtime run lasts (`rt.idle_states`): the
//! kernel's CPU-latency request, `/dev/cpu_dma_latency` (PM QoS). A process that writes
//! a latency to the device and keeps it open keeps every core out of the idle states
//! that take longer than that to leave; a request of 0 µs leaves only polling. The
//! request lives as long as the file descriptor, so it ends with the process that holds
//! it, cleanly or not: nothing to restore, nothing left behind. cyclictest holds it at 0
//! by default for the same reason.

use crate::config::{ClockMode, ConfigError, IdleChoice, IdleStates, RunConfig};
use std::fs::{File, OpenOptions};
use std::io::Write as _;

/// The kernel's CPU-latency request device.
pub const DEVICE: &str = "/dev/cpu_dma_latency";

/// A held request of 0 µs: the cores poll instead of halting until this is dropped.
#[derive(Debug)]
pub struct ShallowIdle {
    _device: File,
}

/// Whether this process may hold the request (the device opens for writing; the
/// kernel makes it root's, mode 0600). Opening alone asks nothing of the cores.
pub fn permitted() -> bool {
    OpenOptions::new().write(true).open(DEVICE).is_ok()
}

/// Holds the request at 0 µs: the device opened, 0 written as the kernel's native
/// 32-bit integer.
pub fn hold() -> std::io::Result<ShallowIdle> {
    let mut device = OpenOptions::new().write(true).open(DEVICE)?;
    device.write_all(&0i32.to_ne_bytes())?;
    Ok(ShallowIdle { _device: device })
}

/// Resolves the run's `rt.idle_states` on this machine ([`RunConfig::resolve_idle_states`]
/// given [`permitted`]): what was chosen, and why.
pub fn resolve(cfg: &mut RunConfig) -> IdleChoice {
    let permitted =
        cfg.rt.idle_states == IdleStates::Auto && cfg.mode == ClockMode::Realtime && permitted();
    cfg.resolve_idle_states(permitted)
}

/// A realtime run resolved to `shallow` holds the request for as long as the value is
/// kept; any other run holds nothing.
pub fn hold_for(cfg: &RunConfig) -> std::io::Result<Option<ShallowIdle>> {
    if cfg.mode == ClockMode::Realtime && cfg.rt.idle_states == IdleStates::Shallow {
        hold().map(Some)
    } else {
        Ok(None)
    }
}

/// `shallow` asked for where the request cannot be held is refused before anything
/// starts.
pub fn check(cfg: &RunConfig) -> Result<(), ConfigError> {
    if cfg.mode == ClockMode::Realtime && cfg.rt.idle_states == IdleStates::Shallow {
        if let Err(e) = OpenOptions::new().write(true).open(DEVICE) {
            return Err(crate::config::out_of_range(
                "rt.idle_states",
                "shallow",
                format!("keeping the cores from halting means holding {DEVICE} open for writing, and this process cannot ({e}); it needs root (the kernel makes the device root's). Run as root, or leave it to the OS: --idle-states os (or auto, which takes shallow only where it may)"),
            ));
        }
    }
    Ok(())
}

/// The idle states of a resolved run in a few words, for the closing line.
pub fn words(cfg: &RunConfig) -> &'static str {
    match (cfg.mode, cfg.rt.idle_states) {
        (ClockMode::Realtime, IdleStates::Shallow) => "cores kept from halting (cpu_dma_latency 0)",
        (ClockMode::Realtime, _) => "idle states the OS's",
        (ClockMode::Lockstep, _) => "",
    }
}
