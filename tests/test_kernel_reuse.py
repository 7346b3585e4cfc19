"""A first run compiles few kernels: the equilibrium evaluates through the simulation
kernel, and a plain run calls no other dynamics kernel from Python than the simulation and
the post-processing. (The compile time itself is measured by benchmarks/startup.py, never
asserted here.)
"""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np

from bmh.core import assemble
from bmh.core import dynamics as dyn

#: fields of the workspace an evaluation fills (M excepted: see generalized_forces)
FILLED = ("Q", "D", "F", "T", "cn", "cf", "cx", "cv", "o", "th", "c", "vc")


def _state(cm):
    """A state off the equilibrium, moving, with the occupant in the seat, at t = 40 ms."""
    rng = np.random.default_rng(7)
    q = cm.q0 + rng.normal(0.0, 2e-3, cm.ndof)
    v = rng.normal(0.0, 0.2, cm.ndof)
    return q, v, 0.04


def test_the_zero_step_kernel_evaluates_as_assemble(jari_core):
    """generalized_forces (the simulation kernel for zero steps) gives the same forces, bit
    for bit, as dyn.assemble at the same state, with and without commit, and commits the
    same law memory; without commit the memory passed in is left as it was."""
    cm = jari_core
    q, v, t = _state(cm)
    for commit in (False, True):
        mem_a = assemble._copy_mem(cm.mem0)
        ws = cm.workspace()
        dyn.assemble(t, q, v, 0.0, cm.g, cm.tree, cm.joints, cm.contacts, mem_a, commit, ws, True, cm.muscles(0), cm.belts(0))
        mem_k = assemble._copy_mem(cm.mem0)
        got = assemble.generalized_forces(cm, q, v, t, mem=mem_k, commit=commit)
        assert "M" not in got  # the kernel factorises it in place: not handed out
        assert np.any(ws.cn > 0.0)  # the state does load the seat
        for name in FILLED:
            assert np.array_equal(got[name], getattr(ws, name)), name
        for name, a, k in zip(dyn.Memory._fields, mem_a, mem_k):
            assert np.array_equal(a, k, equal_nan=True), (commit, name)
        if not commit:
            for name, a, m0 in zip(dyn.Memory._fields, mem_k, cm.mem0):
                assert np.array_equal(a, m0, equal_nan=True), name


def test_the_mass_matrix_comes_from_assemble(jari_core):
    """mass_matrix=True: the symmetric positive definite M of dyn.assemble; its diagonal
    at the root translations is the total mass (hand check: M[0,0] = M[1,1] = sum m)."""
    cm = jari_core
    got = assemble.generalized_forces(cm, cm.q0, np.zeros(cm.ndof), with_contact=False, mass_matrix=True)
    m = got["M"]
    total = float(cm.tree.mass[cm.tree.root_of == 0].sum())
    assert abs(m[0, 0] - total) <= 1e-12 * total
    assert abs(m[1, 1] - total) <= 1e-12 * total
    assert np.array_equal(m, m.T)
    assert np.all(np.linalg.eigvalsh(m) > 0.0)


def test_a_run_compiles_only_the_simulation_and_postprocess_kernels():
    """In a fresh interpreter, a bmh50m/jari run leaves exactly one signature (compiled or
    loaded from the cache) of dyn.simulate and dyn.postprocess, and none of the kernels it
    no longer calls from Python (assemble, kinematics). (contact_forces is not counted: a
    warm cache loads it inside simulate, a cold one compiles it.)"""
    prog = ("import json, bmh.run\nfrom bmh.core import dynamics as dyn\n"
            "bmh.run.simulate('bmh50m', 'jari')\n"
            "print(json.dumps({n: len(getattr(dyn, n).signatures) for n in "
            "('simulate', 'postprocess', 'assemble', 'kinematics')}))")
    out = subprocess.run([sys.executable, "-c", prog], capture_output=True, text=True, check=True, timeout=900)
    counts = json.loads(out.stdout.strip().splitlines()[-1])
    assert counts == {"simulate": 1, "postprocess": 1, "assemble": 0, "kinematics": 0}
