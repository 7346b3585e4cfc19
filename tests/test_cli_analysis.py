"""Tests of the analysis commands: bmh criteria, bmh rate, bmh export."""

from __future__ import annotations

import json

import numpy as np
import pytest
import xarray as xr

from bmh.io.isomme import read_isomme
from bmh.responses import CHANNELS as RESPONSE_CHANNELS

CHANNELS = list(RESPONSE_CHANNELS)  # the schema of docs/conventions.md


@pytest.fixture()
def bmh_main():
    """bmh.cli.main.main, with every command registered (an import failure of any command
    module is a test failure, never stubbed away)."""
    from bmh.cli.main import main

    return main


def test_every_command_is_registered(bmh_main, capsys):
    # the analysis commands share the CLI with the run commands: all of them are there
    assert bmh_main(["--help"]) == 0
    listed = capsys.readouterr().out
    for cmd in ("run", "model", "criteria", "rate", "export", "calibrate", "validate"):
        assert f"  {cmd} " in listed, cmd


@pytest.fixture()
def run_dir(tmp_path):
    """A run folder with a small synthetic responses.nc (docs/conventions.md schema)."""
    t = np.arange(2001) * 1e-4  # 0.2 s at 10 kHz
    s = np.sin(2 * np.pi * 5.0 * t)
    ch = {name: 0.01 * (k + 1) * s for k, name in enumerate(CHANNELS)}
    ch["t1_accel_x_m_s2"] = np.full(t.size, 50.0)
    ch["head_accel_x_m_s2"] = np.zeros(t.size)
    data = {k: ("time_s", v, {"units": k.rsplit("_", 1)[-1], "long_name": k})
            for k, v in ch.items()}
    x_head = -0.1 * np.sin(2 * np.pi * 2.5 * t)
    data["node_x_m"] = (("time_s", "node"), np.column_stack([x_head, np.zeros(t.size)]),
                        {"units": "m"})
    data["node_z_m"] = (("time_s", "node"), np.zeros((t.size, 2)), {"units": "m"})
    ds = xr.Dataset(data, coords={"time_s": ("time_s", t, {"units": "s"}),
                                  "node": ("node", np.array(["head_cg", "t1sp"],
                                                            dtype=object))},
                    attrs={"model_name": "test", "environment_name": "test", "dt_s": 1e-4})
    d = tmp_path / "run"
    d.mkdir()
    ds.to_netcdf(d / "responses.nc", engine="h5netcdf")
    return d


def write_csv(path, header, rows):
    path.write_text(",".join(header) + "\n"
                    + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows))
    return path


def test_criteria_json(bmh_main, run_dir, capsys):
    assert bmh_main(["criteria", str(run_dir), "--json"]) == 0
    crit = json.loads(capsys.readouterr().out)
    # NIC: a_rel = 50 m/s^2 constant over 0.2 s: 0.2 * 50 + (50 * 0.2)^2 = 10 + 100 = 110
    assert crit["NIC"]["value"] == pytest.approx(110.0, rel=1e-9)
    assert crit["NIC"]["unit"] == "m^2/s^2"
    assert crit["t1_accel_x"]["value"] == pytest.approx(50.0, rel=1e-9)
    assert crit["LNL"]["value"] is None


