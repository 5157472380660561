#!/usr/bin/env python3
"""A Python controller that tags its commands under a key of its own, not the one the
supervisor handed it: the stack must refuse every command it sends (test only)."""

import os
import sys

import edrm
import edrm.auth

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "..", "..", "examples", "python"))
import pbvc1  # noqa: E402

_real = edrm.auth.inherited_key


def _forged() -> bytes:
    _real()  # read and close the real one, then sign with another
    return bytes(range(16))


edrm.auth.inherited_key = _forged
sys.exit(edrm.run(pbvc1.ABOUT, lambda s: pbvc1.Pbvc1(s.gain("k"), s.gain("gamma"), s.scenario, s.period_s)))
