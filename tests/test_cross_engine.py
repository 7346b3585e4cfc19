"""The Numba core against MuJoCo: same body tree, same integrator, same step.

Gravity and joint springs (and, for Euler, a constant joint damping, which both engines
treat implicitly) over a 300 ms run; contacts, pulse, tone and end stops are off because
plain MJCF cannot express them. Agreement to 1e-6 rad/m shows that mass matrix, bias
forces and generalised forces of the core are right (the two codes share no code).
"""

from __future__ import annotations

import numpy as np
import pytest

from bmh.core import assemble
from bmh.core import dynamics as dyn
from bmh.io.mjcf import to_mjcf
from bmh.laws import RL_MY
from bmh.model import load_case

mujoco = pytest.importorskip("mujoco", reason="needs mujoco (test extra)")


def _free_case(specs, damping):
    model, env = specs
    cm = assemble.build(model, env, pulse_scale=0.0)
    cm.jl[:, dyn.JL_TONE] = 0.0
    cm.jl[:, dyn.JL_LO] = -100.0  # no end stops: MJCF springs are linear
    cm.jl[:, dyn.JL_HI] = 100.0
    cm.jl[1:, dyn.JL_CA] = cm.jl[1:, dyn.JL_CB] = cm.jl[1:, dyn.JL_CC] = damping
    for b in range(cm.nocc, cm.parent.size):  # seat hinges: the recliner's linear part
        cm.jl[b, RL_MY] = 1e9
        cm.jl[b, dyn.JL_QREF] = 0.03  # unloaded angle: the spring is preloaded at q = 0
    n = cm.ndof
    rng = np.random.default_rng(7)
    q0 = np.zeros(n)
    q0[3:] = cm.jl[1:, dyn.JL_QREF] + rng.uniform(-0.05, 0.05, n - 3)
    q0[2] = 0.1
    v0 = rng.uniform(-0.5, 0.5, n)
    return cm, q0, v0


def _mujoco_run(cm, q0, v0, dt, nsteps, integrator, damping):
    m = mujoco.MjModel.from_xml_string(to_mjcf(cm, damping=np.r_[0.0, np.full(cm.parent.size - 1, damping)],
                                               timestep=dt, integrator=integrator))
    m.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    d = mujoco.MjData(m)
    d.qpos[:] = q0
    d.qvel[:] = v0
    mujoco.mj_forward(m, d)
    out = [d.qpos.copy()]
    for _ in range(nsteps):
        mujoco.mj_step(m, d)
        out.append(d.qpos.copy())
    return np.array(out)


@pytest.mark.parametrize(("integrator", "damping"), [("euler", 0.0), ("euler", 0.8), ("rk4", 0.0)])
@pytest.mark.parametrize("environment", ["jari", "generic_seat"])
def test_core_matches_mujoco(environment, integrator, damping):
    """JARI: the occupant tree; generic_seat: the forest of the occupant tree and the seat
    back on its recliner hinge (gravity, springs, the recliner's linear part)."""
    dt, duration = 1e-4, 0.3
    cm, q0, v0 = _free_case(load_case("bmh50m", environment), damping)
    raw = assemble.run(cm, duration=duration, dt=dt, output_interval=dt, integrator=integrator,
                       q0=q0, v0=v0, with_contact=False)
    mj = _mujoco_run(cm, q0, v0, dt, int(round(duration / dt)),
                     {"euler": "Euler", "rk4": "RK4"}[integrator], damping)
    assert mj.shape == raw.q.shape
    # the run must actually move (else agreement would be trivial)
    assert np.ptp(raw.q[:, 3:], axis=0).max() > 0.02
    if cm.nocc < cm.parent.size:
        assert np.ptp(raw.q[:, -1]) > 0.01, "the seat back must swing"
    err = np.abs(mj - raw.q).max()
    assert err <= 1e-6, f"max |q_mujoco - q_bmh| = {err:.3g}"
