//! How deep the cores may sleep while a realtime run lasts (`rt.idle_states`): the
//! kernel's CPU-latency request, `/dev/cpu_dma_latency` (PM QoS). A process that writes
//! a latency to the device and keeps it open keeps every core out of the idle states
//! that take longer than that to leave; a request of 0 µs leaves only polling. The
//! request lives as long as the file descriptor, so it ends with the process that holds
//! it, cleanly or not: nothing to restore, nothing left behind. cyclictest holds it at 0
//! by default for the same reason.

use edrm_config::config::{ClockMode, ConfigError, IdleStates, LaunchChoice, RunConfig};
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
    open_device().is_ok()
}

/// The device opened for writing (which registers a request of no constraint).
fn open_device() -> std::io::Result<File> {
    OpenOptions::new().write(true).open(DEVICE)
}

/// Whether run `cfg` holds the request: a realtime run resolved (or asked) `shallow`.
fn holds(cfg: &RunConfig) -> bool {
    cfg.mode == ClockMode::Realtime && cfg.rt.idle_states == IdleStates::Shallow
}

/// Holds the request at 0 µs: the device opened, 0 written as the kernel's native
/// 32-bit integer.
pub fn hold() -> std::io::Result<ShallowIdle> {
    let mut device = open_device()?;
    device.write_all(&0i32.to_ne_bytes())?;
    Ok(ShallowIdle { _device: device })
}

/// Resolves the run's `rt.idle_states` on this machine ([`RunConfig::resolve_idle_states`]
/// given [`permitted`]): what was chosen, and why.
pub fn resolve(cfg: &mut RunConfig) -> LaunchChoice {
    let permitted =
        cfg.rt.idle_states == IdleStates::Auto && cfg.mode == ClockMode::Realtime && permitted();
    cfg.resolve_idle_states(permitted)
}

/// A realtime run resolved to `shallow` holds the request for as long as the value is
/// kept; any other run holds nothing.
pub fn hold_for(cfg: &RunConfig) -> std::io::Result<Option<ShallowIdle>> {
    if holds(cfg) {
        hold().map(Some)
    } else {
        Ok(None)
    }
}

/// `shallow` asked for where the request cannot be held is refused before anything
/// starts.
pub fn check(cfg: &RunConfig) -> Result<(), ConfigError> {
    if holds(cfg) {
        if let Err(e) = open_device() {
            return Err(edrm_config::config::out_of_range(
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
    match cfg.mode {
        _ if holds(cfg) => "cores kept from halting (cpu_dma_latency 0)",
        ClockMode::Realtime => "idle states the OS's",
        ClockMode::Lockstep => "",
    }
}
