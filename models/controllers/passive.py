"""The passive gear as a registered gear type (`passive`): no actuator force, the aircraft of
models.simulation.passive_system. The base every active case is compared with. No options, no
simulation, no file I/O.
"""
from __future__ import annotations

from ..parameters import AircraftParameters
from ..simulation import passive_system
from .law import ClosedLoop, LawSpec, register_system


def build(aircraft: AircraftParameters, options: dict) -> ClosedLoop:
    """The passive aircraft (consistent coupling: with F_a = 0 the coupling does not enter)."""
    system = register_system("passive", passive_system("consistent"))
    return ClosedLoop(system, aircraft.vector(), {"type": "passive"}, linear=True)


LAW = LawSpec(name="passive", doc="no actuator: the struts' springs and dampers only", parameters=(), build=build,
              linear=True, active=False)
