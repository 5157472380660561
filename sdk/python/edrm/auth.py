"""Authenticated commands, as ``wire/src/auth.rs``: a command counts only if its tag
is SipHash-2-4, under the key the supervisor handed this process, of every other field.
The key comes through an inherited descriptor (``EDRM_KEY_FD``), never argv, the
environment or a file. SipHash-2-4 is written out here (no package needed) and tested
against the reference vectors (``tests/test_sdk.py``, ``test_siphash_matches_the_reference_vector``)."""

import ctypes
import os
import struct
import sys

from .messages import JointCommand

#: The environment variable naming the descriptor the key is read from.
KEY_FD_ENV = "EDRM_KEY_FD"

_M = 0xFFFFFFFFFFFFFFFF
_LITTLE = sys.byteorder == "little"
#: Where ``tag`` starts: the command's tagged bytes end there.
_TAG_OFFSET: int = JointCommand.tag.offset


def siphash24(key: bytes, data: bytes) -> int:
    """SipHash-2-4 of ``data`` under the 16-byte ``key`` (Aumasson and Bernstein, 2012).

    Its SipRound written once inline, rotations too: a command's tag is most of a Python
    law's answer (measured on this 2-vCPU VM, tags of 96 bytes: 107 µs each with a
    SipRound function and a rotate function, 72–75 µs inline)."""
    k0, k1 = struct.unpack("<QQ", key)
    v0 = k0 ^ 0x736F6D6570736575
    v1 = k1 ^ 0x646F72616E646F6D
    v2 = k0 ^ 0x6C7967656E657261
    v3 = k1 ^ 0x7465646279746573
    m_ = _M
    n = len(data)
    whole = n - n % 8
    last = ((n & 0xFF) << 56) | int.from_bytes(data[whole:], "little")
    # Each message word, then the finish: (word, what the finish adds to v2, SipRounds).
    blocks: list[tuple[int, int, tuple[int, ...]]] = [(m, 0, (0, 1)) for (m,) in struct.iter_unpack("<Q", data[:whole])]
    blocks += [(last, 0, (0, 1)), (0, 0xFF, (0, 1, 2, 3))]
    for m, fin, rounds in blocks:
        v3 ^= m
        v2 ^= fin
        for _ in rounds:
            v0 = (v0 + v1) & m_
            v1 = (((v1 << 13) | (v1 >> 51)) & m_) ^ v0
            v0 = ((v0 << 32) | (v0 >> 32)) & m_
            v2 = (v2 + v3) & m_
            v3 = (((v3 << 16) | (v3 >> 48)) & m_) ^ v2
            v0 = (v0 + v3) & m_
            v3 = (((v3 << 21) | (v3 >> 43)) & m_) ^ v0
            v2 = (v2 + v1) & m_
            v1 = (((v1 << 17) | (v1 >> 47)) & m_) ^ v2
            v2 = ((v2 << 32) | (v2 >> 32)) & m_
        v0 ^= m
    return int(v0 ^ v1 ^ v2 ^ v3)


def command_bytes(c: "JointCommand") -> bytes:
    """The bytes a command's tag covers: every field but ``tag``, in order, little-endian
    (what ``tag_command`` feeds the hasher). On a little-endian machine that is the
    struct's own memory up to ``tag`` (the layout has no padding: ``messages``'s layout
    test), read in one copy; else packed field by field."""
    if _LITTLE:
        return ctypes.string_at(ctypes.addressof(c), _TAG_OFFSET)
    return struct.pack(
        "<QQIIQ4QQQQQ",
        c.seq,
        c.instance_id,
        c.joint,
        c.law,
        struct.unpack("<Q", struct.pack("<d", c.value))[0],
        *(struct.unpack("<Q", struct.pack("<d", x))[0] for x in c.law_state),
        c.state_publish_ns,
        c.recv_ns,
        c.compute_ns,
        c.publish_ns,
    )


def tag_command(key: bytes, c: "JointCommand") -> int:
    """The tag of a controller's command (``auth::tag_command``)."""
    return siphash24(key, command_bytes(c))


def inherited_key() -> bytes:
    """Reads the key the supervisor handed this process and closes the descriptor."""
    given = os.environ.get(KEY_FD_ENV)
    if given is None or not given.isdigit():
        raise RuntimeError(
            f"no {KEY_FD_ENV}: this process takes its key from the supervisor that starts it "
            "(`supervisor run`, `supervisor swap --exec`), not from the command line"
        )
    fd = int(given)
    key = b""
    try:
        while len(key) < 16:
            chunk = os.read(fd, 16 - len(key))
            if not chunk:
                raise RuntimeError(
                    f"reading the key from descriptor {fd} failed after {len(key)} of 16 bytes"
                )
            key += chunk
    finally:
        os.close(fd)
    return key
