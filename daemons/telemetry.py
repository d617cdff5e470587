"""Per-cycle telemetry of an arm daemon (ARCHITECTURE "One control cycle", step 7).

The file format, the writer and the reader are shared with the emulated cell in
:mod:`wamcell.telemetry` (re-exported here); this module adds the arm's channel layout.
"""

from __future__ import annotations

from wamcell.telemetry import (
    CELL_TRUTH,
    Arrays,
    Field,
    Layout,
    TelemetryWriter,
    parse_schema,
    read,
)

__all__ = ["ARM_CYCLE", "CELL_TRUTH", "Arrays", "Field", "Layout", "TelemetryWriter", "parse_schema", "read"]


def _v(name: str, n: int, unit: str) -> Field:
    return Field(name, "float64", n, unit)


#: One arm's control cycle (ARCHITECTURE "One control cycle", step 7).
ARM_CYCLE = Layout("wamcell/ArmCycle", (
    Field("t", unit="s"), Field("k", "uint32"), Field("state", "uint8"),
    _v("q", 8, "m, rad: rail then joints 1-7"), _v("qd", 8, "m/s, rad/s"),
    _v("tau", 7, "N·m joint torques commanded"),
    Field("rail_force", unit="N"), Field("rail_position", unit="m"), Field("rail_target", unit="m"),
    _v("x", 6, "object pose estimate: m, rad (rpy)"), _v("x_des", 6, "m, rad"),
    _v("e", 6, "pose error x_des - x: m, rad"), _v("ed", 6, "m/s, rad/s"),
    _v("stiffness", 6, "stiffness dF/de: N/m, N·m/rad"), _v("f_stiff", 6, "stiffness force: N, N·m"),
    _v("f_obj", 6, "total impedance force on the object: N, N·m"),
    _v("manip", 6, "Jacobian condition per axis (4.15)"),
    Field("peer_age", unit="s"), Field("lateness", unit="s"), Field("compute", unit="s"),
    Field("missed", "uint32"), Field("overruns", "uint32"),
))

