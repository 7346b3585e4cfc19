"""A joint law is one registered function and its parameters: a model file names it on a
joint and it runs end to end through the compiled core (no other file touched)."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
import tomlkit

from bmh import laws
from bmh.errors import ModelDefinitionError
from bmh.model import load_model
from bmh.run import simulate


def _elbow_model(tmp_path, name, edit):
    doc = tomlkit.parse(resources.files("bmh.data").joinpath("models/bmh50m.toml").read_text(encoding="utf-8"))
    elbow = doc["joints"]["elbow"]
    edit(elbow)
    path = tmp_path / f"{name}.toml"
    path.write_text(tomlkit.dumps(doc), encoding="utf-8")
    return path


@pytest.fixture
def linear_spring():
    def torque(e, x, m):
        return x[0] * e

    def energy(e, x, m):
        return 0.5 * x[0] * e * e

    entry = laws.register_joint_law("test_linear_spring", {"spring": ("rot_stiffness", "scalar", ">0")}, torque,
                                    energy=energy, description="linear torsion spring (test)")
    yield entry
    laws.unregister_joint_law("test_linear_spring")


def test_a_registered_joint_law_runs_end_to_end(tmp_path, linear_spring):
    """The elbow on the registered linear spring moves exactly as on the built-in law with
    the same stiffness and a range of motion it never leaves (linear there too)."""
    k = 5.0

    def plug(elbow):
        for key in ("stiffness", "rom", "end_stiffness", "end_hardening"):
            del elbow[key]
        elbow["law"] = "test_linear_spring"
        elbow["spring"] = {"value": k, "unit": "N*m/rad", "source": "user: test"}

    def wide(elbow):
        elbow["stiffness"]["value"] = k
        elbow["rom"]["value"] = [-170.0, 170.0]

    a = simulate(_elbow_model(tmp_path, "plugin", plug), "jari")
    b = simulate(_elbow_model(tmp_path, "wide", wide), "jari")
    elbow = list(a.responses["joint"].values).index("elbow")
    d = b.responses["joint_deflection_deg"].values[:, elbow]
    assert np.abs(d).max() < 170.0  # the built-in law stays linear: the comparison is exact
    assert np.abs(d).max() > 1.0  # and the elbow does move
    for ch in ("head_rel_t1_rot_deg", "t1_x_m", "lower_neck_my_nm", "seatback_force_n", "ts1_rot_deg"):
        np.testing.assert_array_equal(a.responses[ch].values, b.responses[ch].values, err_msg=ch)
    np.testing.assert_array_equal(a.responses["joint_deflection_deg"].values,
                                  b.responses["joint_deflection_deg"].values)
    assert a.summary["end_stops"]["excursion_deg"]["elbow"] == 0.0  # no end stop of its own
    spec = load_model(_elbow_model(tmp_path, "plugin2", plug))
    assert dict(spec.joint("elbow").params) == {"spring": k}


def test_registered_law_energy_is_conserved_without_damping(linear_spring):
    """Energy with damping off: the plug-in law's potential enters mechanical_energy."""
    import dataclasses

    from bmh.core import assemble
    from bmh.core import dynamics as dyn
    from bmh.model import load_case

    m, e = load_case("bmh50m", "jari")
    cm = dataclasses.replace(assemble.build(m, e, pulse_scale=0.0), g=0.0)  # no pulse, no gravity
    elbow = cm.body_names.index(m.joint("elbow").child)
    # the elbow on the registered law: the joint table that carries the laws' functions
    cm = dataclasses.replace(cm, joints=dyn.JointsWithPlugins(cm.joints.code, cm.jl, laws.joint_plugins()))
    cm.joints.code[elbow] = linear_spring.code
    cm.jl[elbow, laws.JL_X0] = 5.0
    cm.jl[:, dyn.JL_TONE] = 0.0
    cm.jl[1:, dyn.JL_CA] = cm.jl[1:, dyn.JL_CB] = cm.jl[1:, dyn.JL_CC] = 0.0
    q0 = np.zeros(cm.ndof)
    q0[3:] = cm.jl[1:, dyn.JL_QREF]
    q0[elbow + 2] += 0.4  # the forearm released from a deflected elbow, the rest at rest
    raw = assemble.run(cm, duration=0.1, dt=5e-6, output_interval=1e-3, integrator="rk4", q0=q0,
                       with_contact=False)
    ws = cm.workspace()
    jm = np.zeros(cm.parent.size)
    en = np.array([dyn.mechanical_energy(q, v, 0.0, cm.tree, cm.joints, ws, jm) for q, v in zip(raw.q, raw.v)])
    ke = en - np.array([dyn.mechanical_energy(q, 0 * v, 0.0, cm.tree, cm.joints, ws, jm) for q, v in zip(raw.q, raw.v)])
    assert en[0] == pytest.approx(0.5 * 5.0 * 0.4**2)  # the law's own potential, nothing else loaded
    assert ke.max() > 0.3 * en[0]  # the energy moves between the spring and the motion
    assert np.abs(en - en[0]).max() <= 1e-6 * en[0]


def test_registry_refusals(linear_spring, tmp_path):
    with pytest.raises(ValueError, match="registered already"):
        laws.register_joint_law("test_linear_spring", {}, lambda e, x, m: 0.0)
    with pytest.raises(ValueError, match="damping keys"):
        laws.register_joint_law("test_bad", {"damping_a": ("rot_damping", "scalar", ">=0")}, lambda e, x, m: 0.0)

    def missing(elbow):
        for key in ("stiffness", "rom", "end_stiffness", "end_hardening"):
            del elbow[key]
        elbow["law"] = "test_linear_spring"

    with pytest.raises(ModelDefinitionError, match=r"joints\.elbow\.spring"):
        load_model(_elbow_model(tmp_path, "missing", missing))
