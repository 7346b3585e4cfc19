"""bmh workbench (issue 24): the server's API and the page in a real headless Chromium.

One warm case (generic_seat) and one server for the module; the browser drives the page as a
user does (slider input events, a file dropped on the file field, the pin button).
``BMH_WORKBENCH_SCREENSHOTS=docs/images`` writes the screenshots docs/workbench.md shows.
"""

from __future__ import annotations

import json
import os
import pathlib
import time
import urllib.error
import urllib.request
from typing import Any

import pytest

from bmh.errors import InputError
from bmh.workbench.server import MAX_UPLOAD_BYTES, Running, Workbench, is_loopback, serve
from test_viz import _chromium_driver

BACKSET = "head_restraint.backset"


def _post(url: str, body: Any, headers: dict[str, str] | None = None, raw: bytes | None = None) -> tuple[int, Any]:
    data = raw if raw is not None else json.dumps(body).encode()
    h = {"Content-Type": "application/json", **(headers or {})}
    req = urllib.request.Request(url, data=data, headers=h, method="POST")
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as exc:
        return exc.code, json.loads(exc.read() or b"null")


def _get(url: str, headers: dict[str, str] | None = None) -> int:
    req = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=60) as r:
            return int(r.status)
    except urllib.error.HTTPError as exc:
        return int(exc.code)


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> Workbench:
    b = Workbench("bmh50m", "generic_seat", out_dir=tmp_path_factory.mktemp("wb_out"))
    b.run({}, "env")  # compiled and warm before the page asks
    return b


@pytest.fixture(scope="module")
def server(bench: Workbench):
    srv = Running(bench)
    yield srv
    srv.stop()


@pytest.fixture(scope="module")
def page(server: Running, tmp_path_factory: pytest.TempPathFactory):
    driver = _chromium_driver(tmp_path_factory.mktemp("chromium"))
    driver.get(server.url)
    _wait(driver, lambda: driver.execute_script("return window.bmhWorkbench.drawn") >= 1)
    yield driver
    driver.quit()


def _wait(driver: Any, cond: Any, timeout: float = 60.0) -> None:
    t_end = time.monotonic() + timeout
    while not cond():
        if time.monotonic() > t_end:
            raise AssertionError("the page did not get there within the time: "
                                 + driver.find_element("id", "status").text)
        time.sleep(0.02)


def _move(driver: Any, slider: str, value: float) -> None:
    """Move a slider and wait until the page drew the answer to it."""
    driver.execute_script("window.bmhWorkbench.setSlider(arguments[0], arguments[1])", slider, value)
    time.sleep(0.05)  # past the debounce: lastSeq is the request of this move
    _wait(driver, lambda: driver.execute_script(
        "const w = window.bmhWorkbench; return w.drawnSeq === w.lastSeq && !document.getElementById('error').textContent"))


def _cell(driver: Any, name: str, col: str = "live") -> str:
    return str(driver.execute_script(
        "const r = document.querySelector('#criteria tr[data-name=\"' + arguments[0] + '\"]');"
        "return r ? r.querySelector('td.' + arguments[1]).textContent : null", name, col))


def _severe(driver: Any) -> list[dict]:
    return [e for e in driver.get_log("browser") if e.get("level") == "SEVERE"]


# ---------------------------------------------------------------- the page in Chromium
def test_page_loads_without_console_errors(page: Any) -> None:
    assert _severe(page) == []
    assert page.find_element("id", "case").text == "bmh50m in generic_seat"
    # the start values of the sliders are the environment file's (generic_seat.toml: 50 mm, -40 mm)
    assert page.find_element("id", "backset").get_attribute("value") == "50"
    assert page.find_element("id", "hr_height").get_attribute("value") == "-40"
    assert _cell(page, "NIC") not in ("", "-", "None")
    # generic_seat has no rigid seat-back plane: that slider is not shown (nor sent)
    assert not page.find_element("id", "back_plane").is_displayed()
    assert page.find_element("id", "backset").is_displayed()
    n_charts = page.execute_script("return document.querySelectorAll('#charts .chart canvas').length")
    assert n_charts >= 8


