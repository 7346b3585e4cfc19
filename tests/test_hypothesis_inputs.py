"""Property-based tests (Hypothesis) of the input paths: pulse CSVs, model and seat TOML
edits, ``--set`` values and the run options.

Properties:
- every input either loads / runs or is refused with a :class:`bmh.errors.BmhError`
  (``InputError`` or ``ModelDefinitionError``) whose message names the item -- never
  another exception, within a bounded time per example (the profile's deadline, 10 s: the
  issue's "ends within 10 s"; a guard against hangs, not a speed measurement) and bounded
  memory (pulses are limited before they are tabulated, bmh.env.pulse.MAX_PULSE_END_S);
- metamorphic invariants: a BOM, CRLF line ends, extra columns, comment lines, reordered
  rows or columns, and a unit change with the value converted give the same pulse; a
  pulse shifted in time gives the same motion, shifted; a TOML value written in another
  unit (converted) gives the same spec.

Profiles (registered in tests/conftest.py): ``default`` (bounded, part of the default test
run), ``nightly`` (``HYPOTHESIS_PROFILE=nightly``: 20x the examples). docs/testing.md.
"""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from bmh.cli.commands_run import parse_duration, parse_set
from bmh.env.pulse import check_pulse_plausible, pulse_onset, read_pulse_csv
from bmh.errors import BmhError, InputError
from bmh.model import load_case
from bmh.model.environment_file import CLI_SETTING_NAMES, check_sim_settings, parse_environment
from bmh.model.model_file import parse_model
from bmh.units import G0

# ------------------------------------------------------------------------ strategies
#: numbers a user may type, plus the awkward ones
any_number = st.one_of(
    st.floats(allow_nan=True, allow_infinity=True, width=64),
    st.integers(min_value=-10**12, max_value=10**12),
    st.sampled_from([0.0, -0.0, 1e-300, -1e-300, 1e300, 1e5, 1e9, -1.0]),
)
#: any TOML-ish value: numbers, strings, booleans, lists, tables
toml_value = st.recursive(
    st.one_of(any_number, st.booleans(), st.text(max_size=12)),
    lambda inner: st.one_of(st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=6), inner, max_size=3)),
    max_leaves=6,
)


@st.composite
def pulse_tables(draw) -> tuple[np.ndarray, np.ndarray]:
    """A plausible sled pulse: a triangle of 4-40 km/h over 40-200 ms (peak <= 25 g) after
    0-50 ms at rest, sampled at 0.1-1 ms (times on a decimal grid, so they print exactly)."""
    dt = draw(st.sampled_from([1e-4, 2e-4, 5e-4, 1e-3]))
    dv = draw(st.floats(4.0, 40.0)) / 3.6
    shortest = max(40, math.ceil(2 * dv / (25 * G0) * 1e3))  # peak <= 25 g (bmh's limit: 40 g)
    length = draw(st.integers(shortest, 200)) * 1e-3
    start = draw(st.integers(0, 50)) * 1e-3
    peak = 2 * dv / length
    n = int(round((start + length + 0.02) / dt)) + 1
    t = np.round(np.arange(n) * dt, 10)
    tau = t - start
    a = np.where((tau > 0) & (tau < length), peak * (1 - np.abs(2 * tau / length - 1)), 0.0)
    return t, a


def _csv_text(t: np.ndarray, a: np.ndarray, *, unit: str = "m_s2", bom: bool = False, crlf: bool = False,
              extra: list[str] = (), comments: bool = False, order: list[int] | None = None,
              accel_first: bool = False) -> bytes:
    vals = a if unit == "m_s2" else a / G0
    col = "accel_x_m_s2" if unit == "m_s2" else "accel_x_g"
    head = [col, "time_s"] if accel_first else ["time_s", col]
    head += list(extra)
    rows = []
    for i in (order if order is not None else range(t.size)):
        cells = [repr(float(vals[i])), repr(float(t[i]))] if accel_first else [repr(float(t[i])), repr(float(vals[i]))]
        cells += [f"x{i}" for _ in extra]
        rows.append(",".join(cells))
    lines = (["# a comment line"] if comments else []) + [",".join(head)] + rows
    nl = "\r\n" if crlf else "\n"
    text = nl.join(lines) + nl
    return (b"\xef\xbb\xbf" if bom else b"") + text.encode("utf-8")


