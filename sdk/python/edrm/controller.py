"""A controller process of the edrm stack around a Python law, as the Rust SDK
(``controller::sdk``) builds one around a Rust law.

The protocol (docs/GUIDE.md, "Write your own controller"):

- ``EXE --describe`` prints ``{"protocol": 1, "name", "equation", "gains": [...]}``.
- ``EXE --config FILE --joint J --law NAME --instance-id ID [--shadow] [--gains
  NAME=VALUE,...]`` runs it: the key is 16 bytes on the descriptor ``EDRM_KEY_FD``
  names; it answers every ``edrm::JointState.v2`` with one ``edrm::JointCommand.v2``
  tagged under the key, wakes the supervisor, follows the controller in charge while it
  is a shadow (state import for the same law, back-calculation otherwise), takes over
  when the roster names it, and exits 0 after the final state, 3 when stopped before
  (SIGTERM, or its supervisor died), 2 on an error (said on stderr).
- ``EXE --config FILE --spare --instance-id ID`` is a warm spare (``wire::spare``):
  its ports open, one byte on the descriptor ``EDRM_READY_FD`` names, then one JSON line
  on stdin (``joint``, ``law``, ``gains``, ``from_seq``, ``instance_id``) makes it that
  joint's shadow; SIGUSR1 retires that life (counters written, ready again); end of
  input, unused, exits 0.
"""

import argparse
import ctypes
import faulthandler
import json
import math
import os
import resource
import signal
import sys
import time
from dataclasses import dataclass, field
from types import FrameType
from abc import ABC, abstractmethod
from typing import Any, Callable, NamedTuple

from . import auth, bells
from .messages import MAX_JOINTS, JointState, Roster, JointCommand, law_code

PROTOCOL = 1
#: Other instances' recent commands a shadow remembers, by sequence (``RECENT``).
RECENT = 16
# Service settings, as ``ipc-types/src/services.rs`` opens them (``STATE_SERVICE``,
# ``COMMANDS_SERVICE``, ``ROSTER_SERVICE``; ``test_sdk`` checks them against the Rust).
STATE_BUFFER = 256
COMMAND_BUFFER = 64 * MAX_JOINTS
MAX_COMMAND_PUBLISHERS = 3 * MAX_JOINTS
MAX_NODES = MAX_COMMAND_PUBLISHERS + 8
SERVICES: dict[str, dict[str, int]] = {
    "state": {
        "max_publishers": 1,
        "max_subscribers": MAX_COMMAND_PUBLISHERS + 4,
        "max_nodes": MAX_NODES,
        "subscriber_max_buffer_size": STATE_BUFFER,
        "history_size": 1,
    },
    "commands": {
        "max_publishers": MAX_COMMAND_PUBLISHERS,
        "max_subscribers": MAX_COMMAND_PUBLISHERS + 2,
        "max_nodes": MAX_NODES,
        "subscriber_max_buffer_size": COMMAND_BUFFER,
        "history_size": 0,
    },
    "roster": {
        "max_publishers": 1,
        "max_subscribers": MAX_COMMAND_PUBLISHERS + 2,
        "max_nodes": MAX_NODES,
        "subscriber_max_buffer_size": 16,
        "history_size": 1,
    },
}
#: The longest single wait [ns], so the loop notices a stop (``wait::MAX_WAIT``).
WAIT_SLICE_NS = 100_000_000


class JointInput(NamedTuple):
    """What a law sees each period (``laws::JointInput``)."""

    t_s: float
    """Time of the sample [s]"""
    q_rad: float
    """Joint position q [rad]"""
    qd_rad_s: float
    """Joint velocity q̇ [rad/s]"""
    applied_v: float
    """The voltage the plant applied over the previous period [V]"""


class Law(ABC):
    """One joint's law. Implement ``step`` (a law without it cannot be made); override
    the other three for a bumpless hand-over (defaults: no state, no estimate to
    shift)."""

    @abstractmethod
    def step(self, x: JointInput) -> float:
        """The voltage to apply over the coming period [V]."""

    def export_state(self) -> list[float]:
        """Up to 4 numbers a successor of the same law continues from."""
        return [0.0, 0.0, 0.0, 0.0]

    def import_state(self, values: list[float]) -> None:
        """Takes over the state exported by another instance of the same law."""

    def shift_estimate(self, dv_v: float) -> None:
        """Moves the law's output by ``dv_v`` at any input (back-calculation from
        another law's applied voltage)."""