def test_backset_slider_changes_nic(page: Any, bench: Workbench) -> None:
    head_x = "const a = window.bmhWorkbench.live.animation; return a.x[a.x.length - 1]"
    _move(page, "backset", 20)
    nic_near = float(_cell(page, "NIC"))
    x_near = page.execute_script(head_x)
    _move(page, "backset", 100)
    nic_far = float(_cell(page, "NIC"))
    # the outline animation moved too: the nodes of the last frame are elsewhere
    assert page.execute_script(head_x) != x_near
    # a larger gap to the head restraint: the head lags the torso longer before it is
    # caught, so the relative head-T1 motion and NIC grow (the reason protocols rate backset)
    assert nic_far > nic_near
    # the page shows what the API gives for this variant (3 significant digits)
    api = bench.run({**_page_overrides(page), BACKSET: 100.0}, "env", seq=0, client="test-api")
    nic_api = next(r["value"] for r in api["criteria"] if r["name"] == "NIC")
    assert nic_far == pytest.approx(nic_api, rel=5e-3)
    assert _severe(page) == []


def _page_overrides(driver: Any) -> dict[str, float]:
    return {k: float(v) for k, v in driver.execute_script(
        "const o = {}; for (const s of document.querySelectorAll('input[type=range]:not(:disabled)')) o[s.dataset.path] = s.value;"
        "return o;").items()}


def test_bad_csv_shows_its_error_and_keeps_the_last_result(page: Any, tmp_path: pathlib.Path) -> None:
    _move(page, "backset", 60)
    before = _cell(page, "NIC")
    bad = tmp_path / "bad_pulse.csv"
    bad.write_text("time_s,speed\n0,1\n0.1,2\n", encoding="utf-8")
    page.find_element("id", "csv").send_keys(str(bad))
    _wait(page, lambda: page.find_element("id", "error").text != "")
    err = page.find_element("id", "error").text
    # the message of bmh's pulse reader (as `bmh run --pulse bad_pulse.csv` prints it)
    with pytest.raises(InputError) as exc:
        from bmh.env.pulse import read_pulse_csv

        read_pulse_csv(bad)
    assert err == str(exc.value).replace(str(bad), "bad_pulse.csv")
    assert "no acceleration column" in err
    assert _cell(page, "NIC") == before  # the last good result stays on screen
    # the browser logs the refused upload (HTTP 422) itself; nothing else went wrong
    assert all(e["source"] == "network" and "api/pulse" in e["message"] and "422" in e["message"]
               for e in _severe(page))
    page.execute_script("document.getElementById('error').textContent = ''")


def test_good_csv_becomes_the_pulse(page: Any, tmp_path: pathlib.Path) -> None:
    good = tmp_path / "tri.csv"
    # a 10 g triangle over 100 ms: delta-V = 0.5 * 100 ms * 10 g = 4.903 m/s = 17.65 km/h
    rows = ["time_s,accel_x_g"] + [f"{i * 1e-3:.4f},{10.0 * (1 - abs(i - 50) / 50):.6f}" for i in range(101)]
    good.write_text("\n".join(rows) + "\n", encoding="utf-8")
    page.find_element("id", "csv").send_keys(str(good))
    _wait(page, lambda: page.find_element("id", "pulse").get_attribute("value").startswith("upload:"))
    label = page.execute_script("const s = document.getElementById('pulse'); return s.options[s.selectedIndex].text")
    assert label == "tri.csv (17.7 km/h)"
    _wait(page, lambda: page.execute_script("const w = window.bmhWorkbench; return w.drawnSeq === w.lastSeq"))
    assert page.find_element("id", "error").text == ""
    page.execute_script("const s = document.getElementById('pulse'); s.value = 'env'; s.dispatchEvent(new Event('change'))")
    time.sleep(0.05)
    _wait(page, lambda: page.execute_script("const w = window.bmhWorkbench; return w.drawnSeq === w.lastSeq"))


