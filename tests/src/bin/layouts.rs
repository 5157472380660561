//! `layouts`: the Rust side of the Python SDK's checks, as JSON on stdout — each
//! mirrored message's iceoryx2 type name, size, alignment and field offsets, and
//! SipHash-2-4 command tags under fixed keys, and the loop services' settings
//! (`sdk/python/tests`). Not a stack process.

use iceoryx2::prelude::ZeroCopySend;
use iceoryx2::service::static_config::message_type_details::{TypeDetail, TypeVariant};
use serde_json::json;
use std::mem::{align_of, offset_of, size_of};
use wire::messages::{JointCommand, JointState, Roster};

/// The name iceoryx2 gives `T` in a service's type details (what a Python port must
/// match).
fn type_name<T: ZeroCopySend>() -> String {
    TypeDetail::new::<T>(TypeVariant::FixedSize)
        .type_name()
        .to_string()
}

macro_rules! layout {
    ($t:ty, $($f:ident),+) => {
        json!({
            "type_name": type_name::<$t>(),
            "size": size_of::<$t>(),
            "align": align_of::<$t>(),
            "fields": { $(stringify!($f): offset_of!($t, $f)),+ },
        })
    };
}

fn main() {
    let messages = json!({
        "JointState": layout!(JointState, seq, t_s, joints, flags, q_rad, qd_rad_s, ia_a, applied,
            applied_seq, deadline_misses, late_commands, guard_clamped, guard_refused,
            deadline_ns, wake_ns, cmd_recv_ns, publish_ns),
        "JointCommand": layout!(JointCommand, seq, instance_id, joint, law, value, law_state,
            state_publish_ns, recv_ns, compute_ns, publish_ns, tag),
        "Roster": layout!(Roster, version, from_seq, active, prev_active, standby, spares),
    });
    // Tags over commands that vary every field, under keys with every byte different.
    let mut tags = Vec::new();
    for i in 0..8u64 {
        let key: [u8; 16] =
            std::array::from_fn(|b| (b as u8).wrapping_mul(17).wrapping_add(i as u8 * 31));
        let c = JointCommand {
            seq: 1000 * i + 7,
            instance_id: i + 1,
            joint: (i % 2) as u32,
            law: if i % 3 == 0 {
                1
            } else {
                edrm_config::config::external_code("pid-bemf")
            },
            value: -3.25 + i as f64 * 1.0e-3,
            law_state: [i as f64, f64::NAN, -0.0, 1e300],
            state_publish_ns: 123_456_789 * i,
            recv_ns: 2 * i + 1,
            compute_ns: 3 * i,
            publish_ns: u64::MAX - i,
            tag: 0,
        };
        tags.push(json!({
            "key": key.to_vec(),
            "command": {
                "seq": c.seq, "instance_id": c.instance_id, "joint": c.joint, "law": c.law,
                "value_bits": c.value.to_bits(),
                "law_state_bits": c.law_state.map(f64::to_bits).to_vec(),
                "state_publish_ns": c.state_publish_ns, "recv_ns": c.recv_ns,
                "compute_ns": c.compute_ns, "publish_ns": c.publish_ns,
            },
            "tag": wire::auth::tag_command(&key, &c),
        }));
    }
    let laws: Vec<_> = ["pbvc1", "pbvc2", "torque", "pid-bemf", "a"]
        .iter()
        .map(|n| json!({"name": n, "code": edrm_config::config::LawId::parse(n).map(|l| l.code()).unwrap_or(0)}))
        .collect();
    use ipc_types::services::{COMMANDS_SERVICE, ROSTER_SERVICE, STATE_SERVICE};
    let services =
        json!({"state": STATE_SERVICE, "commands": COMMANDS_SERVICE, "roster": ROSTER_SERVICE});
    println!(
        "{}",
        json!({"messages": messages, "tags": tags, "law_codes": laws, "services": services})
    );
}