@dataclass
class Gain:
    """A gain: name, unit, default and the range a value must lie in."""

    name: str
    unit: str
    default: float
    min: float = -sys.float_info.max
    max: float = sys.float_info.max


@dataclass
class Description:
    """What ``--describe`` says of the law."""

    name: str
    equation: str
    gains: list[Gain] = field(default_factory=list)

    def to_json(self) -> str:
        return json.dumps(
            {
                "protocol": PROTOCOL,
                "name": self.name,
                "equation": self.equation,
                "gains": [g.__dict__ for g in self.gains],
                "spares": True,
            },
            ensure_ascii=False,
        )

    def gains_with(self, spec: str, configured: dict[str, float]) -> dict[str, float]:
        """The gains: the run configuration's (``joints[j].gains.<law>``) where it has
        them, else the defaults; then ``spec`` (``NAME=VALUE,...``) over them, each
        value checked against its gain's range."""
        out = {g.name: float(configured.get(g.name, g.default)) for g in self.gains}
        for item in (s.strip() for s in spec.split(",")):
            if not item:
                continue
            name, eq, value = item.partition("=")
            name = name.strip()
            if not eq:
                raise ValueError(f"gain {item!r}: expected NAME=VALUE")
            try:
                v = float(value)
            except ValueError:
                raise ValueError(f"gain {item!r}: {value.strip()!r} is not a number") from None
            if not math.isfinite(v):
                raise ValueError(f"gain {item!r}: the value must be a finite number")
            g = next((g for g in self.gains if g.name == name), None)
            if g is None:
                known = ", ".join(g.name for g in self.gains) or "none"
                raise ValueError(
                    f"gain {name!r} does not exist for law {self.name} (its gains: {known})"
                )
            if not g.min <= v <= g.max:
                raise ValueError(
                    f"gain {name} = {v:g} of law {self.name} is outside its range "
                    f"[{g.min:g}, {g.max:g}] {g.unit}"
                )
            out[name] = v
        return out


@dataclass
class Setup:
    """What a law is built from."""

    cfg: dict[str, Any]
    """The run configuration (``config.json``: rate, scenario, joints' links, motors)"""
    joint: int
    """The joint this controller drives"""
    gains: dict[str, float]
    """The law's gains, checked"""

    @property
    def period_s(self) -> float:
        """The control period [s] (``1 / rate_hz``, as the Rust side computes it)."""
        return 1.0 / float(self.cfg["rate_hz"])

    @property
    def scenario(self) -> str:
        return str(self.cfg["scenario"])

    def gain(self, name: str) -> float:
        return self.gains[name]


class _Signals:
    """What this process's signal handlers set and its loops read (one per process):
    SIGTERM/SIGINT ask it to stop, SIGUSR1 to retire a spare's life."""

    def __init__(self) -> None:
        self.stop = False
        self.retire = False

    def on_term(self, _sig: int | None, _frame: FrameType | None) -> None:
        self.stop = True

    def on_retire(self, _sig: int, _frame: FrameType | None) -> None:
        self.retire = True


_SIGNALS = _Signals()

#: ``prctl(2)``'s option that sets the signal a process gets when its parent dies.
PR_SET_PDEATHSIG = 1


def _interrupted(e: Exception) -> bool:
    """Whether iceoryx2 raised ``e`` because a signal interrupted its call: its
    bindings raise their own error types (a receive's, a wait's) whose text is
    ``InterruptSignal``, and the Python handler may not have run yet."""
    return type(e).__name__ == "InterruptSignal" or str(e) == "InterruptSignal"


