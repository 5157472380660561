"""The Python SDK against the Rust stack: message layouts, tags and law codes as the
Rust definitions give them (the ``layouts`` binary), and Python controllers in real
stacks — mixed lockstep runs, swaps Rust → Python → Rust, a replay, a forged command.

Run from the repository root after ``cargo build --workspace``:
``.venv/bin/python -m unittest discover -s sdk/python/tests -v``
(``EDRM_BIN_DIR`` names another directory of the stack's binaries)."""

import csv
import ctypes
import json
import os
import shutil
import struct
import subprocess
import tempfile
import unittest

from edrm import auth, controller, messages

ROOT = os.path.abspath(os.path.join(os.path.dirname(__file__), "..", "..", ".."))
BIN = os.environ.get("EDRM_BIN_DIR", os.path.join(ROOT, "target", "debug"))
PBVC1_PY = os.path.join(ROOT, "examples", "python", "pbvc1.py")
FORGER = os.path.join(os.path.dirname(__file__), "forger.py")


def rust(name, *args, check=True):
    out = subprocess.run([os.path.join(BIN, name), *args], capture_output=True, text=True, timeout=600)
    if check and out.returncode != 0:
        raise AssertionError(f"{name} {' '.join(args)} exited {out.returncode}: {out.stderr[-2000:]}")
    return out


_counter = [0]


def leftover_services(run_id):
    """The iceoryx2 services of run ``run_id`` that still exist (none after a clean end)."""
    import iceoryx2 as iox2

    iox2.set_log_level(iox2.LogLevel.Error)
    prefix = f"edrm/{run_id}/"
    return [
        str(s.name)
        for s in iox2.Service.list(iox2.config.global_config(), iox2.ServiceType.Ipc)
        if str(s.name).startswith(prefix)
    ]


def run_stack(tag, *extra, check=True):
    """A lockstep run of the paper's default experiment; returns (dir, process result).
    A run that ended leaves no service behind, whatever its controllers were."""
    _counter[0] += 1
    d = tempfile.mkdtemp(prefix=f"edrm-py-{tag}-")
    run_id = f"py{os.getpid() % 100000}{tag[:8]}{_counter[0]}"
    out = rust("supervisor", "run", "--mode", "lockstep", "--run-id", run_id, "--out", d, "--quiet", *extra, check=check)
    left = leftover_services(run_id)
    if left:
        raise AssertionError(f"run {run_id} left {left}")
    return d, out


def load(d, name):
    with open(os.path.join(d, name)) as f:
        return json.load(f)


def trace(d):
    with open(os.path.join(d, "trace.csv")) as f:
        return list(csv.DictReader(f))


def max_diff(a, b, columns):
    assert len(a) == len(b), (len(a), len(b))
    return max(abs(float(x[c]) - float(y[c])) for x, y in zip(a, b) for c in columns)


