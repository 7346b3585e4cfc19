"""Tests of bmh.io.isomme: ISO-MME export layout, channel codes, round trip, atomicity."""

from __future__ import annotations

import math

import numpy as np
import pytest
import xarray as xr

from bmh.errors import InputError
from bmh.io import isomme
from bmh.io.isomme import (
    CHANNEL_SPECS,
    channel_code,
    isomme_to_dataset,
    read_isomme,
    write_isomme,
)


def make_responses(n: int = 301, dt_s: float = 1e-4) -> xr.Dataset:
    t = np.arange(n) * dt_s
    data = {}
    for k, name in enumerate(CHANNEL_SPECS):
        unit = name.rsplit("_", 1)[-1]
        data[name] = ("time_s", (k + 1) * np.sin(2 * np.pi * 7 * t + 0.1 * k),
                      {"units": unit, "long_name": f"channel {name}"})
    data["t1_rot_deg"] = ("time_s", np.full(n, 10.0), {"units": "deg", "long_name": "TS1"})
    data["node_x_m"] = (("time_s", "node"), np.zeros((n, 2)), {"units": "m"})
    return xr.Dataset(data, coords={"time_s": ("time_s", t, {"units": "s"}),
                                    "node": ("node", np.array(["head_cg", "t1sp"],
                                                              dtype=object))},
                      attrs={"model_name": "bmh50m", "environment_name": "jari"})


def test_channel_codes():
    # test object S (sled), position 1, main location, fine 1, fine 2, fine 3 (VH = 50th
    # percentile human male model), dimension, direction, filter class 0 (unfiltered)
    assert channel_code("head_accel_x_m_s2") == "S1HEAD0000VHACX0"
    assert channel_code("upper_neck_my_nm") == "S1NECKUP00VHMOY0"
    assert channel_code("lower_neck_fz_n") == "S1NECKLO00VHFOZ0"
    assert channel_code("t1_rot_deg") == "S1THSP0100VHANY0"
    assert channel_code("oc_rel_t1_x_m") == "S1NECK00DIVHDSX0"
    assert channel_code("sled_accel_x_m_s2") == "S0SLED000000ACX0"
    assert channel_code("seatback_force_n") == "S1SEBA000000FO00"
    assert channel_code("head_accel_x_m_s2", position="3", filter_class="A") == \
        "S3HEAD0000VHACXA"
    codes = [channel_code(n) for n in CHANNEL_SPECS]
    assert len(set(codes)) == len(codes)
    assert all(len(c) == 16 for c in codes)
    with pytest.raises(InputError, match="channel 'neck_shear' is unknown"):
        channel_code("neck_shear")
    with pytest.raises(InputError, match="malformed"):
        channel_code("head_accel_x_m_s2", position="10")


def test_layout_and_header(tmp_path):
    out = write_isomme(make_responses(), tmp_path / "run42")
    assert out == tmp_path / "run42"
    assert (out / "run42.mme").is_file()
    chn = (out / "Channel" / "run42.chn").read_text()
    n = len(CHANNEL_SPECS)
    assert sorted(p.name for p in (out / "Channel").iterdir()) == sorted(
        ["run42.chn"] + [f"run42.{k:03d}" for k in range(1, n + 1)])
    assert f"Number of channels          :{n}\n" in chn
    mme = (out / "run42.mme").read_text().splitlines()
    assert mme[0] == "Data format                 :ISO-MME"
    # every header line: key padded to 28 characters, then ':'
    first = (out / "Channel" / "run42.001").read_text().splitlines()
    header = [line for line in first if ":" in line]
    assert all(line[28] == ":" for line in header + mme)
    assert "Channel code                :S0SLED000000ACX0" in header
    assert "Number of samples           :301" in header
    assert "Unit                        :m/(s*s)" in header
    # 301 samples follow the header
    assert len(first) - len(header) == 301


def test_si_units_in_file(tmp_path):
    test = read_isomme(write_isomme(make_responses(), tmp_path / "t"))
    ch = test.channels["S1THSP0100VHANY0"]
    assert ch.unit == "rad"
    # 10 deg = 10 pi / 180 = 0.17453292519943295 rad
    np.testing.assert_allclose(ch.values, math.pi / 18, rtol=1e-15)
    assert test.channels["S1NECKUP00VHMOY0"].unit == "Nm"
    assert test.channels["S1NECKUP00VHFOX0"].unit == "N"
    assert test.info["Test number"] == "t"
    assert isinstance(test.info["Comments"], list)


def test_round_trip_exact(tmp_path):
    ds = make_responses()
    back = isomme_to_dataset(read_isomme(write_isomme(ds, tmp_path / "rt")))
    assert set(back.data_vars) == set(CHANNEL_SPECS)
    for name in CHANNEL_SPECS:
        np.testing.assert_allclose(back[name].values, ds[name].values, rtol=1e-15, atol=0)
    np.testing.assert_allclose(back["time_s"].values, ds["time_s"].values, rtol=0,
                               atol=1e-15)
    assert back["t1_rot_deg"].attrs["units"] == "deg"
    assert back["upper_neck_my_nm"].attrs["units"] == "N*m"