def _names_the_item(msg: str, *items: str) -> bool:
    return any(it and it in msg for it in items)


# ------------------------------------------------------------------------ pulse CSVs
@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(data=st.binary(max_size=400) | st.text(max_size=400).map(lambda s: s.encode("utf-8")))
@example(data=b"time_s,accel_x_g\n0,0\n0.1,1\n0.1,2\n")
@example(data=b"time_s,accel_x_g\n0,0\n1e300,1\n")
@example(data=b"\xef\xbb\xbftime_s;accel_x_g\n0;0\n")
@example(data=b"time_s,accel_x_g,accel_x_m_s2\n0,0,0\n")
def test_any_csv_bytes_load_or_are_refused_by_name(tmp_path, data):
    p = tmp_path / "p.csv"
    p.write_bytes(data)
    try:
        t, a = read_pulse_csv(p)
    except InputError as exc:
        assert str(p) in str(exc), str(exc)
        return
    assert t.size >= 2 and np.all(np.isfinite(t)) and np.all(np.isfinite(a)) and np.all(np.diff(t) > 0)
    assert t[0] >= 0 and t[-1] <= 10.0
    try:  # the plausibility check takes whatever the reader accepts
        check_pulse_plausible(t, a, what=f"pulse file {str(p)!r}", run_duration_s=0.3, column="accel_x_g",
                              origin="csv")
    except InputError as exc:
        assert str(p) in str(exc)


@settings(suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pulse=pulse_tables(), unit=st.sampled_from(["m_s2", "g"]), bom=st.booleans(), crlf=st.booleans(),
       extra=st.lists(st.sampled_from(["corridor_lower_g", "note", "accel_z_g", "t_ms"]), max_size=2, unique=True),
       comments=st.booleans(), accel_first=st.booleans(), shuffle=st.randoms(use_true_random=False))
def test_csv_variants_give_the_same_pulse(tmp_path, pulse, unit, bom, crlf, extra, comments, accel_first, shuffle):
    t, a = pulse
    plain = tmp_path / "plain.csv"
    plain.write_bytes(_csv_text(t, a))
    order = list(range(t.size))
    shuffle.shuffle(order)
    variant = tmp_path / "variant.csv"
    variant.write_bytes(_csv_text(t, a, unit=unit, bom=bom, crlf=crlf, extra=extra, comments=comments,
                                  order=order, accel_first=accel_first))
    t0, a0 = read_pulse_csv(plain)
    t1, a1 = read_pulse_csv(variant)
    np.testing.assert_array_equal(t1, t0)
    np.testing.assert_allclose(a1, a0, rtol=1e-12, atol=1e-12)  # g <-> m/s^2 round trip
    r0, p0 = check_pulse_plausible(t0, a0, run_duration_s=0.4, origin="csv", force=True)
    r1, p1 = check_pulse_plausible(t1, a1, run_duration_s=0.4, origin="csv", force=True)
    assert p0 == [] and p1 == []  # a plausible pulse
    assert r1["record"]["delta_v"] == pytest.approx(r0["record"]["delta_v"], rel=1e-12)
    assert r1["onset_s"] == r0["onset_s"]


