"""A contact law is one registered function and its parameters: a seat file names it on a
foam and it runs end to end through the compiled core (no other file touched)."""

from __future__ import annotations

from importlib import resources

import numpy as np
import pytest
import tomlkit

from bmh import laws
from bmh.core import assemble
from bmh.core import dynamics as dyn
from bmh.errors import ModelDefinitionError
from bmh.model import load_case, load_environment
from bmh.run import simulate

FOAMS = ("back_foam", "cushion_foam", "hr_foam")


def _seat(tmp_path, name, edit):
    doc = tomlkit.parse(resources.files("bmh.data").joinpath("environments/generic_seat.toml")
                        .read_text(encoding="utf-8"))
    for foam in FOAMS:
        edit(foam, doc["seat"]["foams"][foam])
    path = tmp_path / f"{name}.toml"
    path.write_text(tomlkit.dumps(doc), encoding="utf-8")
    return path


@pytest.fixture
def linear_foam():
    def pressure(d, p_prev, d_prev, x):  # a linear foam without hysteresis: p = k d
        return x[0] * d

    entry = laws.register_contact_law("test_linear_foam", {"stiffness": ("pressure_per_length", "scalar", ">0")},
                                      pressure, description="linear foam (test)")
    yield entry
    laws.unregister_contact_law("test_linear_foam")


def _as_linear_builtin(foam, f):
    """The built-in Fig. 7 law made linear and without hysteresis: loading k d, unloading
    curve = loading curve (ratio 1, offset 0), so the pressure is exactly k d."""
    f["loading_quadratic"]["value"] = 0.0
    f["unloading_ratio"]["value"] = 1.0
    f["unloading_offset"]["value"] = 0.0


def _as_plugin(scale=1.0):
    def edit(foam, f):
        k = float(f["loading_linear"]["value"]) * scale
        for key in ("loading_linear", "loading_quadratic", "unloading_ratio", "unloading_offset", "hysteresis_slope"):
            del f[key]
        f["law"] = "test_linear_foam"
        f["stiffness"] = {"value": k, "unit": "Pa/m", "source": "user: test"}
    return edit


def test_registered_contact_law_runs_end_to_end(tmp_path, linear_foam):
    """The three foams of the generic seat on the registered linear law give the motion of
    the same seat on the built-in law made linear (same stiffness): both compute p = k d;
    they differ only in the series solver's stopping point (1e-7 of the pressure), so the
    channels agree to that order, not bitwise."""
    a = simulate("bmh50m", _seat(tmp_path, "plugin", lambda n, f: (_as_linear_builtin(n, f), _as_plugin()(n, f))),
                 duration_s=0.2)
    b = simulate("bmh50m", _seat(tmp_path, "builtin", _as_linear_builtin), duration_s=0.2)
    for ch in ("head_rel_t1_rot_deg", "t1_x_m", "seatback_force_n", "ts1_rot_deg"):
        va, vb = a.responses[ch].values, b.responses[ch].values
        scale = np.abs(vb).max()
        assert scale > 0
        np.testing.assert_allclose(va, vb, rtol=0, atol=1e-4 * scale, err_msg=ch)
    env = load_environment(_seat(tmp_path, "plugin2", _as_plugin()))
    foam = next(f for f in env.foams if f.name == "back_foam")
    assert foam.law == "test_linear_foam" and dict(foam.params) == {"stiffness": 3.0e5}


def _sink(path):
    """How far the pelvis root sits below its reference placement at the seated equilibrium [m]."""
    m, e = load_case("bmh50m", path)
    cm = assemble.equilibrate(assemble.build(m, e))
    return -cm.q0[1]


def test_a_stiffer_registered_law_gives_less_penetration(tmp_path, linear_foam):
    """Physical check: the same registered law 4x stiffer holds the occupant higher in the
    seat (less penetration of the cushion at rest), and the built-in case is a plain
    dyn.Contacts (no law dispatch) while the registered one carries the dispatch table."""
    soft = _seat(tmp_path, "soft", _as_plugin(1.0))
    stiff = _seat(tmp_path, "stiff", _as_plugin(4.0))
    assert _sink(stiff) < _sink(soft)
    m, e = load_case("bmh50m", soft)
    assert isinstance(assemble.build(m, e).contacts, dyn.ContactsWithLaws)
    m, e = load_case("bmh50m", "generic_seat")
    assert type(assemble.build(m, e).contacts) is dyn.Contacts


