"""The run's doorbells (``ipc_types::bells``): how a writer wakes its reader.

One page of shared memory per run, ``/dev/shm/edrm-bells.<uid>.<run id>``, holds a bell
per reader (the controllers, the supervisor, the plant), a 64-byte line each: a ``u32``
sequence the readers sleep on (a futex) and a ``u32`` count of sleepers. A writer
publishes its sample, then rings: it adds one to the sequence and wakes the sleepers. A
reader counts itself a sleeper, reads the sequence, checks its data and, if there is
none, sleeps on the sequence with an absolute deadline.

Python has no atomic read-modify-write on shared memory, so both the ring and the count
are done by the kernel (``FUTEX_WAKE_OP``: add, then wake, under the futex's lock); the
Rust processes use atomics on the same words. Every process holds a shared ``flock`` on
the page while it uses it; the last one to leave removes it.
"""

import ctypes
import errno
import fcntl
import mmap
import os
import platform
import time
from typing import Any, Callable

#: The bells' lines, in the page's order (``Wake::index``).
CONTROLLERS, SUPERVISOR, PLANT = 0, 1, 2
BELL_STRIDE = 64
PAGE_LEN = 4096

_SYS_FUTEX = {"x86_64": 202, "aarch64": 98}
_FUTEX_WAKE_OP = 5
_FUTEX_WAIT_BITSET = 9
_MATCH_ANY = 0xFFFFFFFF
_INT_MAX = 0x7FFFFFFF


def _op_add(n: int) -> int:
    """``FUTEX_OP(FUTEX_OP_ADD, n, FUTEX_OP_CMP_EQ, 0)``: add ``n`` (12-bit, signed)."""
    return (1 << 28) | ((n & 0xFFF) << 12)


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def page_path(run_id: str) -> str:
    return f"/dev/shm/edrm-bells.{os.getuid()}.{run_id}"


class Bells:
    """The run's page of bells, mapped (``Bells::open``)."""

    _map: mmap.mmap | None
    _words: "list[tuple[ctypes.c_uint32, ctypes.c_uint32]]"

    def __init__(self, run_id: str) -> None:
        machine = platform.machine()
        if machine not in _SYS_FUTEX:
            raise RuntimeError(f"the doorbells need futex(2); its number on {machine} is not known here")
        self._sys_futex = _SYS_FUTEX[machine]
        self._libc = ctypes.CDLL(None, use_errno=True)
        self._libc.syscall.restype = ctypes.c_long
        self.path = page_path(run_id)
        for _ in range(200):
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC, 0o600)
            try:
                fcntl.flock(fd, fcntl.LOCK_SH | fcntl.LOCK_NB)
            except BlockingIOError:
                # The run's last process is removing it: open the next one.
                os.close(fd)
                time.sleep(0.001)
                continue
            held = os.fstat(fd)
            try:
                now = os.stat(self.path)
            except FileNotFoundError:
                now = None
            if now is None or (now.st_ino, now.st_dev) != (held.st_ino, held.st_dev):
                os.close(fd)
                continue
            if held.st_size < PAGE_LEN:
                os.ftruncate(fd, PAGE_LEN)
            self._fd = fd
            self._map = mmap.mmap(fd, PAGE_LEN, mmap.MAP_SHARED, mmap.PROT_READ | mmap.PROT_WRITE)
            self._words = [
                (
                    ctypes.c_uint32.from_buffer(self._map, i * BELL_STRIDE),
                    ctypes.c_uint32.from_buffer(self._map, i * BELL_STRIDE + 4),
                )
                for i in range(3)
            ]
            return
        raise RuntimeError(f"{self.path}: another process kept creating or removing it; retry")

    def _futex(
        self,
        word: ctypes.c_uint32,
        op: int,
        val: int,
        timeout_or_val2: Any,
        word2: ctypes.c_uint32 | None,
        val3: int,
    ) -> int:
        r = self._libc.syscall(
            ctypes.c_long(self._sys_futex),
            ctypes.c_void_p(ctypes.addressof(word)),
            ctypes.c_int(op),
            ctypes.c_uint32(val),
            timeout_or_val2,
            ctypes.c_void_p(ctypes.addressof(word2) if word2 is not None else 0),
            ctypes.c_uint32(val3),
        )
        return int(r) if r >= 0 else -ctypes.get_errno()

    def ring(self, who: int) -> None:
        """Rings ``who``'s bell: one more on its sequence, and its sleepers woken."""
        seq, _ = self._words[who]
        self._futex(seq, _FUTEX_WAKE_OP, _INT_MAX, ctypes.c_void_p(0), seq, _op_add(1))

    def sleep_until(self, who: int, ready: Callable[[], bool], until_ns: int) -> None:
        """Sleeps on ``who``'s bell until it rings or ``until_ns`` (``time.monotonic_ns``)
        passes, unless ``ready()`` holds; may return early, so callers re-check."""
        seq, sleepers = self._words[who]
        self._futex(sleepers, _FUTEX_WAKE_OP, 0, ctypes.c_void_p(0), sleepers, _op_add(1))
        try:
            seen = seq.value
            if not ready():
                ts = _Timespec(until_ns // 1_000_000_000, until_ns % 1_000_000_000)
                r = self._futex(seq, _FUTEX_WAIT_BITSET, seen, ctypes.byref(ts), None, _MATCH_ANY)
                if r < 0 and -r not in (errno.EAGAIN, errno.ETIMEDOUT, errno.EINTR):
                    raise OSError(-r, f"futex wait on {self.path}")
        finally:
            self._futex(sleepers, _FUTEX_WAKE_OP, 0, ctypes.c_void_p(0), sleepers, _op_add(-1))

    def close(self) -> None:
        """Unmaps the page; the last process of the run removes it."""
        if getattr(self, "_map", None) is None:
            return
        self._words = []
        if self._map is not None:
            self._map.close()
        self._map = None
        try:
            fcntl.flock(self._fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            held = os.fstat(self._fd)
            now = os.stat(self.path)
            if (now.st_ino, now.st_dev) == (held.st_ino, held.st_dev):
                os.unlink(self.path)
        except OSError:
            pass  # others still hold it, or it is gone already
        os.close(self._fd)

    def __del__(self) -> None:
        self.close()