@given(pulse=pulse_tables(), shift_ms=st.integers(0, 300))
def test_onset_moves_with_the_pulse(pulse, shift_ms):
    t, a = pulse
    s = shift_ms * 1e-3
    # the same samples later in time, preceded by rest: the onset moves by exactly the shift
    t2 = np.concatenate([[0.0], t + s]) if s > 0 else t
    a2 = np.concatenate([[0.0], a]) if s > 0 else a
    assert pulse_onset(t2, a2) == pytest.approx(pulse_onset(t, a) + s, abs=1e-12)
    assert pulse_onset(t, 7.5 * a) == pulse_onset(t, a)


# ------------------------------------------------------------------------ --set values
_MODEL_KEYS = ["joints.t3.stiffness", "joints.oc_c1.stiffness", "joints.c7_t1.damping_t2", "joints.t3.rom",
               "bodies.head.mass", "bodies.ts5.inertia", "contact_laws.skin.loading_linear"]
_ENV_KEYS = ["pulse.delta_v", "pulse.peak", "pulse.mean", "pulse.peak_time_fraction", "pulse.start",
             "simulation.dt", "simulation.duration", "simulation.integrator", "posture.t11_t12",
             "pulse.shape", "meta.root_fixed", "no.such.key"]
_GS_KEYS = ["head_restraint.backset", "head_restraint.height", "head_restraint.backset.unit",
            "head_restraint.pad_height", "head_restraint.round_radius", "head_restraint.enabled",
            "seat.bodies.seat_back.mass"]


@given(text=st.text(max_size=40))
@example(text="pulse.delta_v=1e5")
@example(text="=")
@example(text="a=[1,")
def test_parse_set_never_fails_unexpectedly(text):
    try:
        out = parse_set((text,))
    except InputError as exc:
        assert "--set" in str(exc)
        return
    assert len(out) == 1


@given(env=st.sampled_from(["jari", "generic_seat"]), key=st.sampled_from(_MODEL_KEYS + _ENV_KEYS + _GS_KEYS),
       value=toml_value)
@example(env="jari", key="pulse.delta_v", value=1e5)
@example(env="jari", key="pulse.delta_v", value=1e9)
@example(env="jari", key="pulse.start", value=1e12)
@example(env="generic_seat", key="head_restraint.backset.unit", value="m")
@example(env="generic_seat", key="head_restraint.height", value=-2000.0)
def test_set_values_load_or_are_refused_by_name(env, key, value):
    from bmh.run import check_case_plausible

    try:
        mspec, espec = load_case("bmh50m", env, overrides={key: value})
        check_case_plausible(mspec, espec)
    except BmhError as exc:
        msg = str(exc)
        table = key.split(".")[0]
        assert _names_the_item(msg, key, key.rsplit(".", 1)[0], table), msg
        assert "\n" not in msg
        return
    # it loaded: then it is a usable case
    assert espec.pulse.time_s[-1] <= 10.0 and len(espec.pulse.time_s) <= 1_000_002


# ------------------------------------------------------------------------ TOML edits
def _builtin_raw(kind: str, name: str) -> dict[str, Any]:
    folder = {"model": "models", "env": "environments"}[kind]
    file = {"bmh50m": "bmh50m.toml", "generic_seat": "generic_seat.toml", "jari": "jari_rigid_seat.toml"}[name]
    return tomllib.loads(resources.files("bmh.data").joinpath(f"{folder}/{file}").read_text())


def _leaves(d: Any, path: tuple = ()) -> list[tuple]:
    out = []
    if isinstance(d, dict):
        for k, v in d.items():
            out += _leaves(v, (*path, k)) or [(*path, k)]
    elif isinstance(d, list) and d and not all(isinstance(x, (int, float, str)) for x in d):
        for i, v in enumerate(d):
            out += _leaves(v, (*path, i)) or [(*path, i)]
    return out or ([path] if path else [])


_ENV_RAW = {n: _builtin_raw("env", n) for n in ("generic_seat", "jari")}
_ENV_LEAVES = {n: _leaves(r) for n, r in _ENV_RAW.items()}
_MODEL_RAW = _builtin_raw("model", "bmh50m")
_MODEL_LEAVES = _leaves(_MODEL_RAW)


