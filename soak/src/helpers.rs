//! The soak's helper processes (hidden verbs of the supervisor binary): a CPU hog beside
//! the chain, and a rogue process of the same user publishing forged commands.

use ipc_types::services;
use plant::actuation::SplitMix64;
use std::time::{Duration, Instant};
use wire::messages::JointCommand;

/// `supervisor soak-hog --ms N`: spins on the chain's core at normal priority (nice 0,
/// where the soak's nice 10 may be undone: root or CAP_SYS_NICE) for `ms`.
pub fn hog(ms: u64) {
    edrm_os::rt::set_nice(0);
    let core = edrm_os::rt::chain_core();
    let _ = core_affinity::set_for_current(core_affinity::CoreId { id: core });
    let until = Instant::now() + Duration::from_millis(ms);
    let mut x = 0u64;
    while Instant::now() < until {
        for _ in 0..10_000 {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
    }
}

/// What the rogue commands [V]: a value no law forwards as accepted (the paper's limit,
/// which a law reaches only clamped), so the check can tell whether one got through.
pub const ROGUE_VOLTS: f64 = 40.0;

/// `supervisor soak-rogue --run-id ID --joint J --ms N`: for `ms`, answers every state of
/// run `run_id` with a forged command of [`ROGUE_VOLTS`] for joint `joint`, claiming instance ids
/// 1 to 4 in turn (the first controllers' own) with guessed tags, as a process of the
/// same user could. Returns how many it sent.
pub fn rogue(run_id: &str, joint: u32, ms: u64) -> anyhow::Result<u64> {
    let node = services::node(run_id, &format!("rogue-{}", std::process::id()))?;
    let states = services::subscriber(&services::state(&node, run_id)?, 64, "rogue state")?;
    let publisher = services::publisher(&services::commands(&node, run_id)?, "rogue command")?;
    let bells = ipc_types::bells::Bells::open(run_id)?;
    let until = Instant::now() + Duration::from_millis(ms);
    let mut rng = SplitMix64::new(u64::from(std::process::id()));
    let mut sent = 0u64;
    while Instant::now() < until {
        let mut busy = false;
        while let Some(sample) = states.receive()? {
            let s = *sample;
            busy = true;
            let c = JointCommand {
                seq: s.seq,
                instance_id: 1 + sent % 4,
                joint,
                law: 1,
                value: ROGUE_VOLTS,
                law_state: [0.0; 4],
                state_publish_ns: s.publish_ns,
                recv_ns: 0,
                compute_ns: 0,
                publish_ns: 0,
                tag: rng.next_u64(),
            };
            services::send(&publisher, c, &mut 0)?;
            sent += 1;
        }
        if busy {
            bells.ring(ipc_types::bells::Wake::Supervisor);
        } else {
            std::thread::sleep(Duration::from_micros(200));
        }
    }
    Ok(sent)
}