def _die_with_parent() -> None:
    """SIGTERM when the supervisor dies (``prctl(PR_SET_PDEATHSIG)``), as the Rust
    processes do; then checks the parent did not die already."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    except (OSError, AttributeError):
        pass
    if os.getppid() == 1:
        _SIGNALS.stop = True


def _can_leave_idle() -> bool:
    """Whether a process put under SCHED_IDLE can come back to the normal class at nice
    0 (``rt::can_leave_idle``): root can; an unprivileged one usually not at all."""
    return os.geteuid() == 0


#: States after a law left the idle class in charge at which it checks, once, that its
#: class is still the one it took (``_Loop.recheck_class``).
CLASS_CHECK_AFTER = 20
#: CPU time a Python law under SCHED_FIFO may run without blocking before the kernel
#: ends it [µs] (RLIMIT_RTTIME: SIGXCPU at this, SIGKILL at twice it); the Rust
#: controllers' is ``rt::RUNAWAY_RT_US``, 20 ms. Why 12.5 × theirs: on this 2-vCPU VM the
#: host takes a vCPU away for tens of milliseconds without the guest counting it as
#: steal, so the time is charged to the task that was running. Measured
#: (``tools/host_cpu_probe.py``: five SipHash tags, a Python answer's work, at
#: SCHED_FIFO every 4 ms on each core, three runs of 20–40 s): median 0.62–0.69 ms of
#: CPU, max 5.5–19 ms, runs of up to 13 consecutive periods at more than 3 × the
#: median, and ``/proc/stat``'s steal 1 tick (10 ms) per core per run. A Python law,
#: whose answer is 300 times a Rust law's, is the one running when that happens: at 20 ms it was ended by SIGXCPU
#: while it still answered (1 run in 4–8 of ``test_prepare`` on such an hour, and a CI
#: run). 250 ms still ends a law stuck in a loop, and the supervisor's liveness bound
#: (20 periods) is what judges one that stops answering. The law runs one priority
#: below the chain, so the chain never waits for it meanwhile.
RUNAWAY_RT_US = 250_000
#: ``defaults::SPLIT_FROM_HZ``: from this rate `placement = "auto"` splits the chain.
SPLIT_FROM_HZ = 5000
#: ``rt::LAUNCH_CPUS_ENV``: the cores the supervisor was given at launch.
LAUNCH_CPUS_ENV = "EDRM_LAUNCH_CPUS"


def _configured_cores() -> int:
    """``rt::configured_cores``: the machine's cores, online or not."""
    try:
        return max(int(os.sysconf("SC_NPROCESSORS_CONF")), 1)
    except (ValueError, OSError):
        return os.cpu_count() or 1


def _controller_cpus(cfg: dict[str, Any], joint: int) -> set[int] | None:
    """The cores a Python law on ``joint`` runs on in the run ``cfg``: its explicit core
    (``rt.controller_cpus``, as ``rt::core_of``), else the split placement's (the odd
    joints' beside the plant on the chain's core, the even joints' on the core before),
    also where the built-in controllers would all share the chain's core (one-core
    placement, ``RunConfig::placement``); ``None`` (the launch's cores) where the run
    leaves its controllers to the scheduler (lockstep, busy polling, `os`) or where its
    processes spin on their cores.

    Why not the built-ins' one core: a Python law's answer costs about 250 µs of CPU
    against the built-in laws' 2 µs, and two of them on one core wait for each other
    (BENCHMARKS.md, "Python laws in charge: their class and core": loop p50 505–806 µs
    and one run with both laws declared failed, against 253–387 µs one per core)."""
    rt = cfg.get("rt") or {}
    explicit = rt.get("controller_cpus") or []
    if explicit:
        return {int(explicit[joint % len(explicit)])}
    placement = rt.get("placement", "auto")
    if cfg.get("wake") == "spin":
        # The chain's processes spin on their cores: a law that blocks is not put on one.
        placement = "os"
    elif placement == "auto":
        placement = "os" if cfg.get("mode") == "lockstep" or cfg.get("wake") == "poll" else "split"
    if placement in ("one-core", "split"):
        chain = _configured_cores() - 1
        return {chain if joint % 2 == 1 else max(chain - 1, 0)}
    given = {int(c) for c in os.environ.get(LAUNCH_CPUS_ENV, "").split(",") if c.strip().isdigit()}
    return {c for c in given if c < _configured_cores()} or None


def _take_role_class(cfg: dict[str, Any], joint: int) -> str | None:
    """A Python law's class and core in the run ``cfg``, as the built-in controllers take
    theirs (``rt::apply``, ``rt::leave_shadow``), with two differences: under
    SCHED_FIFO one priority *below* the chain's, and its core ``_controller_cpus``'s.
    Else the normal class at the run's nice (nice 0 where that is refused). A warning
    when the class or the core could not be had.

    Why below: in the normal class, beside a chain under SCHED_FIFO, a Python law shared
    its core with whatever else ran there in slices of milliseconds (a prepared spare in
    charge went 5–14 periods without an answer several times a second and was declared
    failed in 1 run of 2); at the chain's own priority it held the supervisor and the
    plant behind its answers, which cost about 250 µs (the plant's watchdog fired in 2
    runs of 8). One step below, the chain never waits for it and nothing else delays it."""
    rt = cfg.get("rt") or {}
    cpus = _controller_cpus(cfg, joint)
    if cpus is not None:
        try:
            os.sched_setaffinity(0, cpus)
        except OSError as e:
            return f"could not pin to cores {sorted(cpus)} ({e.strerror}): check that they exist and are in this container's cpuset"
    prio = rt.get("fifo_priority")
    if prio is not None:
        below = max(int(prio) - 1, 1)
        try:
            resource.setrlimit(resource.RLIMIT_RTTIME, (RUNAWAY_RT_US, 2 * RUNAWAY_RT_US))
        except (ValueError, OSError):
            pass  # best effort, as in Rust: a lower limit already in force stays
        try:
            os.sched_setscheduler(0, os.SCHED_FIFO | os.SCHED_RESET_ON_FORK, os.sched_param(below))
            return None
        except OSError as e:
            return (
                f"SCHED_FIFO priority {below} refused ({e.strerror}): run as root, or grant it "
                f"(`ulimit -r {below}`, CAP_SYS_NICE, or rtprio in /etc/security/limits.conf)"
            )
    # At nice 0 where the run's nice was refused, or quieter still where that was too:
    # the supervisor lifts it then, or says so.
    return _to_normal_class(int(rt.get("nice", 0)))