def _edit(raw: dict, path: tuple, action: str, value: Any) -> dict:
    out = copy.deepcopy(raw)
    node = out
    for k in path[:-1]:
        node = node[k]
    last = path[-1]
    if action == "delete":
        del node[last]
    elif action == "replace":
        node[last] = value
    else:  # add an unknown key next to it
        if isinstance(node, dict):
            node["zz_unknown"] = value
    return out


@given(name=st.sampled_from(["generic_seat", "jari"]), data=st.data(),
       action=st.sampled_from(["replace", "delete", "add"]), value=toml_value)
def test_seat_toml_edits_load_or_are_refused_by_name(name, data, action, value):
    path = data.draw(st.sampled_from(_ENV_LEAVES[name]), label="path")
    raw = _edit(_ENV_RAW[name], path, action, value)
    try:
        parse_environment(raw, f"bmh:environments/{name}.toml")
    except BmhError as exc:
        msg = str(exc)
        names = [str(p) for p in path if isinstance(p, str)]
        assert _names_the_item(msg, *names, "zz_unknown"), (path, msg)
        return


@given(data=st.data(), action=st.sampled_from(["replace", "delete", "add"]), value=toml_value)
def test_model_toml_edits_load_or_are_refused_by_name(data, action, value):
    path = data.draw(st.sampled_from(_MODEL_LEAVES), label="path")
    raw = _edit(_MODEL_RAW, path, action, value)
    try:
        parse_model(raw, "bmh:models/bmh50m.toml")
    except BmhError as exc:
        msg = str(exc)
        names = [str(p) for p in path if isinstance(p, str)]
        assert _names_the_item(msg, *names, "zz_unknown"), (path, msg)


@given(backset_mm=st.floats(1.0, 300.0), unit=st.sampled_from(["mm", "cm", "m"]),
       dv_kmh=st.floats(4.0, 50.0), vunit=st.sampled_from(["km/h", "m/s"]))
def test_a_unit_change_with_the_value_converted_gives_the_same_spec(backset_mm, unit, dv_kmh, vunit):
    raw = copy.deepcopy(_ENV_RAW["generic_seat"])
    ref = parse_environment(raw, "bmh:environments/generic_seat.toml")
    raw["head_restraint"]["backset"].update(value=backset_mm, unit="mm")
    raw["pulse"]["delta_v"].update(value=dv_kmh, unit="km/h")
    a = parse_environment(raw, "bmh:environments/generic_seat.toml")
    raw["head_restraint"]["backset"].update(value=backset_mm * {"mm": 1, "cm": 0.1, "m": 1e-3}[unit], unit=unit)
    raw["pulse"]["delta_v"].update(value=dv_kmh / 3.6 if vunit == "m/s" else dv_kmh, unit=vunit)
    b = parse_environment(raw, "bmh:environments/generic_seat.toml")
    assert b.head_restraint.backset == pytest.approx(a.head_restraint.backset, rel=1e-12)
    assert len(b.pulse.time_s) == len(a.pulse.time_s) or abs(len(b.pulse.time_s) - len(a.pulse.time_s)) <= 1
    n = min(len(a.pulse.time_s), len(b.pulse.time_s))
    np.testing.assert_allclose(b.pulse.accel_m_s2[:n], a.pulse.accel_m_s2[:n], rtol=1e-9, atol=1e-9)
    assert ref.head_restraint is not None


# ------------------------------------------------------------------------ run options
@given(text=st.text(max_size=20) | st.builds(lambda v, u: f"{v}{u}", any_number, st.sampled_from(["ms", "s", " ms", ""])))
@example(text="0ms")
@example(text="-1ms")
@example(text="1e999ms")
@example(text="nanms")
def test_time_option_text_is_a_positive_time_or_refused(text):
    try:
        v = parse_duration(text, "--dt")
    except InputError as exc:
        assert str(exc).startswith("--dt ")
        return
    assert math.isfinite(v) and v > 0


