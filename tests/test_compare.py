"""`bmh compare`: seats side by side on the Euro NCAP protocol or one pulse.

The comparison is checked against what each seat's own protocol run wrote (its score.json
and summary.json in DIR/seats/<label>/) and against the limits file, never against numbers
copied from a run; the page is opened in headless Chromium (no script error, both seats'
animations play).
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import pytest

from bmh.cli.main import main
from bmh.compare import compare
from bmh.errors import BmhError
from bmh.protocols import euroncap_whiplash as ew
from bmh.protocols.pulses import load_pulse

SEATS = ("seat_yielding_1970s", "seat_all_belts_to_seat")
CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                  "--disable-component-update", "--disable-sync", "--no-first-run"]


@pytest.fixture(scope="module")
def cmp_dir(tmp_path_factory):
    """`bmh compare seat_yielding_1970s seat_all_belts_to_seat --protocol euroncap-whiplash --out DIR`."""
    out = tmp_path_factory.mktemp("compare") / "cmp"
    assert main(["compare", *SEATS, "--protocol", "euroncap-whiplash", "--out", str(out)]) == 0
    return out


def _doc(out: Path) -> dict:
    return json.loads((out / "compare.json").read_text())


def test_compare_json_is_each_seats_own_protocol_result(cmp_dir):
    doc = _doc(cmp_dir)
    assert doc["labels"] == list(SEATS) and doc["protocol"] == "euroncap-whiplash"
    assert doc["pulse_keys"] == ["mid", "high"]
    for seat in doc["seats"]:
        own = json.loads((cmp_dir / seat["folder"] / "score.json").read_text())
        assert own["environment"] == seat["label"]
        for key in ("mid", "high"):
            assert seat["pulses"][key]["points"] == own["pulses"][key]["points"]
            assert seat["pulses"][key]["capped_by"] == own["pulses"][key]["capped_by"]
            assert seat["pulses"][key]["end_stop_artefacts"] == own["pulses"][key]["end_stop_artefacts"]
            summary = json.loads((cmp_dir / seat["folder"] / key / "summary.json").read_text())
            assert seat["pulses"][key]["seatback_rotation_max_deg"] == pytest.approx(
                summary["seat"]["seatback_rot_max_deg"], rel=1e-6)
            for name, c in own["pulses"][key]["criteria"].items():
                row = doc["criteria"][key][name]
                assert row["values"][seat["label"]] == c["value"] and row["colours"][seat["label"]] == c["colour"]
        assert seat["total"]["points"] == own["total"]["points"]
    assert (cmp_dir / "seats" / SEATS[0] / "mid" / "viewer.html").is_file()


def test_every_criterion_carries_the_protocol_limits(cmp_dir):
    doc = _doc(cmp_dir)
    table = ew.load_limits()["pulses"]
    for key in ("mid", "high"):
        for name, lim in table[key]["criteria"].items():
            row = doc["criteria"][key][name]
            assert row["unit"] == lim.unit
            assert row.get("hpl") == lim.hpl and row.get("lpl") == lim.lpl
            assert row.get("capping_limit") == lim.capping
            assert set(row["values"]) == set(SEATS)


def test_seat_back_rotation_is_reported_in_deg_against_the_rear_high_limit(cmp_dir):
    doc = _doc(cmp_dir)
    lim = ew.load_limits()["pulses"]["high"]["criteria"]["seatback_rotation"]
    assert lim.unit == "deg"
    row = doc["criteria"]["high"]["seatback_rotation"]
    for seat in doc["seats"]:
        v = row["values"][seat["label"]]
        # the protocol value is the seat's peak rotation, rounded to the calculator's 2 decimals
        assert v == pytest.approx(seat["pulses"]["high"]["seatback_rotation_max_deg"], abs=0.005 + 1e-9)
        assert ("seatback_rotation" in seat["pulses"]["high"]["capped_by"]) == (v >= lim.capping)
    # the yielding back turns further than the all-belts-to-seat back, on both pulses
    for key in ("mid", "high"):
        r = doc["criteria"][key]["seatback_rotation_max"]["values"]
        assert r[SEATS[0]] > r[SEATS[1]] > 0.0


class _Page(HTMLParser):
    """What the page holds: the rows of the score table, the criteria tables, the iframes."""

    def __init__(self) -> None:
        super().__init__()
        self.table: str | None = None
        self.rows: dict[str, dict[str, list[str]]] = {}
        self.iframes: list[dict[str, str]] = []
        self.groups: list[dict[str, str]] = []
        self._row: list[str] | None = None
        self._cell: list[str] | None = None

    def handle_starttag(self, tag, attrs):
        a = {k: v or "" for k, v in attrs}
        if tag == "table" and a.get("id"):
            self.table = a["id"]
            self.rows[self.table] = {}
        elif tag == "tr" and self.table and (a.get("data-part") or a.get("data-criterion") or a.get("data-channel")):
            self._row = self.rows[self.table].setdefault(a.get("data-part") or a.get("data-criterion") or a["data-channel"], [])
        elif tag in ("td", "th") and self._row is not None:
            self._cell = []
        elif tag == "iframe":
            self.iframes.append(a)
        elif tag == "div" and "anim-group" in a.get("class", ""):
            self.groups.append(a)

    def handle_endtag(self, tag):
        if tag == "table":
            self.table = None
        elif tag == "tr":
            self._row = None
        elif tag in ("td", "th") and self._cell is not None and self._row is not None:
            self._row.append("".join(self._cell).strip())
            self._cell = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)


def _page(text: str) -> _Page:
    p = _Page()
    p.feed(text)
    return p


def test_report_puts_the_seats_side_by_side(cmp_dir):
    doc = _doc(cmp_dir)
    page = _page((cmp_dir / "report.html").read_text())
    score = page.rows["score-table"]
    assert set(score) == {"mid", "high", "geometry", "total"}
    for i, seat in enumerate(doc["seats"]):
        for key in ("mid", "high"):
            assert score[key][1 + i].startswith(f'{seat["pulses"][key]["points"]:.3f} / 1.5')
        assert score["total"][1 + i].startswith(f'{seat["total"]["points"]:.3f} / ')
    for key in ("mid", "high"):
        rows = page.rows[f"criteria-{key}"]
        assert rows["NIC"][0] == "NIC [m^2/s^2]"  # the unit in the row head
        assert rows["t1_accel_x"][0] == "t1_accel_x [g]"
        assert set(doc["criteria"][key]) <= set(rows)
        nic = doc["criteria"][key]["NIC"]
        assert rows["NIC"][-2:] == [f"{nic['values'][s]:.4g}" for s in SEATS]
    # the animations: one group per pulse, one viewer per seat, each a whole viewer page
    assert [g["data-pulse"] for g in page.groups] == ["mid", "high"]
    assert [f["data-seat"] for f in page.iframes] == list(SEATS) * 2
    assert all('id="bmh-data"' in f["srcdoc"] and 'id="slider"' in f["srcdoc"] for f in page.iframes)
    man = json.loads((cmp_dir / ".bmh-run.json").read_text())
    assert man["kind"] == "compare" and {"compare.json", "report.html"} <= set(man["files"])


def test_a_single_pulse_from_a_file_gives_the_same_criteria_without_limits(tmp_path, cmp_dir):
    """The Rear-Mid pulse given as a CSV file (not the built-in name): the criteria are the
    same numbers as the protocol's Rear-Mid run, but not scored (no limits for a user pulse)."""
    csv = tmp_path / "my_sled.csv"
    shutil.copy(load_pulse("euroncap-mid").csv_path, csv)
    res = compare(list(SEATS), pulse=csv, out=tmp_path / "p", labels=["weak", "strong"])
    doc = res.doc
    assert doc["pulse"]["euroncap_pulse"] is None and doc["pulse_keys"] == ["pulse"]
    proto = _doc(cmp_dir)["criteria"]["mid"]
    for lab, seat in zip(("weak", "strong"), SEATS, strict=True):
        row = doc["criteria"]["pulse"]["NIC"]
        assert "hpl" not in row and "capping_limit" not in row
        assert row["values"][lab] == pytest.approx(proto["NIC"]["values"][seat], abs=0.005 + 1e-9)
        assert doc["criteria"]["pulse"]["t_hrc_start"]["values"][lab] == pytest.approx(
            proto["t_hrc_start"]["values"][seat], abs=0.05 + 1e-9)  # ms
        assert res[lab].pulses["pulse"]["points"] is None
    page = _page((tmp_path / "p" / "report.html").read_text())
    assert page.rows["score-table"]["pulse"][1:] == ["not scored", "not scored"]
    assert [f["data-seat"] for f in page.iframes] == ["weak", "strong"]