def _to_normal_class(nice: int = 0) -> str | None:
    """Under SCHED_OTHER at ``nice``, else at nice 0 (a waiting spare's class, or a law's
    in a run without SCHED_FIFO); why not, if it could not leave the idle class."""
    try:
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
    except OSError as e:
        return f"could not leave SCHED_IDLE for SCHED_OTHER ({e.strerror}; needs root or CAP_SYS_NICE)"
    for n in dict.fromkeys((nice, 0)):
        try:
            os.setpriority(os.PRIO_PROCESS, 0, n)
            break
        except OSError:
            continue
    return None


def _quiet(idle: bool, cfg: dict[str, Any], joint: int) -> bool:
    """Puts this process under SCHED_IDLE (``idle``), or back in a controller's own class
    (``_take_role_class``); whether it could. A shadow waits in the idle class so that
    its answers, which no period waits for, never take the core from the chain or the
    laws in charge (``rt::apply_as_shadow``, ``rt::leave_shadow``)."""
    if not idle:
        warning = _take_role_class(cfg, joint)
        if warning is not None:
            print(f"controller {joint}: warning: {warning}", file=sys.stderr)
            return False
        return True
    try:
        os.sched_setscheduler(0, os.SCHED_IDLE, os.sched_param(0))
        return True
    except OSError:
        return False


class _Io:
    """The controller's ports (``controller::process::Io``)."""

    def __init__(self, iox2: Any, run_id: str, tag: str, shadow: bool) -> None:
        iox2.set_log_level(iox2.LogLevel.Error)

        def name(leaf: str) -> Any:
            return iox2.ServiceName.new(f"edrm/{run_id}/{leaf}")

        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new(f"edrm/{run_id}/controller-{tag}"))
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        node = self.node

        def service(leaf: str, message: Any) -> Any:
            s = SERVICES[leaf]
            return (
                node.service_builder(name(leaf))
                .publish_subscribe(message)
                .max_publishers(s["max_publishers"])
                .max_subscribers(s["max_subscribers"])
                .max_nodes(s["max_nodes"])
                .subscriber_max_buffer_size(s["subscriber_max_buffer_size"])
                .history_size(s["history_size"])
                .enable_safe_overflow(True)
                .open_or_create()
            )

        state = service("state", JointState)
        commands = service("commands", JointCommand)
        roster = service("roster", Roster)

        self.states = state.subscriber_builder().buffer_size(STATE_BUFFER).create()
        self.publisher = commands.publisher_builder().create()
        self.bells = bells.Bells(run_id)
        self.roster = roster.subscriber_builder().create()
        self.leader = (
            commands.subscriber_builder().buffer_size(COMMAND_BUFFER).create() if shadow else None
        )