def test_pulse_choice_reruns_with_that_pulse_and_its_limits(page: Any) -> None:
    def choose(value: str) -> None:
        page.execute_script("const s = document.getElementById('pulse'); s.value = arguments[0];"
                            "s.dispatchEvent(new Event('change'))", value)
        time.sleep(0.05)
        _wait(page, lambda: page.execute_script("const w = window.bmhWorkbench; return w.drawnSeq === w.lastSeq"))

    choose("euroncap-high")
    assert page.find_element("id", "limits_of").text == "Limits: Euro NCAP rear impact (whiplash) 2026, Rear-High"
    assert page.find_element("id", "protocol").text.startswith("Points: ")
    # the Rear-High pulse (24 km/h, data/pulses/euroncap_high.toml) pushes T1 harder than the
    # seat's own 16 km/h pulse (generic_seat.toml)
    t1_high = float(_cell(page, "t1_accel_x"))
    # the Rear-High row of T1 acceleration: capping 17.80 g (data/protocols/euroncap_whiplash_2026.toml)
    assert _cell(page, "t1_accel_x", "limits") == "capping 17.8 g"
    choose("env")
    # the environment's own pulse belongs to no protocol: coloured by Rear-Mid, and said so
    assert page.find_element("id", "limits_of").text == ("Limits: Euro NCAP rear impact (whiplash) 2026, Rear-Mid "
                                                         "(a guide: the pulse is not this protocol's own)")
    assert float(_cell(page, "t1_accel_x")) < t1_high
    assert _cell(page, "t1_accel_x", "limits") == "capping 15.55 g"  # the Rear-Mid row
    assert _severe(page) == []


def _choose_pulse(page: Any, value: str) -> None:
    page.execute_script("const s = document.getElementById('pulse'); s.value = arguments[0];"
                        "s.dispatchEvent(new Event('change'))", value)
    time.sleep(0.05)
    _wait(page, lambda: page.execute_script("const w = window.bmhWorkbench; return w.drawnSeq === w.lastSeq"))


def _rows(page: Any) -> dict[str, dict[str, str]]:
    """The criteria table: name -> the live cell's text and class, and the limits cell."""
    return page.execute_script(
        "const o = {}; for (const tr of document.querySelectorAll('#criteria tbody tr')) {"
        "  const l = tr.querySelector('td.live'); o[tr.dataset.name] = {value: l.textContent, cls: l.className,"
        "  limits: tr.querySelector('td.limits').textContent}; } return o;")


def test_iiwpg_and_fmvss_pulses_show_their_protocols_limits(page: Any) -> None:
    _choose_pulse(page, "iiwpg-16")
    label = page.find_element("id", "limits_of").text
    # bmh's IIWPG thresholds are unverified recollections (bmh.protocols.scoring): the page says
    # so and colours nothing (no verdict), as `bmh protocol iihs-iiwpg` does
    assert label.startswith("Limits: IIHS / IIWPG rear dynamic test (16 km/h) -- UNVERIFIED")
    rows = _rows(page)
    # the IIWPG criteria (bmh.protocols.measures.iiwpg_measures), not the Euro NCAP table
    assert set(rows) == {"t1_accel_x", "t_hrc_start", "upper_neck_fx_pos", "upper_neck_fz", "NIC", "Nkm"}
    assert all(r["cls"] == "live" for r in rows.values())  # no colour
    assert rows["t1_accel_x"]["limits"] == "9.5 g (unverified)"
    assert rows["upper_neck_fz"]["limits"] == "475 / 1130 N (unverified)"
    assert page.find_element("id", "protocol").text.startswith("No points and no verdict (iihs-iiwpg)")

    _choose_pulse(page, "fmvss202a")
    assert page.find_element("id", "limits_of").text.startswith("Limits: FMVSS 202a dynamic option (17.3 km/h)")
    rows = _rows(page)
    assert set(rows) == {"head_torso_rotation", "HIC15"}
    # 49 CFR 571.202a S4.3.1: rotation <= 12 deg, HIC15 <= 500; green within, red beyond
    for name, limit in (("head_torso_rotation", 12.0), ("HIC15", 500.0)):
        assert rows[name]["limits"] == f"<= {limit:g}" + (" deg" if name == "head_torso_rotation" else "")
        expected = "c-green" if float(rows[name]["value"]) <= limit else "c-red"
        assert rows[name]["cls"] == "live " + expected
    assert "HIC15 within the limit" in page.find_element("id", "protocol").text or \
        "HIC15 exceeds the limit" in page.find_element("id", "protocol").text
    _choose_pulse(page, "env")
    assert _severe(page) == []