# ------------------------------------------------------------------- refused, nothing written
@pytest.mark.parametrize(("seats", "kw", "needle"), [
    (["seat_yielding_1970s"], {}, "expected at least two seats"),
    (["seat_yielding_1970s", "seat_yielding_1970s"], {}, "both labelled 'seat_yielding_1970s'"),
    (["seat_yielding_1970s", "no_such_seat"], {}, "'no_such_seat': neither a built-in name"),
    (["seat_yielding_1970s", "generic_seat"], {"labels": ["a"]}, "1 labels for 2 seats"),
    (["seat_yielding_1970s", "generic_seat"], {"labels": ["a", "../b"]}, "label '../b' is not usable"),
    (["seat_yielding_1970s", "generic_seat"], {"protocol": "no-such-protocol"}, "protocol 'no-such-protocol': unknown"),
    (["seat_yielding_1970s", "generic_seat"], {"pulse": "no-such-pulse"}, "pulse 'no-such-pulse': neither a built-in pulse"),
])
def test_bad_input_is_refused_before_anything_runs(tmp_path, seats, kw, needle):
    with pytest.raises(BmhError, match=needle.replace("(", r"\(").replace(".", r"\.")):
        compare(seats, out=tmp_path / "o", **kw)
    assert not (tmp_path / "o").exists()


