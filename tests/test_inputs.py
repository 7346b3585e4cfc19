"""Inputs and environment: encodings, plausibility of masses, provenance of --set, limits
checked before a run, and the messages of failures that used to be "internal error"."""

from __future__ import annotations

import json
import os
import pickle
import subprocess
import sys
from importlib import resources
from pathlib import Path

import pytest

import bmh.run
from bmh.cli.main import main
from bmh.errors import InputError, ModelDefinitionError
from bmh.model import load_case, load_model
from bmh.model.plausibility import check_masses, mass_problems

SRC = str(Path(bmh.run.__file__).resolve().parents[1])
SHIPPED = resources.files("bmh.data").joinpath("models/bmh50m.toml").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def short_pulse(tmp_path_factory):
    # a 30 ms triangle of 6 g: dV 3.2 km/h, plausible, over before a 40 ms run ends
    p = tmp_path_factory.mktemp("pulse") / "short.csv"
    p.write_text("time_s,accel_x_g\n0,0\n0.015,6\n0.03,0\n0.04,0\n", encoding="utf-8")
    return p


def short_run(out, pulse, *extra):
    return ["run", "--pulse", str(pulse), "--duration", "40ms", "--out", str(out),
            "--no-plots", "--no-animation", *extra]


# ------------------------------------------------------------------ encodings
def test_reads_are_utf8_in_an_ascii_locale(tmp_path):
    # the shipped model, a copy with a BOM and a non-ASCII comment, a pulse with a BOM
    model = tmp_path / "model.toml"  # the name in ASCII: an ASCII locale cannot pass it on argv
    model.write_bytes(b"\xef\xbb\xbf# Kopf \xc2\xb5 \xe2\x80\x94 test\n" + SHIPPED.encode("utf-8"))
    env = {**os.environ, "LC_ALL": "C", "LANG": "C", "PYTHONUTF8": "0", "PYTHONPATH": SRC}
    code = ("import sys; from bmh.cli.main import main; "
            "assert sys.getfilesystemencoding() == 'ascii' or sys.flags.utf8_mode == 0; "
            f"sys.exit(main(['model', 'show']) or main(['model', 'show', '--model', {str(model)!r}]))")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, timeout=300, check=False)
    assert r.returncode == 0, r.stderr.decode(errors="replace")
    assert b"joints.t3.stiffness" in r.stdout


def test_non_utf8_model_names_the_file(tmp_path, capsys):
    bad = tmp_path / "latin1.toml"
    bad.write_bytes("# Modell f\u00fcr Test\n".encode("latin-1") + SHIPPED.encode("utf-8"))
    assert main(["model", "show", "--model", str(bad)]) == 1
    err = capsys.readouterr().err
    assert str(bad) in err and "not UTF-8 text (byte 10"  # "# Modell f" is 10 bytes, then 0xfc in err and "internal error" not in err


# ------------------------------------------------------------------ masses and inertias
def test_shipped_model_is_plausible():
    assert mass_problems(load_model("bmh50m")) == []


@pytest.mark.parametrize("overrides, key", [
    ({"bodies.head.mass": 1000.0}, "bodies.head.mass"),
    ({"bodies.head.mass": 1e-9}, "bodies.head.mass"),
    ({"bodies.ts5.mass.unit": "g"}, "bodies.ts5.mass"),   # the pelvis in g: 13 g
    ({"bodies.ts3.inertia": 1e30}, "bodies.ts3.inertia"),
])
def test_implausible_masses_are_refused(overrides, key):
    m = load_model("bmh50m", overrides=overrides)
    with pytest.raises(InputError, match=rf"{key.replace('.', chr(92) + '.')}: .*expected .*--force"):
        check_masses(m)
    assert any(p.startswith(key) for p in check_masses(m, force=True))


def test_head_of_1000_kg_through_the_cli(tmp_path, short_pulse, capsys):
    out = tmp_path / "r"
    assert main(short_run(out, short_pulse, "--set", "bodies.head.mass=1000")) == 1
    err = capsys.readouterr().err
    assert "bodies.head.mass: 1000 kg, expected" in err and "--force" in err
    # forced: whatever happens, no SciPy wording and no internal error
    rc = main(short_run(out, short_pulse, "--set", "bodies.head.mass=1000", "--force"))
    err = capsys.readouterr().err
    assert "termination condition" not in err and "internal error" not in err
    if rc == 0:
        s = json.loads((out / "summary.json").read_text())
        assert s["run"]["force"] is True
        assert any(w.startswith("bodies.head.mass") for w in s["warnings"])
    else:
        assert not out.exists()


# ------------------------------------------------------------------ provenance of --set
def test_set_on_a_unit_changes_the_provenance(capsys):
    m, _ = load_case("bmh50m", "jari", overrides={"joints.t3.stiffness.unit": "N*m/deg"})
    p = next(p for p in m.parameters if p.path == "joints.t3.stiffness")
    assert p.source.startswith("user: --set joints.t3.stiffness.unit='N*m/deg' (was SEED")
    assert p.source_class == "user"
    assert main(["model", "show", "--set", 'joints.t3.stiffness.unit="N*m/deg"', "--source-class", "user"]) == 0
    assert "joints.t3.stiffness" in capsys.readouterr().out


def test_set_on_a_value_is_recorded_in_parameters_csv(tmp_path, short_pulse):
    out = tmp_path / "r"
    assert main(short_run(out, short_pulse, "--set", "joints.t3.stiffness=600")) == 0
    rows = (out / "parameters.csv").read_text(encoding="utf-8").splitlines()
    row = next(r for r in rows if ",joints.t3.stiffness," in r)
    assert ",user,user: --set joints.t3.stiffness=600 (was SEED" in row