def test_criteria_table(bmh_main, run_dir, capsys):
    assert bmh_main(["criteria", str(run_dir)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    # the console shows the edge units (ms, g, mm, deg; issue 23), the JSON stays SI
    assert lines[0].split()[:4] == ["criterion", "value", "unit", "t_ms"]
    nic_line = next(line for line in lines if line.startswith("NIC "))
    assert nic_line.split()[1:4] == ["110", "m^2/s^2", "200"]
    t1_line = next(line for line in lines if line.startswith("t1_accel_x "))
    assert t1_line.split()[1:3] == [f"{50.0 / 9.80665:.6g}", "g"]  # 50 m/s^2
    assert any(line.startswith("NDC ") and "n/a" in line for line in lines)


def test_criteria_missing_run(bmh_main, tmp_path, capsys):
    assert bmh_main(["criteria", str(tmp_path / "nope")]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert err.startswith("bmh: error: run folder ") and "does not exist" in err
    (tmp_path / "empty").mkdir()
    assert bmh_main(["criteria", str(tmp_path / "empty")]) == 1
    assert "responses.nc is missing" in capsys.readouterr().err


def test_rate_identical_and_shifted(bmh_main, tmp_path, capsys):
    t = np.arange(1000) * 1e-4
    y = np.exp(-0.5 * ((t - 0.04) / 0.004) ** 2)
    ref = write_csv(tmp_path / "ref.csv", ["time_s", "accel_m_s2"], zip(t, y))
    assert bmh_main(["rate", str(ref), str(ref), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for k in ("overall", "corridor", "phase", "magnitude", "slope"):
        assert out[k] == pytest.approx(1.0, abs=1e-12)
    # comparison delayed by 3 ms = 30 samples of 1000: phase = (200 - 30) / 200 = 0.85
    y2 = np.exp(-0.5 * ((t - 0.043) / 0.004) ** 2)
    sim = write_csv(tmp_path / "sim.csv", ["time_s", "accel_m_s2"], zip(t, y2))
    assert bmh_main(["rate", str(ref), str(sim), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["shift_samples"] == 30
    assert out["phase"] == pytest.approx(0.85, abs=1e-9)
    assert bmh_main(["rate", str(ref), str(sim)]) == 0
    text = capsys.readouterr().out
    assert "phase      0.8500" in text
    assert text.splitlines()[1].startswith("overall ")


def test_rate_columns(bmh_main, tmp_path, capsys):
    t = np.arange(200) * 1e-4
    rows = list(zip(t, np.sin(300 * t), np.cos(300 * t)))
    f = write_csv(tmp_path / "two.csv", ["time_s", "a_m_s2", "b_m_s2"], rows)
    assert bmh_main(["rate", str(f), str(f)]) == 1
    err = capsys.readouterr().err
    assert "value columns ['a_m_s2', 'b_m_s2']" in err and "--column" in err
    assert bmh_main(["rate", str(f), str(f), "--column", "b_m_s2", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["comparison_column"] == "b_m_s2"
    assert bmh_main(["rate", str(f), str(f), "--column", "c_m_s2"]) == 1
    assert "column 'c_m_s2' is missing" in capsys.readouterr().err


def test_rate_separate_columns_and_units(bmh_main, tmp_path, capsys):
    # a reference in g (Excel "CSV UTF-8": with a BOM) against bmh's m/s^2: the same signal
    t = np.arange(1000) * 1e-4
    y = np.exp(-0.5 * ((t - 0.04) / 0.004) ** 2)
    ref = tmp_path / "ref.csv"
    write_csv(ref, ["time_s", "head_ax_g"], zip(t, y))
    ref.write_bytes(b"\xef\xbb\xbf" + ref.read_bytes())
    sim = write_csv(tmp_path / "sim.csv", ["time_s", "head_accel_x_m_s2"], zip(t, y * 9.80665))
    assert bmh_main(["rate", str(ref), str(sim), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["reference_column"] == "head_ax_g" and out["comparison_column"] == "head_accel_x_m_s2"
    assert out["reference_unit"] == "g" and out["comparison_unit"] == "m_s2"
    assert out["overall"] == pytest.approx(1.0, abs=1e-9)
    # the same files with the units denied (both "as is"): the magnitudes differ 9.8x
    assert bmh_main(["rate", str(ref), str(sim), "--ref-unit", "1", "--sim-unit", "1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["magnitude"] < 0.5
    # columns of other names chosen per file; a unit given explicitly
    other = write_csv(tmp_path / "other.csv", ["time_s", "chan1"], zip(t, y * 1000.0))
    assert bmh_main(["rate", str(other), str(sim), "--ref-column", "chan1", "--ref-unit", "mm/s^2"]) == 1
    assert "--ref-unit 'mm/s^2': unknown unit" in capsys.readouterr().err
    assert bmh_main(["rate", str(other), str(sim), "--ref-unit", "g", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["magnitude"] < 0.5  # 1000 g is not 1 g
    # different quantities are refused, as is one unknown unit
    deg = write_csv(tmp_path / "deg.csv", ["time_s", "head_rot_deg"], zip(t, y))
    assert bmh_main(["rate", str(deg), str(sim)]) == 1
    assert "expected the same quantity" in capsys.readouterr().err
    assert bmh_main(["rate", str(other), str(sim)]) == 1
    assert "unit of 'chan1' is unknown" in capsys.readouterr().err


def test_rate_bad_csv(bmh_main, tmp_path, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,x_m\n0.0,1.0\n0.0001,abc\n")
    assert bmh_main(["rate", str(bad), str(bad)]) == 1
    err = capsys.readouterr().err
    assert "line 3, column 'x_m': 'abc' is not a number" in err
    nan = tmp_path / "nan.csv"
    nan.write_text("time_s,x_m\n0.0,1.0\n0.0001,nan\n")
    assert bmh_main(["rate", str(nan), str(nan)]) == 1
    assert "expected a finite number" in capsys.readouterr().err
    notime = tmp_path / "notime.csv"
    notime.write_text("t,x_m\n0.0,1.0\n")
    assert bmh_main(["rate", str(notime), str(notime)]) == 1
    assert "no 'time_s' column" in capsys.readouterr().err


def test_export_isomme(bmh_main, run_dir, tmp_path, capsys):
    out = tmp_path / "mme" / "T001"
    out.parent.mkdir()
    assert bmh_main(["export", str(run_dir), "--format", "isomme", "--out", str(out)]) == 0
    assert "29 channels" in capsys.readouterr().out
    test = read_isomme(out)
    assert test.test_number == "T001"
    assert "S1HEAD0000VHACX0" in test.channels
    # exporting again replaces bmh's own export ...
    assert bmh_main(["export", str(run_dir), "--format", "isomme", "--out", str(out)]) == 0
    capsys.readouterr()
    # ... but a folder holding a file bmh did not write is refused without --overwrite
    (out / "notes.txt").write_text("mine")
    assert bmh_main(["export", str(run_dir), "--format", "isomme", "--out", str(out)]) == 1
    err = capsys.readouterr().err
    assert "holds 1 file bmh did not write (notes.txt)" in err and "--overwrite" in err
    assert bmh_main(["export", str(run_dir), "--format", "isomme", "--out", str(out), "--overwrite"]) == 0
    assert "kept 1 file bmh did not write" in capsys.readouterr().out
    assert (out / "notes.txt").read_text() == "mine"
    # an unknown format is a usage error
    assert bmh_main(["export", str(run_dir), "--format", "csv", "--out", str(out)]) == 2