def test_cli_refuses_protocol_and_pulse_together(tmp_path, capsys):
    assert main(["compare", *SEATS, "--protocol", "euroncap-whiplash", "--pulse", "euroncap-mid",
                 "--out", str(tmp_path / "o")]) == 1
    assert "expected one of them" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_failing_seat_writes_nothing(tmp_path, monkeypatch):
    """The second seat's run fails: no report, no half folder (completely or not at all)."""
    from bmh.compare import runner

    real = runner._run_pulse_seat
    calls = []

    def second_fails(*args, **kwargs):
        calls.append(args[3])
        if len(calls) == 2:
            raise BmhError("the second seat failed (test)")
        return real(*args, **kwargs)

    monkeypatch.setattr(runner, "_run_pulse_seat", second_fails)
    with pytest.raises(BmhError, match="second seat failed"):
        compare(list(SEATS), pulse="euroncap-mid", out=tmp_path / "o", duration_s=0.15)
    assert calls == list(SEATS)
    assert not (tmp_path / "o").exists()
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".o")]  # no temporary folder left


def test_a_folder_of_other_files_is_refused_before_the_runs(tmp_path, monkeypatch):
    from bmh.compare import runner

    out = tmp_path / "o"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    monkeypatch.setattr(runner, "_run_pulse_seat", lambda *a, **k: pytest.fail("ran"))
    with pytest.raises(BmhError, match="bmh did not write"):
        compare(list(SEATS), pulse="euroncap-mid", out=out)
    assert [p.name for p in out.iterdir()] == ["notes.txt"]


# ------------------------------------------------------------------------- in a real browser
def _have_chromium() -> bool:
    return os.access(CHROMIUM, os.X_OK)