def test_pin_stays_beside_the_live_variant(page: Any) -> None:
    _move(page, "backset", 30)
    pinned_nic = _cell(page, "NIC")
    page.find_element("id", "pin").click()
    _wait(page, lambda: _cell(page, "NIC", "pinned") == pinned_nic)
    _move(page, "backset", 90)
    live = _cell(page, "NIC")
    assert _cell(page, "NIC", "pinned") == pinned_nic  # still the pinned variant's
    assert live != pinned_nic
    # the pinned curve is drawn as the second series of each chart
    assert page.execute_script("return document.getElementById('message').textContent").startswith("pinned #")
    shots = os.environ.get("BMH_WORKBENCH_SCREENSHOTS")
    if shots:
        pathlib.Path(shots).mkdir(parents=True, exist_ok=True)
        page.set_window_size(1400, 1000)
        page.save_screenshot(str(pathlib.Path(shots) / "workbench_pinned.png"))
    assert _severe(page) == []


# ---------------------------------------------------------------- the API and its guards
def test_api_refuses_unknown_fields(server: Running) -> None:
    code, body = _post(server.url + "api/run", {"overrides": {}, "seq": 1, "debug": True})
    assert code == 422
    assert any(d["loc"][-1] == "debug" and d["type"] == "extra_forbidden" for d in body["detail"])


def test_api_takes_finite_numbers_only(server: Running) -> None:
    for bad in ("50", True, None):
        code, body = _post(server.url + "api/run", {"overrides": {BACKSET: bad}, "client": "t-num"})
        assert code == 422, bad
        assert body["detail"][0]["loc"][-2:] == ["overrides", BACKSET]
    # Python's JSON reader takes NaN and Infinity literals: refused as not finite
    code, body = _post(server.url + "api/run", None, raw=b'{"overrides": {"head_restraint.backset": NaN}}')
    assert code == 422
    assert body["detail"][0]["type"] == "finite_number"


def test_api_bad_value_gets_the_cli_message(server: Running) -> None:
    code, body = _post(server.url + "api/run", {"overrides": {BACKSET: 5000.0}, "seq": 1, "client": "t-bad"})
    assert code == 422
    from bmh.run import simulate

    with pytest.raises(InputError) as exc:  # the same case pipeline `bmh run --set` goes through
        simulate("bmh50m", "generic_seat", overrides={BACKSET: 5000.0})
    assert body["error"] == str(exc.value)
    assert "backset" in body["error"]


def test_api_unknown_path_is_named(server: Running) -> None:
    code, body = _post(server.url + "api/run", {"overrides": {"head_restraint.bakset": 40.0}, "client": "t-path"})
    assert code == 422
    assert "head_restraint.bakset" in body["error"]