# ------------------------------------------------------------------ limits before the run
def test_duration_upper_bound(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(bmh.run, "simulate", lambda *a, **k: pytest.fail("simulated"))
    assert main(["run", "jari", "--duration", "1000s", "--out", str(tmp_path / "r")]) == 1
    assert "--duration 1000 s: expected at most 5 s" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


def test_unwritable_out_found_before_the_run(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(bmh.run, "simulate", lambda *a, **k: pytest.fail("simulated"))
    real = os.access
    monkeypatch.setattr(os, "access", lambda p, mode: False if Path(p) == tmp_path else real(p, mode))
    assert main(["run", "jari", "--out", str(tmp_path / "r")]) == 1
    assert "no permission to write in" in capsys.readouterr().err


def test_fine_step_keeps_the_output_interval(tmp_path, short_pulse):
    out = tmp_path / "r"
    assert main(short_run(out, short_pulse, "--dt", "0.01ms")) == 0
    s = json.loads((out / "summary.json").read_text())
    assert s["run"]["dt_s"] == 1e-5 and s["run"]["output_interval_s"] == 1e-4
    # 40 ms at 0.1 ms: 401 samples (not 4001)
    assert len((out / "responses.csv").read_text().splitlines()) == 1 + 401


def test_rk4_at_the_default_step_says_which_step(tmp_path, capsys):
    assert main(["run", "jari", "--integrator", "rk4", "--out", str(tmp_path / "r")]) == 1
    err = capsys.readouterr().err
    assert "rk4 needs dt <= 0.0025 ms for the shipped models (at 0.1 ms" in err
    # the step it names is one it accepts (the message of issue 22 item 9 named the step it had just failed at)
    assert "pass --dt 0.0025ms" in err


def test_summary_numbers_are_rounded(tmp_path, short_pulse):
    out = tmp_path / "r"
    assert main(short_run(out, short_pulse)) == 0
    text = (out / "summary.json").read_text()
    floats = []

    def walk(o):
        if isinstance(o, dict):
            for v in o.values():
                walk(v)
        elif isinstance(o, list):
            for v in o:
                walk(v)
        elif isinstance(o, float):
            floats.append(o)

    walk(json.loads(text))
    assert floats
    for x in floats:
        digits = repr(abs(x)).split("e")[0].replace(".", "").lstrip("0")
        assert len(digits) <= 7, x
    assert "np.float64" not in text


# ------------------------------------------------------------------ signals and messages
def test_ctrl_c_exits_130(monkeypatch, capsys):
    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(bmh.run, "run_case", interrupted)
    assert main(["run", "jari", "--out", "x"]) == 130
    assert "bmh: interrupted" in capsys.readouterr().err


def test_damaged_numba_cache_gives_a_hint(monkeypatch, capsys):
    def damaged(*a, **k):
        raise pickle.UnpicklingError("invalid load key, '\\x00'.")

    monkeypatch.setattr(bmh.run, "run_case", damaged)
    monkeypatch.delenv("NUMBA_CACHE_DIR", raising=False)
    assert main(["run", "jari", "--out", "x"]) == 1
    err = capsys.readouterr().err
    assert "internal error" not in err and "NUMBA_CACHE_DIR" in err and "__pycache__" in err


def test_no_numpy_reprs_in_messages(tmp_path):
    import numpy as np

    from bmh.env.pulse import check_pulse

    with pytest.raises(InputError) as e:
        check_pulse(np.array([0.0, 0.2, 0.1]), np.zeros(3))
    assert "np.float64" not in str(e.value) and "0.2 -> 0.1 s" in str(e.value)
    with pytest.raises(ModelDefinitionError) as e:
        load_model("bmh50m", overrides={"joints.t3.stiffness": np.float64(-5.0)})
    assert "np.float64" not in str(e.value)


def test_numpy_override_values_become_plain(tmp_path):
    import numpy as np

    m = load_model("bmh50m", overrides={"joints.t3.stiffness": np.float64(600.0)})
    p = next(p for p in m.parameters if p.path == "joints.t3.stiffness")
    assert p.source.startswith("user: --set joints.t3.stiffness=600.0 (was")
    with pytest.raises(ModelDefinitionError) as e:
        load_model("bmh50m", overrides={"joints.t3.stiffness": np.float64("nan")})
    assert "np.float64" not in str(e.value) and "nan" in str(e.value)


@pytest.mark.parametrize("path, value", [
    ("seat.surfaces.seat_back_face.normal_angle", 400.0),  # a slip for 40
    ("seat.surfaces.cushion.normal_angle", -181.0),
])
def test_a_face_angle_beyond_a_half_turn_is_refused(path, value):
    from bmh.errors import BmhError
    from bmh.model import load_case

    with pytest.raises(BmhError, match=r"normal_angle\.value: .* expected an angle in \(-180, 180\] deg"):
        load_case("bmh50m", "generic_seat", overrides={path: value})
    load_case("bmh50m", "generic_seat", overrides={path: 180.0 if value > 0 else -179.0})  # inside: loads


def test_a_face_angle_in_rad_that_reads_as_deg_says_so():
    from bmh.errors import BmhError
    from bmh.model import load_case

    with pytest.raises(BmhError, match=r"20.2533 rad, .* is the unit deg\?"):
        load_case("bmh50m", "jari", overrides={"seat.planes.seat_back.normal_angle.unit": "rad"})