@pytest.mark.skipif(not _have_chromium(), reason="needs /usr/bin/chromium (.ci/run installs it)")
def test_report_plays_both_animations_in_headless_chromium(cmp_dir):
    """report.html#play in Chromium (virtual time): the shared clock runs, every seat's viewer
    page follows it (its frame advances), and the browser logs no script error."""
    uri = (cmp_dir / "report.html").resolve().as_uri() + "#play"
    with tempfile.TemporaryDirectory(prefix="bmh-chromium-") as profile:
        proc = subprocess.run([CHROMIUM, *CHROMIUM_FLAGS, f"--user-data-dir={profile}", "--enable-logging=stderr",
                               "--v=0", "--virtual-time-budget=4000", "--dump-dom", uri],
                              capture_output=True, text=True, timeout=180, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    page = _page(proc.stdout)
    assert len(page.groups) == 2 and all(float(g["data-t-ms"]) > 0 for g in page.groups)
    frames = [int(f.get("data-frame", "0")) for f in page.iframes]
    assert len(frames) == 4 and all(k > 0 for k in frames), frames
    errors = [ln for ln in proc.stderr.splitlines() if "CONSOLE" in ln and ("Uncaught" in ln or "Error" in ln)]
    assert not errors, errors


@pytest.mark.skipif(not (_have_chromium() and shutil.which(CHROMEDRIVER)),
                    reason="needs /usr/bin/chromium and /usr/bin/chromedriver "
                           "(Debian: apt-get install -y chromium chromium-driver)")
def test_report_controls_drive_both_seats_in_chromium(cmp_dir, tmp_path):
    """As a user: the shared slider moves both seats' figures to the same time; each seat's
    own play button plays its animation; no SEVERE entry in the browser log."""
    import time

    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.common.by import By

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in (*CHROMIUM_FLAGS, f"--user-data-dir={tempfile.mkdtemp(dir=tmp_path)}", "--window-size=1500,1000"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)
    try:
        driver.get((cmp_dir / "report.html").resolve().as_uri())
        group = driver.find_elements(By.CSS_SELECTOR, ".anim-group")[0]
        driver.execute_script("const s = arguments[0].querySelector('input.sync'); s.value = 120;"
                              "s.dispatchEvent(new Event('input', {bubbles: true}));", group)
        heads = []
        for f in group.find_elements(By.CSS_SELECTOR, "iframe.viewer"):
            driver.switch_to.frame(f)
            t = driver.find_element(By.ID, "time").text
            assert t.startswith("t = 1") and abs(float(t.split()[2]) - 120.0) <= 2.1, t
            heads.append(driver.find_element(By.ID, "head-cg").get_attribute("cx"))
            driver.find_element(By.ID, "play").click()  # the seat's own animation plays
            f0 = int(driver.find_element(By.TAG_NAME, "body").get_attribute("data-frame"))
            time.sleep(0.5)
            assert int(driver.find_element(By.TAG_NAME, "body").get_attribute("data-frame")) > f0
            driver.switch_to.default_content()
        assert len(heads) == 2 and heads[0] != heads[1]  # two seats, two different heads at 120 ms
        errors = [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]
        assert not errors, errors
    finally:
        driver.quit()


# ------------------------------------------------------------- a physical test beside the seats
def _responses(cmp_dir: Path, label: str, key: str = "mid"):
    import xarray as xr

    with xr.open_dataset(cmp_dir / "seats" / label / key / "responses.nc", engine="h5netcdf") as ds:
        return ds.load()


#: another lab's coding of the same quantities: test object 1, position 1, fine location 3
#: B3 (BioRID II), filter classes A/B/C, and its own units
_LAB = {  # bmh channel: (code, unit, factor from bmh's unit to the lab's)
    "head_rel_t1_rot_deg": ("11HEAD00DIB3ANYC", "deg", 1.0),
    "t1_accel_x_m_s2": ("11THSP0100B3ACXC", "g", 1.0 / 9.80665),
    "upper_neck_fx_n": ("11NECKUP00B3FOXA", "kN", 1e-3),
    "upper_neck_fz_n": ("11NECKUP00B3FOZA", "kN", 1e-3),
    "upper_neck_my_nm": ("11NECKUP00B3MOYB", "Nm", 1.0),
    "lower_neck_fx_n": ("11NECKLO00B3FOXA", "kN", 1e-3),
    "lower_neck_my_nm": ("11NECKLO00B3MOYB", "Nm", 1.0),
    "sled_accel_x_m_s2": ("10SLED000000ACXD", "g", 1.0 / 9.80665),  # not compared: listed as not used
}


def _lab_folder(root: Path, ds, *, units: dict[str, str] | None = None) -> Path:
    """A hand-written ISO-MME folder as a seat lab's might be: 20 kHz, 20 ms of pre-trigger
    zeros, header items in another order, its own channel codes and units."""
    import numpy as np

    tn = "LAB-0042"
    folder = root / tn
    (folder / "Channel").mkdir(parents=True)
    (folder / f"{tn}.mme").write_text("Data format      :ISO-MME\nVersion          :1.6\n"
                                      f"Test number      :{tn}\nLaboratory name  :a seat lab\n", encoding="latin-1")
    t_sim = ds["time_s"].values
    dt = 5e-5
    t = -0.02 + dt * np.arange(int(round((t_sim[-1] + 0.02) / dt)) + 1)
    chn = ["Instrumentation standard :SAEJ211\n", f"Number of channels       :{len(_LAB)}\n"]
    for k, (name, (code, unit, f)) in enumerate(_LAB.items(), start=1):
        x = np.interp(t, t_sim, ds[name].values, left=0.0) * f  # zeros before the trigger
        unit = (units or {}).get(name, unit)
        chn.append(f"Name of channel {k:03d}      :{code}\n")
        head = (f"Channel code             :{code}\nUnit                     :{unit}\n"
                f"Time of first sample     :{float(t[0])!r}\nSampling interval        :{dt!r}\n"
                f"Number of samples        :{t.size}\nName of the channel      :{name} (lab)\n")
        (folder / "Channel" / f"{tn}.{k:03d}").write_text(head + "\n".join(f"{v:.9g}" for v in x) + "\n")
    (folder / "Channel" / f"{tn}.chn").write_text("".join(chn))
    return folder


def test_a_seat_rated_against_its_own_export_scores_one(cmp_dir, tmp_path):
    """bmh's own ISO-MME export of one seat's Rear-Mid run as the test: that seat's rating is
    1 on every channel (identical signals), the other seat's below it."""
    from bmh.io.isomme import write_isomme

    test = write_isomme(_responses(cmp_dir, SEATS[0]), tmp_path / "own_test")
    assert main(["compare", *SEATS, "--out", str(tmp_path / "c"), "--test", str(test), "--test-pulse", "mid"]) == 0
    doc = _doc(tmp_path / "c")
    t = doc["test"]
    assert t["pulse"] == "mid" and "S0SLED000000ACX0" in t["not_used"]
    own, other = t["ratings"][SEATS[0]], t["ratings"][SEATS[1]]
    assert len(own) == 8  # every compared channel of bmh's export
    for ch, r in own.items():
        assert r["overall"] == pytest.approx(1.0, abs=1e-9), ch
        assert other[ch]["overall"] < 0.95, ch
    page = _page((tmp_path / "c" / "report.html").read_text())
    assert set(page.rows["rating-table"]) == set(own)


def test_another_labs_folder_is_mapped_by_its_codes_and_units(cmp_dir, tmp_path):
    """A test folder in another lab's coding (BioRID fine location, filter classes, g / kN /
    deg, 20 kHz, pre-trigger) of the all-belts-to-seat seat's Rear-Mid run: mapped back to
    bmh's channels and units, it rates that seat close to 1 and above the other seat."""
    folder = _lab_folder(tmp_path, _responses(cmp_dir, SEATS[1]))
    res = compare(list(SEATS), pulse="euroncap-mid", out=tmp_path / "c", test=folder)
    t = res.doc["test"]
    assert t["test_number"] == "LAB-0042" and t["not_used"] == ["10SLED000000ACXD"]
    assert {n: c["code"] for n, c in t["channels"].items()} == {n: v[0] for n, v in _LAB.items() if n in t["channels"]}
    match, other = t["ratings"][SEATS[1]], t["ratings"][SEATS[0]]
    assert len(match) == 7
    for ch in match:
        # the same signal, resampled and filtered at another rate: nearly, not exactly, 1
        assert match[ch]["overall"] > 0.95, (ch, match[ch])
        assert match[ch]["overall"] > other[ch]["overall"], ch


@pytest.mark.parametrize(("units", "needle"), [
    ({"upper_neck_fx_n": "g"}, "unit 'g' is not a unit of its dimension 'FO'"),
    ({"t1_accel_x_m_s2": "furlong/s2"}, "unit 'furlong/s2' is unknown"),
])
def test_a_test_channel_in_a_wrong_unit_is_refused_before_the_runs(cmp_dir, tmp_path, units, needle):
    folder = _lab_folder(tmp_path, _responses(cmp_dir, SEATS[1]), units=units)
    with pytest.raises(BmhError, match=needle):
        compare(list(SEATS), pulse="euroncap-mid", out=tmp_path / "c", test=folder)
    assert not (tmp_path / "c").exists()


def test_the_test_pulse_must_be_one_of_the_protocol(cmp_dir, tmp_path):
    folder = _lab_folder(tmp_path, _responses(cmp_dir, SEATS[1]))
    with pytest.raises(BmhError, match="test pulse None; expected the pulse the test belongs to, one of mid, high"):
        compare(list(SEATS), out=tmp_path / "c", test=folder)
    with pytest.raises(BmhError, match="test_pulse without a test folder"):
        compare(list(SEATS), out=tmp_path / "c", test_pulse="mid")
