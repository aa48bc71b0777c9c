"""The registry of study kinds. A kind is a local module that declares its extra top-level schema
fields, its cross-field checks and its `run` (a `Kind`, activegear.kinds.kind); adding one is adding
a module and a line here."""
from __future__ import annotations

from . import compare, optimal_control, optimize_design, optimize_gains, optimize_pid, sensitivity, simulate, sweep, zn_tune
from .kind import Kind

KINDS = {k.name: k for k in (simulate.KIND, compare.KIND, zn_tune.KIND, optimize_pid.KIND, optimize_gains.KIND,
                                       optimize_design.KIND, optimal_control.KIND, sweep.KIND, sensitivity.KIND)}

__all__ = ["KINDS", "Kind"]