class _Loop:
    """The controller's loop (``controller::process::Loop``), with its counters."""

    def __init__(
        self, law: Law, code: int, joint: int, instance: int, shadow: bool, key: bytes, cfg: dict[str, Any]
    ):
        self.law, self.code, self.joint, self.me, self.shadow = law, code, joint, instance, shadow
        self.key = key
        #: The run's configuration: the class and core a controller in charge takes.
        self.cfg = cfg
        #: A shadow goes to the idle class after its first answer (given at the normal
        #: class: a new standby is ready in a few ms) where it can come back from it
        #: (root), never in lockstep (there every period waits for every shadow).
        self.quiet_due = shadow and _quiets(cfg) and _can_leave_idle()
        self.quiet = False
        #: The state at which the class taken out of the idle one is checked once more
        #: (``recheck_class``).
        self.class_check_at: int | None = None
        if not self.quiet_due:
            # In charge from the start, or a shadow that never waits in the idle class:
            # the class of the built-in controllers at once (``rt::apply``).
            _quiet(False, cfg, joint)
        self.roster: Roster | None = None
        self.prev_output: float | None = None
        self.recent: list[JointCommand | None] = [None] * RECENT
        self.counters = {
            "answered": 0,
            "skipped": 0,
            "imported": 0,
            "back_calculated": 0,
            "saw_final": False,
            "took_over": False,
            "took_over_at_seq": 0,
        }

    def follow(self, io: _Io, state: JointState) -> None:
        """Aligns with the controller in charge (``process::follow``)."""
        j = self.joint
        if io.leader is not None:
            while True:
                s = io.leader.receive()
                if s is None:
                    break
                c = s.payload().contents
                if c.joint == j and c.instance_id != self.me:
                    copy = JointCommand()
                    ctypes.pointer(copy)[0] = c
                    self.recent[copy.seq % RECENT] = copy
                del s
        prev = max(state.seq - 1, 0)
        leader = self.roster.active_for(prev, j) if self.roster is not None else None
        c = self.recent[prev % RECENT]
        if (
            c is not None
            and c.seq + 1 == state.seq
            and c.law == self.code
            and (leader is None or c.instance_id == leader)
        ):
            self.law.import_state(list(c.law_state))
            self.counters["imported"] += 1
        elif self.prev_output is not None:
            self.law.shift_estimate(state.applied[j] - self.prev_output)
            self.counters["back_calculated"] += 1

    def answer(self, io: _Io, state: JointState, recv_ns: int, notify: bool) -> None:
        """Answers ``state`` (``Loop::answer``)."""
        last = None
        while True:
            r = io.roster.receive()
            if r is None:
                break
            last = r  # the newest roster only is copied (as in ``newest_state``)
        if last is not None:
            copy = Roster()
            ctypes.pointer(copy)[0] = last.payload().contents
            self.roster = copy
            del last
        j, seq = self.joint, state.seq
        named = self.roster is not None and int(self.roster.active[j]) == self.me
        if named:
            # Named in charge from some state on (the roster comes a few states ahead of
            # the switch): the normal class back at once, and for good.
            self.quiet_due = False
            if self.quiet:
                self.quiet = not _quiet(False, self.cfg, self.joint)
                if not self.quiet:
                    self.class_check_at = seq + CLASS_CHECK_AFTER
            elif self.class_check_at is not None and seq >= self.class_check_at:
                self.class_check_at = None
                self.recheck_class()
        if self.roster is not None:
            in_charge = self.roster.active_for(seq, j) == self.me
        else:
            in_charge = not self.shadow
        n = self.counters
        if in_charge and not n["took_over"] and self.shadow:
            n["took_over"], n["took_over_at_seq"] = True, seq
        t0 = time.monotonic_ns()
        first_in_charge = self.shadow and n["took_over"] and n["took_over_at_seq"] == seq
        if not in_charge or first_in_charge:
            self.follow(io, state)
        value = float(
            self.law.step(JointInput(state.t_s, state.q_rad[j], state.qd_rad_s[j], state.applied[j]))
        )
        law_state = [float(x) for x in self.law.export_state()]
        self.prev_output = value
        c = JointCommand()
        c.seq, c.instance_id, c.joint, c.law, c.value = seq, self.me, j, self.code, value
        for i, x in enumerate((law_state + [0.0, 0.0, 0.0, 0.0])[:4]):
            c.law_state[i] = x
        c.state_publish_ns, c.recv_ns = state.publish_ns, recv_ns
        c.compute_ns = time.monotonic_ns() - t0
        c.publish_ns = time.monotonic_ns()
        c.tag = auth.tag_command(self.key, c)
        io.publisher.send_copy(c)
        if notify:
            io.bells.ring(bells.SUPERVISOR)
        n["answered"] += 1
        if self.quiet_due and not in_charge:
            self.quiet_due = False
            self.quiet = _quiet(True, self.cfg, self.joint)

    def recheck_class(self) -> None:
        """Takes this law's class again if it is no longer the one it took. The
        supervisor lifts a controller it finds in the idle class at its takeover to
        nice 0 from outside (``lift_if_quiet``: a read, then a write); a law that took
        SCHED_FIFO between the two was left at nice 0 for good."""
        want = os.SCHED_FIFO if (self.cfg.get("rt") or {}).get("fifo_priority") is not None else os.SCHED_OTHER
        try:
            now = os.sched_getscheduler(0) & ~os.SCHED_RESET_ON_FORK
        except OSError:
            return
        if now != want:
            print(f"controller {self.joint}: its class was changed from outside (policy {now}): taken again", file=sys.stderr)
            _quiet(False, self.cfg, self.joint)

    def newest_state(self, io: _Io) -> JointState | None:
        """The newest state queued (older ones counted as skipped); if none, waits for
        the plant's wake-up (at most 100 ms) and says ``None``."""
        # Only the newest sample is copied out; an older one is released as the next
        # arrives: copying each cost 8 µs a sample here against 0.6 µs to skip one, so a
        # law 30 states behind after a host stall spent 0.2 ms more of the period before
        # its answer, when it was already late.
        last = None
        while True:
            s = io.states.receive()
            if s is None:
                break
            if last is not None:
                self.counters["skipped"] += 1
            last = s
        newest = None
        if last is not None:
            newest = JointState()
            ctypes.pointer(newest)[0] = last.payload().contents
            del last
        if newest is None and not _SIGNALS.stop:
            states = io.states
            io.bells.sleep_until(
                bells.CONTROLLERS, lambda: states.has_samples(), time.monotonic_ns() + WAIT_SLICE_NS
            )
        return newest


