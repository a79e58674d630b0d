"""The full plant's wobble (spin-axis tilt + string twist): its energy budget and its stability.

docs/wobble.md has the mechanism: the spin's acceleration on a tilted axle pumps the tilt/twist
pair (a parametric instability of the lightly damped pair), not the phase switch.
"""

import numpy as np
import pytest

from yoyo.config import load_config
from yoyo.twin.diagnostics.energy_budget import WobbleAudit
from yoyo.twin.mujoco_plant import MujocoPlant

#: the tilt and twist damping of main before the fix (damping ratios ~1%)
LIGHT = ["plant.wobble_damping=1e-5", "plant.twist_damping=2e-6"]


def _audit(sets, seconds):
    cfg = load_config(None, ["plant.initial_tilt=0.1"] + sets)
    p = MujocoPlant(cfg, "fixed")
    a = WobbleAudit(p)
    a.step(int(round(seconds / p.timestep)))
    return p, a


def test_wobble_energy_budget_closes_to_first_order():
    """E_w(t) − E_w(0) = the booked work of every generalised force + the switch jumps, up to
    the quadrature's error, which must be first order in the timestep: halving plant.timestep
    halves it (ratio 0.5; 0.65 leaves room for the second-order terms)."""
    res = []
    for ts in (0.00025, 0.000125):
        p, a = _audit([f"plant.timestep={ts}"], 1.0)
        assert len(a.switches) >= 2                    # the budget spans phase switches
        flows = sum(abs(v) for v in a.work.values())
        assert flows > 10 * abs(a.residual)            # the identity is not trivially small
        res.append(abs(a.residual))
    assert res[1] < 0.65 * res[0]


def test_phase_switch_does_not_pump_the_wobble():
    """The spin switch keeps the tilt and twist velocities; E_w depends on them and on the
    positions, which the remap moves by at most one step's overshoot (θ̇ dt ~ 0.01 rad of the
    ~20 rad a half cycle sweeps). So the switches' jumps must be a small fraction (< 1%) of the
    spin's inertial work on the wobble over the same span, and the wobble's growth is not theirs."""
    _, a = _audit(LIGHT, 4.0)
    assert len(a.switches) >= 8
    jumps = np.abs([s[3] for s in a.switches]).sum()
    assert jumps < 0.01 * abs(a.work["inertial:spin"])


@pytest.mark.parametrize("sets, grows", [([], False), (LIGHT, True)])
def test_forced_wobble_decays_with_the_default_damping(sets, grows):
    """Hand clamped, open loop, tilt started at 0.1 rad: a stable wobble ends (last 2 s of 8 s)
    below where it started; the lightly damped pair of main grows (the parametric pump, no
    controller needed)."""
    cfg = load_config(None, ["plant.initial_tilt=0.1"] + sets)
    p = MujocoPlant(cfg, "fixed")
    late = []
    for i in range(80):
        p.step(400)
        if i >= 60:
            late.append(abs(p.tilt_angle()))
    assert (max(late) > 0.1) == grows


def test_audit_needs_the_wobble():
    p = MujocoPlant(load_config(None, ["plant.preset=analytic-equivalent"]), "fixed")
    with pytest.raises(ValueError, match="no wobble or no twist"):
        WobbleAudit(p)
