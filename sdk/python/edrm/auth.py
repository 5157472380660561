"""Authenticated commands, as ``wire/src/auth.rs``: a command counts only if its tag
is SipHash-2-4, under the key the supervisor handed this process, of every other field.
The key comes through an inherited descriptor (``EDRM_KEY_FD``), never argv, the
environment or a file. SipHash-2-4 is written out here (no package needed) and tested
against the reference vectors (``tests/test_sdk.py``, ``test_siphash_matches_the_reference_vector``)."""

import os
import struct
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .messages import JointCommand

#: The environment variable naming the descriptor the key is read from.
KEY_FD_ENV = "EDRM_KEY_FD"

_M = 0xFFFFFFFFFFFFFFFF


def _rotl(x: int, b: int) -> int:
    return ((x << b) | (x >> (64 - b))) & _M


def siphash24(key: bytes, data: bytes) -> int:
    """SipHash-2-4 of ``data`` under the 16-byte ``key`` (Aumasson and Bernstein, 2012)."""
    k0, k1 = struct.unpack("<QQ", key)
    v0 = k0 ^ 0x736F6D6570736575
    v1 = k1 ^ 0x646F72616E646F6D
    v2 = k0 ^ 0x6C7967656E657261
    v3 = k1 ^ 0x7465646279746573

    def rounds(n: int) -> None:
        nonlocal v0, v1, v2, v3
        for _ in range(n):
            v0 = (v0 + v1) & _M
            v1 = _rotl(v1, 13) ^ v0
            v0 = _rotl(v0, 32)
            v2 = (v2 + v3) & _M
            v3 = _rotl(v3, 16) ^ v2
            v0 = (v0 + v3) & _M
            v3 = _rotl(v3, 21) ^ v0
            v2 = (v2 + v1) & _M
            v1 = _rotl(v1, 17) ^ v2
            v2 = _rotl(v2, 32)

    n = len(data)
    whole = n - n % 8
    for (m,) in struct.iter_unpack("<Q", data[:whole]):
        v3 ^= m
        rounds(2)
        v0 ^= m
    last = ((n & 0xFF) << 56) | int.from_bytes(data[whole:], "little")
    v3 ^= last
    rounds(2)
    v0 ^= last
    v2 ^= 0xFF
    rounds(4)
    return int(v0 ^ v1 ^ v2 ^ v3)


def command_bytes(c: "JointCommand") -> bytes:
    """The bytes a command's tag covers: every field but ``tag``, in order, little-endian
    (what ``tag_command`` feeds the hasher)."""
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