@given(dt=any_number, duration=any_number, out=any_number, integrator=st.sampled_from(["euler", "rk4", "rk45"]))
@example(dt=0.0, duration=0.3, out=1e-4, integrator="euler")
@example(dt=1e-4, duration=0.3, out=0.0, integrator="euler")
@example(dt=float("nan"), duration=0.3, out=1e-4, integrator="euler")
def test_sim_settings_are_checked_before_any_division(dt, duration, out, integrator):
    try:
        check_sim_settings(duration, dt, out, integrator, names=CLI_SETTING_NAMES)
    except InputError as exc:
        assert str(exc).startswith(("--dt", "--duration", "--output-interval", "--integrator")), str(exc)
        return
    assert 1e-7 <= dt <= 2e-3 and duration >= 10 * dt and out >= dt


# ------------------------------------------------------------------------ full runs (few, short)
@settings(max_examples=max(3, settings().max_examples // 10), deadline=60_000)
@given(shift_steps=st.integers(1, 400), dv_kmh=st.floats(6.0, 30.0))
def test_a_shifted_pulse_gives_the_same_motion_shifted(shift_steps, dv_kmh):
    from bmh.env.pulse import power_triangle
    from bmh.run import simulate

    t, a = power_triangle(dv_kmh / 3.6, 10 * G0, 5 * G0, 0.5)
    shift = shift_steps * 1e-4  # whole output samples
    dur = 0.06
    ref = simulate("bmh50m", "jari", pulse=(t, a), duration_s=dur, criteria=False, force=True)
    late = simulate("bmh50m", "jari", pulse=(np.round(t + shift, 12), a), duration_s=dur + shift,
                    criteria=False, force=True)
    for ch in ("head_rel_t1_rot_deg", "t1_x_m", "ts1_rot_deg", "upper_neck_fx_n"):
        x0 = ref.responses[ch].values
        x1 = late.responses[ch].values[shift_steps:shift_steps + x0.size]
        scale = max(1.0, float(np.abs(x0).max()))
        assert np.abs(x1 - x0).max() <= 1e-6 * scale, ch


@settings(max_examples=max(3, settings().max_examples // 12), deadline=60_000,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(bom=st.booleans(), crlf=st.booleans(), unit=st.sampled_from(["m_s2", "g"]))
def test_csv_variants_give_the_same_run(tmp_path, bom, crlf, unit):
    from bmh.env.pulse import power_triangle
    from bmh.run import simulate

    assume(bom or crlf or unit == "g")
    t, a = power_triangle(16 / 3.6, 10 * G0, 5 * G0, 0.5, dt_s=1e-4)
    t = np.round(t, 10)
    p0, p1 = tmp_path / "a.csv", tmp_path / "b.csv"
    p0.write_bytes(_csv_text(t, a))
    p1.write_bytes(_csv_text(t, a, unit=unit, bom=bom, crlf=crlf, extra=["note"]))
    r0 = simulate("bmh50m", "jari", pulse=str(p0), duration_s=0.05, criteria=False, force=True)
    r1 = simulate("bmh50m", "jari", pulse=str(p1), duration_s=0.05, criteria=False, force=True)
    np.testing.assert_allclose(r1.responses["head_rel_t1_rot_deg"].values, r0.responses["head_rel_t1_rot_deg"].values,
                               rtol=1e-9, atol=1e-9)


@given(t=st.lists(any_number, max_size=6) | any_number, a=st.lists(any_number, max_size=6) | st.text(max_size=4))
@example(t=[0.0, 0.1], a=[0.0])
@example(t=[0.0, 1e6], a=[0.0, 1.0])
def test_array_pulses_load_or_are_refused_by_name(t, a):
    try:
        load_case("bmh50m", "jari", pulse=(t, a))
    except InputError as exc:
        assert str(exc).startswith("pulse"), str(exc)
