"""The C++ library's audit path from Python: load and evaluate a bundle, certify, verify a
certificate, plan, check a plan. The functions call the same C++ code as the ``safed``
commands (``certify``, ``cert verify``, ``plan``, ``plan check``), so the numbers are the CLI's, to the bit.

The compiled module ``_safed_core`` is built with the C++ tree (``scripts/build``) into
``build/python``; import from the build tree with ``PYTHONPATH=python:build/python``. Every
bad input raises :class:`safed.Error` (a ``ValueError``) with the message the CLI prints after
``safed: error:``, naming the file or option and the offending value.
"""

import numpy as np

from . import Error

try:
    import _safed_core as _core
except ImportError as e:  # pragma: no cover - depends on the build
    raise ImportError(
        "safed.core needs the compiled module _safed_core: build the C++ tree (scripts/build) "
        "and put build/python on PYTHONPATH"
    ) from e

__all__ = ["Bundle", "certify", "check_plan", "plan", "verify_certificate", "Error"]


class Bundle:
    """A model bundle, loaded and verified (every digest) as ``safed model inspect`` does."""

    def __init__(self, path):
        self._b = _core.Bundle(str(path))
        self.info = self._b.info()
        self.nx, self.nu = self.info["nx"], self.info["nu"]

    @staticmethod
    def _vector(v):
        # Any array-like as a float64 vector; the C++ side checks its size (safed.Error).
        return np.asarray(v, dtype=np.float64).reshape(-1)

    def dynamics(self, x, u):
        """The learned mean dynamics hhat(x, u) (n,)."""
        return self._b.dynamics(self._vector(x), self._vector(u))

    def dfdx(self, x):
        """d hhat / dx at x (n x n): the exact Jacobian of the model (networks included)."""
        return self._b.dfdx(self._vector(x))

    def w(self, x, u):
        """The disturbance bound w(x, u) (n,)."""
        return self._b.w(self._vector(x), self._vector(u))

    def dual_metric(self, x):
        """The dual metric W(x) = M(x)^-1 (n x n)."""
        return self._b.dual_metric(self._vector(x))


def certify(model, validation, key, out, *, confidence=None, seed=1, threads=2, plans=(),
            phi_batches=None, delta_u_radius=None, report="", valid_days=30, issued_at="",
            ledger=""):
    """``safed certify`` with the same options; returns its summary as a dict (``status``,
    ``constants``, ``reasons``, ..., plus ``certified``, ``certificate_id`` and
    ``brief_report``). The certificate is written to ``out`` only when certified; a refusal is
    a summary with ``certified`` false, not an exception. With ``ledger`` (a file path) the
    attempt is appended to that attempt ledger and ``ledger`` in the result gives its line
    (``index``, ``attempt``, ``familywise_confidence``, ``chain_head``)."""
    d = _core.certify_defaults
    return _core.certify(
        str(model), str(validation), str(key), str(out),
        d["confidence"] if confidence is None else float(confidence), int(seed), int(threads),
        [str(p) for p in plans], d["phi_batches"] if phi_batches is None else int(phi_batches),
        d["delta_u_radius"] if delta_u_radius is None else float(delta_u_radius),
        str(report), int(valid_days), str(issued_at), str(ledger))


def verify_certificate(cert, trust, *, model="", min_confidence=0.0, now="", ledger="",
                       require_first_attempt=False, min_familywise_confidence=0.0):
    """``safed cert verify --json``: the gate's verdict as a dict (``valid``, ``check``,
    ``message``, the constants when valid). ``trust``: public key files. ``ledger``: require
    the certificate's attempt in that attempt ledger (optionally attempt 1, or a family-wise
    confidence of at least ``min_familywise_confidence``)."""
    return _core.verify_certificate(str(cert), [str(t) for t in trust], str(model),
                                    float(min_confidence), str(now), str(ledger),
                                    bool(require_first_attempt), float(min_familywise_confidence))


def plan(model, scenario, out, *, cert="", trust=(), planner="safed", seed=1, max_iterations=0,
         keep_tree=True, now="", min_confidence=0.0):
    """``safed plan``: plans on the scenario and writes the plan to ``out`` when one is found;
    returns ``{"status", "reason", "planner", "brief"}`` (with ``edges``, ``duration_s``,
    ``iterations`` when solved). A plan not found is a status, not an exception."""
    return _core.plan(str(model), str(scenario), str(cert), [str(t) for t in trust], str(out),
                      str(planner), int(seed), int(max_iterations), bool(keep_tree), str(now),
                      float(min_confidence))


def check_plan(plan, model, scenario, *, cert="", trust=(), now="", min_confidence=0.0, refine=8):
    """``safed plan check``: the independent checker's report as a dict (``passed``,
    ``failures``, ...)."""
    return _core.check_plan(str(plan), str(model), str(scenario), str(cert),
                            [str(t) for t in trust], str(now), float(min_confidence), int(refine))
