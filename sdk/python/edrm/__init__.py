"""Controllers of the edrm stack written in Python.

A law is a class with one ``step`` method (see :class:`edrm.controller.Law`); a
controller process is ``edrm.run(description, build)`` (see
``examples/python/pbvc1.py``). The process speaks the stack's protocol as the Rust
controllers do: the messages of ``ipc-types`` (:mod:`edrm.messages`, checked against the
Rust layouts by the tests), commands tagged with SipHash-2-4 under the key the
supervisor hands over (:mod:`edrm.auth`), the roster, shadow following for a bumpless
hand-over, and a clean stop on SIGTERM.
"""

from .controller import Description, Gain, JointInput, Law, Setup, run
from .trajectory import reference

__all__ = ["Description", "Gain", "JointInput", "Law", "Setup", "reference", "run"]