def test_selected_channels_and_unknown(tmp_path):
    ds = make_responses()
    test = read_isomme(write_isomme(ds, tmp_path / "sel",
                                    channels=["head_accel_x_m_s2", "upper_neck_fx_n"]))
    assert list(test.channels) == ["S1HEAD0000VHACX0", "S1NECKUP00VHFOX0"]
    with pytest.raises(InputError, match="channel 'head_speed_m_s' is unknown"):
        write_isomme(ds, tmp_path / "bad", channels=["head_speed_m_s"])
    with pytest.raises(InputError, match="channel 'ic_x_m' is missing"):
        write_isomme(ds.drop_vars("ic_x_m"), tmp_path / "bad", channels=["ic_x_m"])
    assert not (tmp_path / "bad").exists()


def test_existing_folder_and_overwrite(tmp_path):
    ds = make_responses()
    out = write_isomme(ds, tmp_path / "x")
    # bmh's own export is replaced (its old channel files go)
    write_isomme(ds, out, channels=["ic_x_m"])
    assert list(read_isomme(out).channels) == ["S1ILAC0000VHDSX0"]
    assert sorted(p.name for p in (out / "Channel").iterdir()) == ["x.001", "x.chn"]
    # a file bmh did not write: refused, then kept with overwrite
    (out / "photo.jpg").write_bytes(b"\xff\xd8")
    with pytest.raises(InputError, match=r"holds 1 file bmh did not write \(photo.jpg\)"):
        write_isomme(ds, out)
    notes: list[str] = []
    write_isomme(ds, out, channels=["ic_z_m"], overwrite=True, notes=notes)
    assert (out / "photo.jpg").read_bytes() == b"\xff\xd8"
    assert notes == [f"kept 1 file bmh did not write in {out}: photo.jpg"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x"]  # no temporary left


def test_angle_unit_and_sampling_interval_in_file(tmp_path):
    out = write_isomme(make_responses(), tmp_path / "u")
    chn = (out / "Channel" / "u.chn").read_text(encoding="utf-8")
    files = {}
    for f in sorted((out / "Channel").glob("u.[0-9]*")):
        head = {k.strip(): v.strip() for k, v in (ln.split(":", 1) for ln in
                                                   f.read_text(encoding="utf-8").splitlines() if ":" in ln)}
        files[head["Laboratory channel code"]] = head
    # the angle channels are in rad (physical dimension AN) and say so in their names
    t1 = files["t1_rot_rad"]
    assert t1["Unit"] == "rad"
    assert "S1THSP0100VHANY0 / t1_rot_rad" in chn and "t1_rot_deg" not in chn
    assert not any(k.endswith("_deg") for k in files)
    # 1e-4 s written as typed, not as the mean of the time differences (9.999999999999999e-05)
    assert t1["Sampling interval"] == "0.0001"


def test_failure_leaves_no_half_written_folder(tmp_path, monkeypatch):
    ds = make_responses()
    real = isomme._write_folder

    def failing(folder, *args):
        real(folder, *args)  # everything written ...
        raise OSError("disk full")  # ... then a failure before the rename

    monkeypatch.setattr(isomme, "_write_folder", failing)
    with pytest.raises(OSError, match="disk full"):
        write_isomme(ds, tmp_path / "y")
    assert list(tmp_path.iterdir()) == []
    # an existing folder survives a failed overwrite unchanged
    monkeypatch.setattr(isomme, "_write_folder", real)
    write_isomme(ds, tmp_path / "y", channels=["ic_x_m"])
    monkeypatch.setattr(isomme, "_write_folder", failing)
    with pytest.raises(OSError):
        write_isomme(ds, tmp_path / "y", overwrite=True)
    assert list(read_isomme(tmp_path / "y").channels) == ["S1ILAC0000VHDSX0"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["y"]


def test_bad_test_number_and_parent(tmp_path):
    with pytest.raises(InputError, match="test number 'a b' is invalid"):
        write_isomme(make_responses(), tmp_path / "out", test_number="a b")
    with pytest.raises(InputError, match="parent folder does not exist"):
        write_isomme(make_responses(), tmp_path / "missing" / "out")


def test_reader_errors(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        read_isomme(tmp_path / "none")
    out = write_isomme(make_responses(), tmp_path / "r")
    f = out / "Channel" / "r.002"
    lines = f.read_text().splitlines()
    f.write_text("\n".join(lines[:-1]) + "\n")  # drop one sample
    with pytest.raises(InputError, match="holds 300 samples but 'Number of samples' is 301"):
        read_isomme(out)
    (out / "Channel" / "r.chn").unlink()
    with pytest.raises(InputError, match=r"'Channel/r.chn' is missing"):
        read_isomme(out)