def test_upload_is_size_limited(server: Running, bench: Workbench) -> None:
    import http.client
    from urllib.parse import urlsplit

    # refused from its Content-Length, before the body is read
    u = urlsplit(server.url)
    conn = http.client.HTTPConnection(u.hostname, u.port, timeout=60)
    try:
        conn.request("POST", "/api/pulse?name=big.csv", body=b"time_s,accel_x_g\n",
                     headers={"Content-Type": "text/csv", "Content-Length": str(MAX_UPLOAD_BYTES + 1)})
        r = conn.getresponse()
        assert r.status == 422
        assert json.loads(r.read())["error"] == (f"pulse file 'big.csv': {MAX_UPLOAD_BYTES + 1} bytes, expected at "
                                                 f"most {MAX_UPLOAD_BYTES}")
    finally:
        conn.close()
    # and by the bytes themselves
    raw = b"time_s,accel_x_g\n" + b"0.0,0.0\n" * (MAX_UPLOAD_BYTES // 8 + 1)
    with pytest.raises(InputError, match=f"expected at most {MAX_UPLOAD_BYTES}"):
        bench.add_upload(raw, "big.csv")


def test_superseded_request_is_not_run(bench: Workbench) -> None:
    bench.note_seq("t-seq", 7)
    out = bench.run({BACKSET: 40.0}, "env", seq=3, client="t-seq")
    assert out == {"seq": 3, "superseded": True, "stopped_after": None}
    out = bench.run({BACKSET: 40.0}, "env", seq=8, client="t-seq")
    assert out["superseded"] is False
    assert out["criteria"]
    # another tab (client) has its own sequence: its seq 1 is not stale
    assert bench.run({BACKSET: 40.0}, "env", seq=1, client="t-other-tab")["superseded"] is False


@pytest.mark.parametrize("phase", ["equilibrium", "integration", "responses", "scoring"])
def test_a_running_request_stops_at_the_phase_after_a_newer_one(bench: Workbench, phase: str) -> None:
    client = f"t-stop-{phase}"
    seen: list[str] = []

    def hook(c: str, seq: int, at: str) -> None:
        if c == client:
            seen.append(at)
            if at == phase:
                bench.note_seq(client, seq + 1)  # what a newer request does first, before it waits

    bench.phase_hook = hook
    try:
        out = bench.run({BACKSET: 42.0}, "env", seq=1, client=client)
    finally:
        bench.phase_hook = None
    assert out == {"seq": 1, "superseded": True, "stopped_after": phase}
    order = ["equilibrium", "integration", "responses", "scoring"]
    assert seen == order[:order.index(phase) + 1]  # it went no further


def test_a_newer_request_from_another_thread_stops_the_running_one(bench: Workbench) -> None:
    import threading

    client = "t-stop-thread"
    seen: list[tuple[int, str]] = []
    second: dict[str, Any] = {}

    def hook(c: str, seq: int, at: str) -> None:
        if c != client:
            return
        seen.append((seq, at))
        if seq == 1 and at == "integration":
            # the page's next request arrives while this one runs: the server notes it, then it
            # waits for the simulation lock this run holds
            t = threading.Thread(target=lambda: second.update(bench.run({BACKSET: 44.0}, "env", seq=2, client=client)))
            second["thread"] = t
            t.start()
            t_end = time.monotonic() + 60.0
            while not bench.superseded(client, 1):  # until the newer request has been noted
                if time.monotonic() > t_end:
                    raise AssertionError("the second request was not noted within 60 s")
                time.sleep(0.001)

    bench.phase_hook = hook
    try:
        first = bench.run({BACKSET: 43.0}, "env", seq=1, client=client)
        second.pop("thread").join(timeout=120.0)
    finally:
        bench.phase_hook = None
    assert first == {"seq": 1, "superseded": True, "stopped_after": "integration"}
    assert second["superseded"] is False and second["seq"] == 2 and second["criteria"]
    assert [at for s, at in seen if s == 1] == ["equilibrium", "integration"]
    assert [at for s, at in seen if s == 2] == ["equilibrium", "integration", "responses", "scoring"]
    # the newer request ran its own variant (the backset of its own overrides)
    assert second["seating"]["backset_mm"] == pytest.approx(44.0, abs=1e-9)


def test_a_seat_without_the_slider_parameters_runs() -> None:
    # the JARI rigid seat has no head restraint, no recliner and no foams: of the page's sliders
    # only its seat-back plane's angle (jari_rigid_seat.toml: 20.2533 deg) is shown (the page
    # sends only the parameters the environment has) and the case still runs
    b = Workbench("bmh50m", "jari")
    assert b.slider_values() == {"seat.planes.seat_back.normal_angle": 20.2533}
    out = b.run({}, "env")
    assert out["superseded"] is False and out["criteria"]
    assert out["seating"]["backset_mm"] is None and out["seating"]["head_restraint"] is False
    # a reclined plane re-seats the occupant: its torso reclines with it
    out2 = b.run({"seat.planes.seat_back.normal_angle": 26.0}, "env")
    assert out2["seating"]["back_angle_deg"] == pytest.approx(26.0, abs=1e-9)
    assert out2["seating"]["torso_angle_deg"] > out["seating"]["torso_angle_deg"] + 2.0


def test_token_is_required_when_set(bench: Workbench) -> None:
    srv = Running(bench, token="s3cret-token")
    try:
        assert _get(srv.url + "api/info") == 401
        assert _get(srv.url + "api/info", {"X-Bmh-Token": "wrong"}) == 401
        assert _get(srv.url + "api/info", {"X-Bmh-Token": "s3cret-token"}) == 200
        assert _get(srv.url + "?token=s3cret-token") == 200
        code, _ = _post(srv.url + "api/run", {"overrides": {}})
        assert code == 401
    finally:
        srv.stop()


def test_behind_a_tls_reverse_proxy_the_token_is_still_required(bench: Workbench) -> None:
    # docs/workbench.md "Serving on a network": the proxy (nginx with `proxy_set_header Host $host`,
    # Caddy by default) passes the public name as Host; the page's requests carry it as Origin
    srv = Running(bench, token="proxy-token")
    public = {"Host": "wb.example.org", "Origin": "https://wb.example.org"}
    try:
        assert _get(srv.url + "api/info", public) == 401  # no token: refused
        assert _get(srv.url + "api/info", {**public, "X-Bmh-Token": "proxy-token"}) == 200
        code, body = _post(srv.url + "api/run", {"overrides": {}, "client": "t-proxy"},
                           {**public, "X-Bmh-Token": "proxy-token"})
        assert code == 200 and body["criteria"]
        # a proxy that does not pass the Host: the page's own POSTs look foreign and are refused
        assert _get(srv.url + "api/info", {"Origin": "https://wb.example.org", "X-Bmh-Token": "proxy-token"}) == 403
    finally:
        srv.stop()


def test_foreign_origin_and_host_are_refused(server: Running) -> None:
    port = server.url.rsplit(":", 1)[1].strip("/")
    assert _get(server.url + "api/info", {"Origin": "http://evil.example"}) == 403
    assert _get(server.url + "api/info", {"Origin": f"http://127.0.0.1:{port}"}) == 200
    assert _get(server.url + "api/info", {"Host": f"evil.example:{port}"}) == 403
    assert _get(server.url + "api/info", {"Host": f"localhost:{port}"}) == 200


def test_network_host_needs_a_token(bench: Workbench) -> None:
    assert is_loopback("127.0.0.1") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.20") and not is_loopback("example.org")
    with pytest.raises(InputError, match=r"--host 0\.0\.0\.0: not a loopback address, expected --token"):
        serve(bench, host="0.0.0.0", port=0, token=None)


def test_cli_network_host_without_token_is_refused(capsys: pytest.CaptureFixture[str]) -> None:
    from bmh.cli.main import main

    assert main(["workbench", "--host", "0.0.0.0", "--no-browser"]) == 1
    assert "bmh: error: --host 0.0.0.0: not a loopback address, expected --token TOKEN" in capsys.readouterr().err


def test_save_writes_into_out_only(bench: Workbench) -> None:
    from bmh.model.load import load_environment

    assert bench.out_dir is not None
    before = set(bench.out_dir.iterdir())
    out = bench.save({BACKSET: 70.0}, "env", "v70")
    run_dir = pathlib.Path(out["run_dir"])
    assert run_dir.parent == bench.out_dir / "v70"
    assert (run_dir / "summary.json").is_file() and (run_dir / "viewer.html").is_file()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["run"]["overrides"] == {BACKSET: 70.0}
    env = load_environment(out["environment_file"])
    assert next(p.value for p in env.parameters if p.path == BACKSET) == 70.0
    assert set(bench.out_dir.iterdir()) - before == {bench.out_dir / "v70"}
    with pytest.raises(InputError, match="save name"):
        bench.save({}, "env", "../escape")
    # saving the same name again replaces the workbench's own file
    bench.save({BACKSET: 60.0}, "env", "v70")
    assert next(p.value for p in load_environment(out["environment_file"]).parameters if p.path == BACKSET) == 60.0
    # a file the workbench did not write is never replaced, and nothing is written then
    mine = bench.out_dir / "theirs"
    mine.mkdir()
    (mine / "environment.toml").write_text("# my own seat\n")
    with pytest.raises(InputError, match="not written by bmh workbench"):
        bench.save({BACKSET: 60.0}, "env", "theirs")
    assert (mine / "environment.toml").read_text() == "# my own seat\n" and sorted(mine.iterdir()) == [
        mine / "environment.toml"]


# ---------------------------------------------------------------- the inputs of the seating and the occupant
BACK_ANGLE = "seat.surfaces.seat_back_face.normal_angle"


def _torso_deg(driver: Any) -> float:
    return float(driver.execute_script("return window.bmhWorkbench.live.seat.torso_angle_deg"))


def test_seat_back_angle_slider_reseats_the_occupant(page: Any) -> None:
    # generic_seat.toml: the back at 25 deg; the page starts there
    assert page.find_element("id", "back_angle").get_attribute("value") == "25"
    _move(page, "back_angle", 20)
    torso_upright, nic_upright = _torso_deg(page), float(_cell(page, "NIC"))
    assert "torso angle" in page.find_element("id", "seating").text
    _move(page, "back_angle", 32)
    torso_reclined, nic_reclined = _torso_deg(page), float(_cell(page, "NIC"))
    # the seating procedure re-seats the occupant against the moved back (docs/model.md
    # "Seating"): a back reclined by 12 deg reclines the torso (by the same sign, not
    # necessarily the same amount: the occupant's posture settles on the foams)
    assert torso_reclined > torso_upright + 3.0
    assert nic_reclined != nic_upright
    assert f"{torso_reclined:.1f}" in page.find_element("id", "seating").text
    _move(page, "back_angle", 25)
    assert _severe(page) == []


def _seating_cell(driver: Any, name: str, col: str = "live") -> str:
    return str(driver.execute_script(
        "const r = document.querySelector('#seating tr[data-name=\"' + arguments[0] + '\"]');"
        "return r ? r.querySelector('td.' + arguments[1]).textContent : null", name, col))


def test_geometry_sliders_update_the_seating_measures(page: Any, bench: Workbench) -> None:
    # generic_seat.toml: backset 50 mm, head-restraint height -40 mm (top 40 mm below the head's)
    _move(page, "backset", 50)
    _move(page, "hr_height", -40)
    assert _seating_cell(page, "backset_mm") == "50.0"
    assert _seating_cell(page, "head_restraint_height_mm") == "-40.0"
    h_point = (_seating_cell(page, "h_point_x_mm"), _seating_cell(page, "h_point_z_mm"))
    eff_low = float(_seating_cell(page, "effective_height_mm"))
    _move(page, "backset", 70)
    _move(page, "hr_height", -10)
    # the summary's backset and height are the placed head restraint's, at t = 0: the values set
    assert _seating_cell(page, "backset_mm") == "70.0"
    assert _seating_cell(page, "head_restraint_height_mm") == "-10.0"
    # a head restraint raised by 30 mm reaches higher along the torso line; the occupant sits
    # where it sat (the head restraint does not touch it at t = 0)
    assert float(_seating_cell(page, "effective_height_mm")) > eff_low
    assert (_seating_cell(page, "h_point_x_mm"), _seating_cell(page, "h_point_z_mm")) == h_point
    # the API answer carries the same measures
    api = bench.run({**_page_overrides(page)}, "env", seq=0, client="t-seating-api")["seating"]
    assert api["backset_mm"] == pytest.approx(70.0, abs=1e-9)
    assert api["head_restraint_height_mm"] == pytest.approx(-10.0, abs=1e-9)
    assert f"{api['torso_angle_deg']:.1f}" == _seating_cell(page, "torso_angle_deg")
    _move(page, "backset", 50)
    _move(page, "hr_height", -40)
    assert _severe(page) == []


def _geometry_points(driver: Any) -> float | None:
    return driver.execute_script(
        "const g = window.bmhWorkbench.live.protocol.geometry; return g && g.assessed ? g.points : null")


def test_geometry_points_follow_the_head_restraint_sliders(page: Any) -> None:
    # Euro NCAP 2026 static front-seat geometry (data/protocols/euroncap_whiplash_2026.toml,
    # static_front): backset full marks up to 45 mm and none beyond; effective height full
    # marks from 825 mm, none below 790 mm; the lowest of the scores, 0.5 points a seat, both
    # front seats taken identical: 1.0 or 0.0 in these two variants
    _move(page, "backset", 30)
    _move(page, "hr_height", 20)
    assert float(_seating_cell(page, "effective_height_mm")) >= 825.0
    assert _geometry_points(page) == 1.0
    assert "static front-seat geometry: 1.00 of 1.00" in page.find_element("id", "protocol").text
    _move(page, "backset", 60)
    assert _geometry_points(page) == 0.0
    _move(page, "backset", 50)
    _move(page, "hr_height", -40)
    assert _severe(page) == []


def test_back_foam_and_cushion_sliders_are_shown_for_generic_seat(page: Any) -> None:
    assert page.find_element("id", "cushion_angle").get_attribute("value") == "97"
    assert page.find_element("id", "back_foam_k").get_attribute("value") == "300000"
    _move(page, "back_foam_k", 900000)
    _move(page, "back_foam_k", 300000)


def test_occupant_switch_reruns_with_that_occupant(page: Any) -> None:
    def choose(value: str) -> None:
        page.execute_script("const s = document.getElementById('model'); s.value = arguments[0];"
                            "s.dispatchEvent(new Event('change'))", value)
        time.sleep(0.05)
        _wait(page, lambda: page.execute_script("const w = window.bmhWorkbench; return w.drawnSeq === w.lastSeq"),
              timeout=240.0)

    options = page.execute_script("return Array.from(document.querySelectorAll('#model option')).map(o => o.value)")
    assert options == ["bmh50m", "bmh05f", "bmh50f", "bmh95m", "bmh50m_active"]
    choose("bmh05f")
    assert page.execute_script("return window.bmhWorkbench.live.model") == "bmh05f"
    assert page.find_element("id", "seating").text.startswith("bmh05f")
    choose("bmh50m")
    assert page.execute_script("return window.bmhWorkbench.live.model") == "bmh50m"
    assert _severe(page) == []


def test_api_unknown_occupant_is_named(server: Running) -> None:
    code, body = _post(server.url + "api/run", {"model": "bmh99x"})
    assert code == 422
    assert "bmh99x" in body["error"] and "bmh05f" in body["error"]


def test_api_negative_back_foam_stiffness_gets_the_bmh_message(server: Running) -> None:
    code, body = _post(server.url + "api/run", {"overrides": {"seat.foams.back_foam.loading_linear": -1.0}})
    assert code == 422
    assert "loading_linear" in body["error"] and "-1" in body["error"]
