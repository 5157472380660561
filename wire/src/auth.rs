//! Authenticated commands. iceoryx2 0.10 has no access control beyond file modes, and
//! any process of the same user can open a run's services (and, iceoryx2 issue #906,
//! write into segments it subscribes to). So a command counts only if it carries a tag
//! that only its sender can compute: SipHash-2-4 under a 128-bit key the supervisor draws
//! for each child (`edrm_os::keys`) and hands it through an inherited pipe — never argv, the
//! environment or a file, so a process that merely shares the user cannot read it from
//! `/proc/PID/cmdline`, `environ` or the disk. The tag covers every other field of the
//! message, the sequence number among them: a command read off the shared memory cannot
//! be replayed for another period, and one altered in place no longer verifies.
//!
//! Controllers tag their [`JointCommand`]s with their own key (the supervisor's gate
//! knows every instance's); the supervisor tags its [`PlantCommand`]s with the plant's
//! key. A message whose tag does not verify is refused and counted.

use crate::messages::{JointCommand, PlantCommand};
use siphasher::sip::SipHasher24;
use std::hash::Hasher as _;

/// A per-process key.
pub type Key = [u8; 16];

/// The environment variable naming the descriptor a child reads its key from (the
/// number only; the key itself is in the pipe).
pub const KEY_FD_ENV: &str = "EDRM_KEY_FD";

fn hasher(key: &Key) -> SipHasher24 {
    SipHasher24::new_with_key(key)
}

/// The tag of a controller's command (every field but `tag`).
pub fn tag_command(key: &Key, c: &JointCommand) -> u64 {
    let mut h = hasher(key);
    h.write_u64(c.seq);
    h.write_u64(c.instance_id);
    h.write_u32(c.joint);
    h.write_u32(c.law);
    h.write_u64(c.value.to_bits());
    for x in c.law_state {
        h.write_u64(x.to_bits());
    }
    h.write_u64(c.state_publish_ns);
    h.write_u64(c.recv_ns);
    h.write_u64(c.compute_ns);
    h.write_u64(c.publish_ns);
    h.finish()
}

/// The tag of a plant command (every field but `tag`).
pub fn tag_plant(key: &Key, c: &PlantCommand) -> u64 {
    let mut h = hasher(key);
    h.write_u32(c.kind);
    h.write_u32(c.answered_mask);
    h.write_u64(c.seq);
    for x in c.values {
        h.write_u64(x.to_bits());
    }
    h.write_u64(c.start_ns);
    h.write_u64(c.last_cmd_recv_ns);
    h.write_u64(c.publish_ns);
    h.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tag_verifies_only_under_its_key_and_covers_every_field() {
        let (k1, k2): (Key, Key) = ([1; 16], [2; 16]);
        let mut c = JointCommand {
            seq: 7,
            instance_id: 3,
            joint: 1,
            law: 1,
            value: 2.5,
            law_state: [0.1, 0.2, 0.3, 0.4],
            state_publish_ns: 1,
            recv_ns: 2,
            compute_ns: 3,
            publish_ns: 4,
            tag: 0,
        };
        let t = tag_command(&k1, &c);
        assert_ne!(t, tag_command(&k2, &c));
        // Every field but the tag, each entry of the arrays, one bit at a time.
        let flip = |x: f64| f64::from_bits(x.to_bits() ^ 1);
        type Change<T> = Box<dyn Fn(&mut T)>;
        let mut changes: Vec<Change<JointCommand>> = vec![
            Box::new(|c| c.seq ^= 1),
            Box::new(|c| c.instance_id ^= 1),
            Box::new(|c| c.joint ^= 1),
            Box::new(|c| c.law ^= 1),
            Box::new(move |c| c.value = flip(c.value)),
            Box::new(|c| c.state_publish_ns ^= 1),
            Box::new(|c| c.recv_ns ^= 1),
            Box::new(|c| c.compute_ns ^= 1),
            Box::new(|c| c.publish_ns ^= 1),
        ];
        for i in 0..4 {
            changes.push(Box::new(move |c| c.law_state[i] = flip(c.law_state[i])));
        }
        assert_eq!(
            changes.len(),
            13,
            "10 fields, law_state's 4 entries, less the tag"
        );
        for change in &changes {
            let mut d = c;
            change(&mut d);
            assert_ne!(tag_command(&k1, &d), t);
        }
        c.tag = 12345; // the tag field itself is not covered
        assert_eq!(tag_command(&k1, &c), t);
        let p = PlantCommand::new(crate::messages::PlantKind::Apply);
        let tp = tag_plant(&k1, &p);
        assert_ne!(tag_plant(&k2, &p), tp);
        let mut plant_changes: Vec<Change<PlantCommand>> = vec![
            Box::new(|p| p.kind ^= 1),
            Box::new(|p| p.answered_mask ^= 1),
            Box::new(|p| p.seq ^= 1),
            Box::new(|p| p.start_ns ^= 1),
            Box::new(|p| p.last_cmd_recv_ns ^= 1),
            Box::new(|p| p.publish_ns ^= 1),
        ];
        for j in 0..edrm_config::MAX_JOINTS {
            plant_changes.push(Box::new(move |p| p.values[j] = flip(p.values[j])));
        }
        for change in &plant_changes {
            let mut d = p;
            change(&mut d);
            assert_ne!(tag_plant(&k1, &d), tp);
        }
        let mut d = p;
        d.tag = 99;
        assert_eq!(tag_plant(&k1, &d), tp);
    }
}