def _parse(argv: list[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(
        description="A controller process of the edrm stack (started by `supervisor run` / `swap --exec`)"
    )
    p.add_argument("--describe", action="store_true", help="print this law's description (JSON) and exit")
    p.add_argument("--config", help="the run configuration the supervisor wrote (JSON)")
    p.add_argument("--joint", type=int, default=0)
    p.add_argument("--law", help="the law the supervisor started it for; must be this one's")
    p.add_argument("--instance-id", type=int, default=0)
    p.add_argument("--shadow", action="store_true")
    p.add_argument("--gains", default="", help="gain overrides NAME=VALUE,...")
    p.add_argument(
        "--spare",
        action="store_true",
        help="start as a warm spare: ports open, then wait on stdin for the supervisor's assignment",
    )
    p.add_argument("--quiet-start", action="store_true", help="(a spare started while the loop runs)")
    return p.parse_args(argv)


def run(about: Description, build: Callable[[Setup], Law], argv: list[str] | None = None) -> int:
    """Runs a controller process for the law ``build`` makes; returns the exit status
    (``sys.exit(edrm.run(...))``)."""
    a = _parse(sys.argv[1:] if argv is None else argv)
    if a.describe:
        print(about.to_json())
        return 0
    signal.signal(signal.SIGTERM, _SIGNALS.on_term)
    signal.signal(signal.SIGINT, _SIGNALS.on_term)
    if a.spare:
        return _spare(a, about, build)
    who = f"controller {about.name} (joint {a.joint}, instance {a.instance_id})"
    try:
        counters = _start(a, about, build)
    except Exception as e:  # noqa: BLE001 - every failure is said and exits 2
        print(f"{who}: error: {e}", file=sys.stderr)
        return 2
    _report(a.config, a.instance_id, who, a.shadow, counters)
    return 0 if counters["saw_final"] else 3


def _report(config: str | None, instance: int, who: str, shadow: bool, counters: dict[str, Any]) -> None:
    """Writes ``controller.ID.json`` beside the configuration and says the summary line
    (``sdk::report``)."""
    if config:
        path = os.path.join(os.path.dirname(config), f"controller.{instance}.json")
        try:
            with open(path, "w") as f:
                json.dump(counters, f, indent=2)
        except OSError as e:
            print(f"{who}: warning: {path} not written: {e}", file=sys.stderr)
    took = counters["took_over"]
    print(
        f"{who}: answered {counters['answered']} states, skipped {counters['skipped']} superseded; "
        f"shadow periods: {counters['imported']} imported, {counters['back_calculated']} back-calculated; "
        + (
            "in charge from the start"
            if not shadow
            else (f"took over at state {counters['took_over_at_seq']}" if took else "never took over")
        ),
        file=sys.stderr,
    )


def _load(config: str) -> dict[str, Any]:
    with open(config) as f:
        cfg = json.load(f)
    if not isinstance(cfg, dict):
        raise ValueError(f"{config}: not a run configuration (a JSON object)")
    return cfg


def _quiets(cfg: dict[str, Any]) -> bool:
    """Whether a shadow of this run waits in the idle class: not in lockstep, where the
    loop waits for every shadow's answer (``rt::apply_as_shadow``)."""
    return cfg.get("mode") != "lockstep"


def _setup(cfg: dict[str, Any], joint: int, about: Description, gains: str | None) -> Setup:
    """The setup of ``about``'s law on ``joint``: its described defaults, the
    configuration's gains for this law over them, ``gains`` over those."""
    joints = cfg["joints"]
    if not 0 <= joint < len(joints):
        raise ValueError(f"joint {joint} is out of range: the arm has {len(joints)} joints")
    configured = joints[joint].get("gains", {}).get(about.name, {})
    return Setup(cfg, joint, about.gains_with(gains or "", configured))


def _iceoryx2() -> Any:
    try:
        import iceoryx2 as iox2  # type: ignore[import-untyped]
    except ImportError as e:
        raise RuntimeError(
            f"{e}: this Python ({sys.executable}) lacks the iceoryx2 wheel; install the SDK into it "
            "(python3 -m venv .venv && .venv/bin/pip install ./sdk/python) and put .venv/bin first in PATH"
        ) from None
    return iox2


def _start(a: argparse.Namespace, about: Description, build: Callable[[Setup], Law]) -> dict[str, Any]:
    if a.law is not None and a.law != about.name:
        raise ValueError(f"started for law {a.law!r}, but this controller runs law {about.name!r}")
    if not a.config:
        raise ValueError("--config is needed (the supervisor starts controllers with it)")
    _die_with_parent()
    cfg = _load(a.config)
    law = build(_setup(cfg, a.joint, about, a.gains))
    key = auth.inherited_key()
    io = _Io(_iceoryx2(), cfg["run_id"], f"{a.joint}-{a.instance_id}", a.shadow)
    lp = _Loop(law, law_code(about.name), a.joint, a.instance_id, a.shadow, key, cfg)
    _run_loop(io, lp, cfg, 0)
    io.bells.close()
    return lp.counters


def _run_loop(io: "_Io", lp: "_Loop", cfg: dict[str, Any], from_seq: int) -> None:
    """Answers states from ``from_seq`` on until the final one, a stop, or (a spare's
    life) a retirement (``process::run_open``); then leaves the loop's class."""
    # A law the kernel ends for running too long without blocking (RLIMIT_RTTIME's
    # SIGXCPU) writes where it was to its log first; the signal's default action, the
    # exit the supervisor reports, follows.
    faulthandler.register(signal.SIGXCPU, chain=True)
    try:
        _answer_states(io, lp, cfg, from_seq)
    finally:
        # The counters, the ports' and the interpreter's tear-down at the idle priority
        # (``process::run_open``): a retired controller exits while the loop runs and
        # must not take a core from it, and under SCHED_FIFO that work, tens of ms
        # without a blocking call, ended in the kernel's SIGXCPU (RLIMIT_RTTIME). A spare
        # retired to wait again does so too where it can come back from the idle class.
        if not lp.counters.get("retired_to_spare") or _can_leave_idle():
            _quiet(True, lp.cfg, lp.joint)


def _answer_states(io: "_Io", lp: "_Loop", cfg: dict[str, Any], from_seq: int) -> None:
    """``_run_loop``'s loop."""
    notify = cfg.get("wake") != "poll"
    last_seq = None
    while True:
        if _SIGNALS.retire:
            _SIGNALS.retire = False
            lp.counters["retired_to_spare"] = True
            break
        try:
            state = lp.newest_state(io)
            if state is None:
                if _SIGNALS.stop:
                    break
                continue
            recv_ns = time.monotonic_ns()
            if state.is_final():
                lp.counters["saw_final"] = True
                break
            if (last_seq is not None and state.seq <= last_seq) or state.seq < from_seq:
                continue
            last_seq = state.seq
            lp.answer(io, state, recv_ns, notify)
        except Exception as e:  # noqa: BLE001 - only an interrupted call, or one after SIGTERM, is a stop
            # Any iceoryx2 call (a receive, a send) raises InterruptSignal when the
            # supervisor's SIGTERM (a retirement) arrives during it: the loop ends as a
            # retirement, counters written (exit 3). Caught only at the wait and only by
            # type, it was an error exit without counters in 1 of 5 runs of the swap
            # test, and then in a CI run ("error: InterruptSignal", no controller.N.json).
            if _interrupted(e) or _SIGNALS.stop:
                break
            raise


#: ``wire::spare``: the descriptor a spare says it is ready on, and its longest
#: assignment line.
READY_FD_ENV = "EDRM_READY_FD"
MAX_ASSIGNMENT_BYTES = 1024


def _say_ready() -> bool:
    """One byte to the supervisor (``spare::say_ready``); False when it no longer
    listens (the run ended: the spare is not needed)."""
    fd = os.environ.get(READY_FD_ENV)
    if fd is None:
        raise RuntimeError(f"no {READY_FD_ENV}: a spare is started by the supervisor")
    try:
        os.write(int(fd), b"r")
        return True
    except BrokenPipeError:
        return False


#: How often a waiting spare drops what its ports queued [s]. Its state subscriber
#: holds 256 states and its leader subscriber 512 commands: drained only at the
#: assignment, in Python at about 30 µs a sample, the backlog made the first answer
#: of a swap 8.5 ms late (measured: 257 states skipped at the first receive).
DRAIN_EVERY_S = 0.02


def _drain(io: "_Io") -> None:
    """Drops every state and leader command queued (a spare answers none of them)."""
    while io.states.receive() is not None:
        pass
    if io.leader is not None:
        while io.leader.receive() is not None:
            pass


def _assignment(io: "_Io") -> dict[str, Any] | None:
    """The supervisor's next assignment on standard input (``spare::wait_for_assignment``):
    ``None`` at end of input or on a stop. Meanwhile the ports' queues are kept short
    (``DRAIN_EVERY_S``)."""
    import select

    buf = b""
    while not _SIGNALS.stop:
        ready, _, _ = select.select([0], [], [], DRAIN_EVERY_S)
        if not ready:
            _drain(io)
            continue
        chunk = os.read(0, 256)
        if not chunk:
            return None
        buf += chunk
        if b"\n" in buf:
            line = buf.split(b"\n", 1)[0].decode("utf-8", "replace")
            a = json.loads(line)
            if not isinstance(a, dict) or not {"joint", "law", "from_seq"} <= a.keys():
                raise ValueError(f"a spare's assignment {line!r}: joint, law and from_seq are needed")
            return a
        if len(buf) > MAX_ASSIGNMENT_BYTES:
            raise ValueError(f"an assignment longer than {MAX_ASSIGNMENT_BYTES} bytes")
    return None


def _spare(a: argparse.Namespace, about: Description, build: Callable[[Setup], Law]) -> int:
    """A warm spare's lives (``sdk::spare``): ports open and the law run once, then for
    each life: ready, assigned, a shadow like any other until the run ends or it is
    retired (SIGUSR1: its counters written, ready again)."""
    who = f"controller {about.name} (spare, instance {a.instance_id})"
    signal.signal(signal.SIGUSR1, _SIGNALS.on_retire)
    try:
        if not a.config:
            raise ValueError("--config is needed (the supervisor starts spares with it)")
        _die_with_parent()
        cfg = _load(a.config)
        key = auth.inherited_key()
        io = _Io(_iceoryx2(), cfg["run_id"], f"spare-{a.instance_id}", True)
        try:
            warm = build(_setup(cfg, 0, about, None))
            warm.step(JointInput(0.0, 0.0, 0.0, 0.0))
            warm.export_state()
        except Exception:  # noqa: BLE001 - warming is best effort; a life builds its own
            pass
        if a.quiet_start and _can_leave_idle():
            # Started while the loop runs, in the starter's idle class: back to nice 0
            # once it only waits (``sdk::spare``), so that its first answers in a life
            # (a new standby's readiness) do not wait for the core's idle time. Not the
            # chain's class yet: that once in charge.
            _to_normal_class()
        while True:
            if not _say_ready():
                return 0
            asg = _assignment(io)
            if asg is None:
                return 0
            _SIGNALS.retire = False  # a retirement signalled while it waited retires no life
            joint, instance = int(asg["joint"]), int(asg.get("instance_id") or a.instance_id)
            if asg["law"] != about.name:
                raise ValueError(f"assigned law {asg['law']!r}, but this spare runs law {about.name!r}")
            who = f"controller {about.name} (joint {joint}, instance {instance}, a spare)"
            law = build(_setup(cfg, joint, about, asg.get("gains")))
            lp = _Loop(law, law_code(about.name), joint, instance, True, key, cfg)
            _run_loop(io, lp, cfg, int(asg["from_seq"]))
            _report(a.config, instance, who, True, lp.counters)
            if not lp.counters.get("retired_to_spare"):
                io.bells.close()
                return 0 if lp.counters["saw_final"] else 3
            if _can_leave_idle():
                # Torn down in the idle class; waiting, and the next life's first answer,
                # at nice 0 again (as after a quiet start).
                _to_normal_class()
            who = f"controller {about.name} (spare, instance {instance} retired)"
    except Exception as e:  # noqa: BLE001 - every failure is said and exits 2
        print(f"{who}: error: {e}", file=sys.stderr)
        return 2