class Layouts(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.rust = json.loads(rust("layouts").stdout)

    def test_every_message_has_the_rust_layout_and_type_name(self):
        for cls_ in messages.MESSAGES:
            r = self.rust["messages"][cls_.__name__]
            self.assertEqual(cls_.type_name(), r["type_name"])
            self.assertEqual(ctypes.sizeof(cls_), r["size"], cls_.__name__)
            self.assertEqual(ctypes.alignment(cls_), r["align"], cls_.__name__)
            offsets = {name: getattr(cls_, name).offset for name, _ in cls_._fields_}
            self.assertEqual(offsets, r["fields"], cls_.__name__)

    def test_the_loop_services_are_opened_with_the_rust_settings(self):
        self.assertEqual(controller.SERVICES, self.rust["services"])

    def test_tags_are_the_rust_tags(self):
        self.assertGreaterEqual(len(self.rust["tags"]), 8)
        for v in self.rust["tags"]:
            c = messages.JointCommand()
            k = v["command"]
            c.seq, c.instance_id, c.joint, c.law = k["seq"], k["instance_id"], k["joint"], k["law"]
            c.value = struct.unpack("<d", struct.pack("<Q", k["value_bits"]))[0]
            for i, bits in enumerate(k["law_state_bits"]):
                c.law_state[i] = struct.unpack("<d", struct.pack("<Q", bits))[0]
            c.state_publish_ns, c.recv_ns = k["state_publish_ns"], k["recv_ns"]
            c.compute_ns, c.publish_ns = k["compute_ns"], k["publish_ns"]
            self.assertEqual(auth.tag_command(bytes(v["key"]), c), v["tag"])

    def test_siphash_matches_the_reference_vector(self):
        # The SipHash paper's test vector: key 00..0f, message 00..0e.
        self.assertEqual(auth.siphash24(bytes(range(16)), bytes(range(15))), 0xA129CA6149BE45E5)

    def test_law_codes_are_the_rust_codes(self):
        for v in self.rust["law_codes"]:
            self.assertEqual(messages.law_code(v["name"]), v["code"], v["name"])


class PythonControllers(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        cls.rust_dir, _ = run_stack("rust")
        cls.rust_trace = trace(cls.rust_dir)

    @classmethod
    def tearDownClass(cls):
        shutil.rmtree(cls.rust_dir, ignore_errors=True)

    def test_a_python_joint_gives_the_all_rust_trace(self):
        d, out = run_stack("mixed", "--set", f'joints[0].exec="{PBVC1_PY}"')
        mixed = trace(d)
        q = [c for c in mixed[0] if c.startswith("q")]
        self.assertTrue(q)
        self.assertLessEqual(max_diff(mixed, self.rust_trace, q), 1e-12)
        with open(os.path.join(d, "trace.csv"), "rb") as a, open(os.path.join(self.rust_dir, "trace.csv"), "rb") as b:
            self.assertEqual(a.read(), b.read(), "same arithmetic in the same order: byte-identical")
        shutil.rmtree(d, ignore_errors=True)

    def test_swaps_rust_python_rust_are_bumpless_and_leave_the_trace(self):
        swaps = f'swaps=[{{at_s=4.0, joint=0, law="pbvc1", exec="{PBVC1_PY}"}}, {{at_s=9.0, joint=0, law="pbvc1"}}]'
        d, out = run_stack("swaps", "--set", swaps)
        c = load(d, "counters.json")
        done = c["roles"]["swaps"]
        self.assertEqual(len(done), 2, done)
        for s in done:
            self.assertLessEqual(s["warm_up_max_bump_v"], s["bump_bound_v"])
        # The Python controller (a process started for its swap: no warm spare runs an
        # --exec) took over, imported the Rust law's state (same law), was retired at
        # the next swap (a warm spare's) and said so (exit 3).
        self.assertEqual([x["from_spare"] for x in done], [False, True], done)
        n = done[0]["to_instance"]
        py = load(d, f"controller.{n}.json")
        self.assertTrue(py["took_over"], py)
        self.assertFalse(py["saw_final"], py)
        self.assertGreater(py["imported"], 0, py)
        with open(os.path.join(d, f"controller-0.r{n}.log")) as f:
            self.assertIn(f"controller pbvc1 (joint 0, instance {n}): answered", f.read())
        q = [k for k in self.rust_trace[0] if k.startswith("q")]
        self.assertLessEqual(max_diff(trace(d), self.rust_trace, q), 1e-9)
        shutil.rmtree(d, ignore_errors=True)

    def test_a_python_executable_a_joint_starts_with_keeps_warm_spares_that_swaps_take(self):
        # Joint 1 runs the Python law from the start: the run keeps a warm spare of it,
        # which joint 0's swap to it takes (no interpreter start in the swap's window);
        # the swap back takes the stack's own spare (issue 38).
        swaps = f'swaps=[{{at_s=4.0, joint=0, law="pbvc1", exec="{PBVC1_PY}"}}, {{at_s=9.0, joint=0, law="pbvc1"}}]'
        d, out = run_stack("pyspare", "--set", f'joints[1].exec="{PBVC1_PY}"', "--set", swaps)
        c = load(d, "counters.json")
        done = c["roles"]["swaps"]
        self.assertEqual([x["from_spare"] for x in done], [True, True], done)
        for s in done:
            self.assertLessEqual(s["warm_up_max_bump_v"], s["bump_bound_v"])
        n = done[0]["to_instance"]
        py = load(d, f"controller.{n}.json")
        self.assertTrue(py["took_over"], py)
        self.assertGreater(py["imported"], 0, py)
        self.assertTrue(py.get("retired_to_spare") or not py["saw_final"], py)
        with open(os.path.join(d, "events.log")) as f:
            events = f.read()
        self.assertNotIn("no warm spare runs its executable", events)
        q = [k for k in self.rust_trace[0] if k.startswith("q")]
        self.assertLessEqual(max_diff(trace(d), self.rust_trace, q), 1e-9)
        shutil.rmtree(d, ignore_errors=True)

    def test_replay_of_a_rust_recording_against_the_python_law(self):
        d, _ = run_stack("rec", "--record", os.path.join(tempfile.gettempdir(), f"edrm-py-{os.getpid()}.mcap"))
        rec = os.path.join(tempfile.gettempdir(), f"edrm-py-{os.getpid()}.mcap")
        rep = tempfile.mkdtemp(prefix="edrm-py-replay-")
        out = rust("supervisor", "replay", rec, "--joint", "0", "--exec", PBVC1_PY, "--out", rep)
        said = out.stdout + out.stderr
        self.assertIn("15000 periods compared", said)
        r = load(rep, "replay.json")
        self.assertEqual(r["comparison"]["compared"], 15000, r)
        self.assertLessEqual(r["comparison"]["max_abs_diff"], 1e-9, r)
        os.remove(rec)
        shutil.rmtree(d, ignore_errors=True)
        shutil.rmtree(rep, ignore_errors=True)

    def test_a_python_command_under_another_key_is_refused(self):
        d, out = run_stack("forged", "--duration", "1", "--rms-from", "0", "--set", f'joints[0].exec="{FORGER}"', check=False)
        self.assertNotEqual(out.returncode, 0, "a run whose joint got only forged commands is not a success")
        c = load(d, "counters.json")
        self.assertGreater(c["gate"]["rejected_forged"][0], 0, c["gate"])
        self.assertEqual(c["gate"]["accepted"][0], 0, c["gate"])
        shutil.rmtree(d, ignore_errors=True)


if __name__ == "__main__":
    unittest.main()
