"""The MPC's return to equilibrium (issue 20, items 3 and 5): its state is the deviation from the
runway-following equilibrium (the exact LQR's; optimize.mpc.MpcLaw.state_estimate), so at rest on a
runway held at different heights it demands no force; and its default strut weight is Bryson's
(the return term)."""
from __future__ import annotations

import numpy as np
import pytest

from activegear.models.controllers.sampled import RunwayPreview
from activegear.models.parameters import load_parameters
from activegear.optimize import laws as L


@pytest.fixture(scope="module")
def aircraft():
    return load_parameters("fokker_paper")


def options(**changes):
    out = {p.name: p.default for p in L.LAW_MPC.parameters}
    out.update(changes)
    return out


def test_at_rest_on_a_raised_runway_the_mpc_demands_no_force(aircraft):
    """The plant at X r on a runway held at r (nose +40 mm, left −20 mm, right +10 mm), filters at
    rest: the deviation state is 0, the prediction stays there, every stage cost and the terminal
    cost are 0: the forces are 0 to 1e-9 of F_max (the QP's tolerance). With X set to 0 (the
    absolute state, the equilibrium forgotten) the same MPC pushes by > 1 % of F_max."""
    law = L.LAW_MPC.build(aircraft, options()).sampled
    r = np.array([0.04, -0.02, 0.01])
    x = law.runway_equilibrium @ r
    preview = RunwayPreview("none", 0.0, r)
    law.start(0.0, x, None)
    force = law(0.0, x, preview)
    limit = law.limits.force if hasattr(law.limits, "force") else law.model.force_limit
    assert np.max(np.abs(force)) <= 1e-9 * np.min(limit)
    law.runway_equilibrium = np.zeros_like(law.runway_equilibrium)  # the absolute terminal cost
    law.start(0.0, x, None)
    assert np.max(np.abs(law(0.0, x, preview))) > 1e-2 * np.min(limit)


def test_the_default_strut_weight_is_brysons(aircraft):
    loop = L.LAW_MPC.build(aircraft, options())
    assert loop.description["weights"]["strut"] == pytest.approx(L.bryson_strut_weight(aircraft), rel=1e-15)
    assert L.bryson_strut_weight(aircraft) * np.min(aircraft.strut_travel()["extension"]) ** 2 == pytest.approx(0.315 ** 2)