def test_registry_refusals(tmp_path, linear_foam):
    def p(d, pp, dp, x):
        return d

    with pytest.raises(ValueError, match="registered already"):
        laws.register_contact_law("test_linear_foam", {}, p)
    with pytest.raises(ValueError, match="belong to every contact law"):
        laws.register_contact_law("test_x", {"damping": ("pressure_damping", "scalar", ">=0")}, p)
    with pytest.raises(ValueError, match="at most"):
        laws.register_contact_law("test_x", {f"k{i}": ("1", "scalar", ">0") for i in range(laws.N_CONTACT_X + 1)}, p)
    with pytest.raises(ValueError, match="not a registered plug-in law"):
        laws.unregister_contact_law("bmh_hysteresis")

    def missing(foam, f):
        _as_plugin()(foam, f)
        del f["stiffness"]

    with pytest.raises(ModelDefinitionError, match=r"seat\.foams\.back_foam\.stiffness: missing"):
        load_environment(_seat(tmp_path, "missing", missing))

    def unknown_law(foam, f):
        f["law"] = "no_such_law"

    with pytest.raises(ModelDefinitionError, match=r"seat\.foams\.back_foam\.law: 'no_such_law', expected one of"):
        load_environment(_seat(tmp_path, "unknown", unknown_law))


def test_a_registered_law_on_the_occupant_side_runs_on_rigid_planes(tmp_path, linear_foam):
    """The same registered law named by an occupant model's [contact_laws.torso] (rigid JARI
    planes: no series solver, the law alone) gives the motion of the built-in torso law
    made linear: the same p = k d, evaluated by the same arithmetic, so equal to round-off."""
    from bmh.model import load_model

    def model(name, edit):
        doc = tomlkit.parse(resources.files("bmh.data").joinpath("models/bmh50m.toml").read_text(encoding="utf-8"))
        for law in ("torso", "buttock"):
            for entry in doc["contact_laws"][law].values():  # a linear law leaves the calibration bounds
                if isinstance(entry, dict):
                    entry.pop("bounds", None)
                    entry.pop("bounds_source", None)
            edit(law, doc["contact_laws"][law])
        path = tmp_path / f"{name}.toml"
        path.write_text(tomlkit.dumps(doc), encoding="utf-8")
        return path

    def both(n, f):
        _as_linear_builtin(n, f)
        _as_plugin()(n, f)

    a = simulate(model("plugin", both), "jari", duration_s=0.2)
    b = simulate(model("builtin", _as_linear_builtin), "jari", duration_s=0.2)
    for ch in ("head_rel_t1_rot_deg", "t1_x_m", "seatback_force_n", "ts1_rot_deg"):
        va, vb = a.responses[ch].values, b.responses[ch].values
        np.testing.assert_allclose(va, vb, rtol=0, atol=1e-9 * np.abs(vb).max(), err_msg=ch)
    assert dict(load_model(model("plugin2", both)).laws[0].params)["stiffness"] > 0


def test_a_registered_laws_parameters_are_checked_by_its_schema(tmp_path, linear_foam):
    def wrong_unit(foam, f):
        _as_plugin()(foam, f)
        f["stiffness"]["unit"] = "N"

    with pytest.raises(ModelDefinitionError, match=r"seat\.foams\.back_foam\.stiffness\.unit: 'N', expected a unit "
                                                   r"of pressure_per_length"):
        load_environment(_seat(tmp_path, "unit", wrong_unit))

    def negative(foam, f):
        _as_plugin()(foam, f)
        f["stiffness"]["value"] = -1.0

    with pytest.raises(ModelDefinitionError, match=r"seat\.foams\.back_foam\.stiffness\.value: -1\.0 Pa/m, expected > 0"):
        load_environment(_seat(tmp_path, "neg", negative))

    def no_source(foam, f):
        _as_plugin()(foam, f)
        f["stiffness"]["source"] = "estimate:"

    with pytest.raises(ModelDefinitionError, match=r"seat\.foams\.back_foam\.stiffness\.source"):
        load_environment(_seat(tmp_path, "src", no_source))
