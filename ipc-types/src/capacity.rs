//! Whether this machine can hold a run's shared memory: /dev/shm's room and the
//! address-space limit, against what the run's services need
//! ([`crate::services::shm_need_bytes`]). Checked before anything is written or started.

use edrm_config::config::{ConfigError, RunConfig};
use edrm_os::rt::SHM_DIR;

/// Whether /dev/shm can hold run `cfg` ([`crate::services::shm_need_bytes`]) and is
/// writable: checked before anything is written or started, so a small or read-only
/// /dev/shm is a refusal naming the size and the fix, not processes killed by SIGBUS
/// or iceoryx2's "UnableToGenerateUniqueNodeId" after the run's files were written.
pub fn check_shm(cfg: &RunConfig) -> Result<(), ConfigError> {
    let dir = std::path::Path::new(SHM_DIR);
    let need = crate::services::shm_need_bytes(cfg);
    if let Err(e) = edrm_os::host::probe_writable(dir) {
        return Err(edrm_config::config::out_of_range(
            SHM_DIR,
            "not writable",
            format!("iceoryx2 keeps the run's shared memory there, and a file could not be created in it ({e}). Mount it writable: mount -o remount,rw {SHM_DIR} (a container: --shm-size, or a tmpfs volume on {SHM_DIR}); `supervisor doctor` checks it"),
        ));
    }
    let free = edrm_os::host::fs_free_bytes(dir);
    if let Some(free) = free.filter(|&f| f < need) {
        let mib = |b: u64| format!("{:.1} MiB", b as f64 / (1 << 20) as f64);
        return Err(edrm_config::config::out_of_range(
            SHM_DIR,
            format!("{} free", mib(free)),
            format!("this run needs up to {need} bytes ({}) of shared memory for {} joint(s), {} warm spare(s){} and a replacement per joint during a swap. Give {SHM_DIR} more room (mount -o remount,size=512M {SHM_DIR}; a container: --shm-size=512m), or run fewer spares (--spares 0) or joints", mib(need), cfg.joints.len(), cfg.failover.spares.map_or(cfg.joints.len(), |n| n as usize), if cfg.failover.standby { ", a standby per joint" } else { "" }),
        ));
    }
    Ok(())
}

/// Address space a process of the stack takes besides the shared memory it maps
/// [bytes]: its code, heap, thread stacks and allocator arenas. Measured: a realtime
/// 2-joint run with `--record` runs at `ulimit -v 70000` (KiB), aborts at 50 000.
pub const ADDRESS_SPACE_BASE_BYTES: u64 = 40 << 20;

/// Whether the address-space limit (`ulimit -v`, inherited by every process of the
/// run) leaves each process room for the run's shared memory, which iceoryx2 maps into
/// it, and its own needs ([`ADDRESS_SPACE_BASE_BYTES`]): checked before anything is
/// written, where a low limit used to end the run in a segfault or an allocation abort
/// without a word (issue 36 #14).
pub fn check_address_space(cfg: &RunConfig) -> Result<(), ConfigError> {
    use edrm_os::host;
    let (Some(soft), _) = host::rlimit(host::RLIMIT_AS) else {
        return Ok(());
    };
    let shm = crate::services::shm_need_bytes(cfg);
    let need = shm + ADDRESS_SPACE_BASE_BYTES;
    if soft >= need {
        return Ok(());
    }
    Err(edrm_config::config::out_of_range(
        "the address-space limit (ulimit -v)",
        format!("{} KiB", soft / 1024),
        format!(
            "each process of this run maps up to {} KiB of shared memory and needs about {} KiB of its own: raise it to at least {} KiB (`ulimit -v {}` or `ulimit -v unlimited` in the shell that starts the stack)",
            shm / 1024,
            ADDRESS_SPACE_BASE_BYTES / 1024,
            need.div_ceil(1024),
            need.div_ceil(1024)
        ),
    ))
}
