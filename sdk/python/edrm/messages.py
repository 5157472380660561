"""The stack's messages as ctypes structures, mirroring ``wire/src/messages.rs``.

Same field order, types and ``#[repr(C)]`` layout, and the same iceoryx2 type names
(``type_name()``), so a Python process reads and writes the Rust processes' samples in
place. ``tests/test_sdk.py`` (``test_every_message_has_the_rust_layout_and_type_name``) fails if a size, an offset or a type name differs from
the Rust definitions (it asks the Rust side: the ``layouts`` binary).
"""

import ctypes

#: The largest number of joints (``edrm_config::MAX_JOINTS``).
MAX_JOINTS = 8

#: ``JointState.flags``: the last state of the run; nobody answers it.
STATE_FINAL = 1

#: Wire codes of the built-in laws (``LawKind::code``).
BUILTIN_LAW_CODES = {"pbvc1": 1, "pbvc2": 2, "torque": 3}
#: The top bit of an external law's code (``EXTERNAL_CODE_BIT``).
EXTERNAL_CODE_BIT = 0x8000_0000

_F8 = ctypes.c_double * MAX_JOINTS
_U8x8 = ctypes.c_uint64 * MAX_JOINTS


def law_code(name: str) -> int:
    """The wire code of law ``name`` (``LawId::code``): 1-3 for a built-in law, else the
    FNV-1a-32 hash of its UTF-8 bytes with the top bit set."""
    if name in BUILTIN_LAW_CODES:
        return BUILTIN_LAW_CODES[name]
    h = 0x811C9DC5
    for b in name.encode():
        h ^= b
        h = (h * 0x01000193) & 0xFFFFFFFF
    return h | EXTERNAL_CODE_BIT


class JointState(ctypes.Structure):
    """The plant's state at the start of period ``seq`` (``edrm::JointState.v2``)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("t_s", ctypes.c_double),
        ("joints", ctypes.c_uint32),
        ("flags", ctypes.c_uint32),
        ("q_rad", _F8),
        ("qd_rad_s", _F8),
        ("ia_a", _F8),
        ("applied", _F8),
        ("applied_seq", ctypes.c_uint64),
        ("deadline_misses", ctypes.c_uint64),
        ("late_commands", ctypes.c_uint64),
        ("guard_clamped", ctypes.c_uint64),
        ("guard_refused", ctypes.c_uint64),
        ("deadline_ns", ctypes.c_uint64),
        ("wake_ns", ctypes.c_uint64),
        ("cmd_recv_ns", ctypes.c_uint64),
        ("publish_ns", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "edrm::JointState.v2"

    def is_final(self) -> bool:
        return bool(self.flags & STATE_FINAL)


class JointCommand(ctypes.Structure):
    """One joint's command to the supervisor (``edrm::JointCommand.v2``)."""

    _fields_ = [
        ("seq", ctypes.c_uint64),
        ("instance_id", ctypes.c_uint64),
        ("joint", ctypes.c_uint32),
        ("law", ctypes.c_uint32),
        ("value", ctypes.c_double),
        ("law_state", ctypes.c_double * 4),
        ("state_publish_ns", ctypes.c_uint64),
        ("recv_ns", ctypes.c_uint64),
        ("compute_ns", ctypes.c_uint64),
        ("publish_ns", ctypes.c_uint64),
        ("tag", ctypes.c_uint64),
    ]

    @staticmethod
    def type_name() -> str:
        return "edrm::JointCommand.v2"


class Roster(ctypes.Structure):
    """Who controls each joint, each joint's hot standby and the run's ready warm
    spares (``edrm::Roster.v2``; instance ids, 0 = none)."""

    _fields_ = [
        ("version", ctypes.c_uint64),
        ("from_seq", ctypes.c_uint64),
        ("active", _U8x8),
        ("prev_active", _U8x8),
        ("standby", _U8x8),
        ("spares", _U8x8),
    ]

    @staticmethod
    def type_name() -> str:
        return "edrm::Roster.v2"

    def active_for(self, seq: int, joint: int) -> int:
        """The instance in charge of ``joint`` for state ``seq``."""
        return int(self.active[joint] if seq >= self.from_seq else self.prev_active[joint])


#: Every mirrored message, for the layout test.
MESSAGES = [JointState, JointCommand, Roster]
