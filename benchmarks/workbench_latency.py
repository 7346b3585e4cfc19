"""Latency of the live seat workbench (issue 24): slider change -> updated curves and criteria.

Usage::

    python benchmarks/workbench_latency.py [--smoke] [--n 40] [--env generic_seat] [--pulse euroncap-mid]
                                           [--slider backset]

Starts ``bmh workbench``'s server in this process (one warm case), opens the page in the system
headless Chromium (/usr/bin/chromium through /usr/bin/chromedriver) and moves a slider (the
backset; ``--slider back_plane`` for the JARI rigid seat, which has no head restraint)
``--n`` times, one move at a time (the next after the previous answer is on screen). A move's
time runs in the page from the slider's input event to the animation frame after the new
curves and criteria were drawn (so it includes the page's debounce, the request, the server's
run and the drawing). Prints ``slider_to_screen_median_ms=``, ``slider_to_screen_p95_ms=`` and
``server_median_ms=`` (the server's own time of a run: simulation, scoring and the answer),
plus the phases of the server's time. ``--smoke``: 5 moves (CI).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time

CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"

_MOVE = """
const [id, value, done] = arguments;
const w = window.bmhWorkbench, before = w.lastSeq;
function check() {
  if (w.lastSeq > before && w.drawnSeq === w.lastSeq) { w.onDrawn = null; done([w.drawnAt - t0, w.serverMs[w.serverMs.length - 1]]); }
  else if (document.getElementById('error').textContent) { w.onDrawn = null; done([null, document.getElementById('error').textContent]); }
}
w.onDrawn = check;  // woken by the page when it drew (no polling loop taking CPU from the server)
const t0 = w.setSlider(id, value);
"""


def _driver(tmp: str):
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for arg in ("--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--disable-component-update", "--disable-sync", "--no-first-run",
                f"--user-data-dir={tmp}", "--window-size=1400,1000"):
        opts.add_argument(arg)
    return webdriver.Chrome(service=Service(CHROMEDRIVER), options=opts)


def _pct(xs: list[float], q: float) -> float:
    s = sorted(xs)
    k = min(len(s) - 1, max(0, round(q * (len(s) - 1))))
    return s[k]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--smoke", action="store_true", help="5 moves (CI)")
    ap.add_argument("--n", type=int, default=40, help="slider moves (default 40)")
    ap.add_argument("--env", default="generic_seat")
    ap.add_argument("--pulse", default="euroncap-mid", help="pulse of the page's select (default euroncap-mid)")
    ap.add_argument("--slider", default="backset",
                    help="id of the page's slider to move (default backset; back_plane: the JARI seat-back plane)")
    args = ap.parse_args(argv)
    n = 5 if args.smoke else args.n

    from bmh.workbench.server import Running, Workbench

    t0 = time.perf_counter()
    bench = Workbench("bmh50m", args.env)
    bench.run({}, args.pulse)  # compiled and warm, as after `bmh workbench` started
    print(f"warm_up_s={time.perf_counter() - t0:.2f}")
    srv = Running(bench)
    with tempfile.TemporaryDirectory() as tmp:
        driver = _driver(tmp)
        try:
            driver.set_script_timeout(60)
            driver.get(srv.url)
            t_end = time.monotonic() + 60
            while not driver.execute_script("return window.bmhWorkbench && window.bmhWorkbench.drawn >= 1"):
                if time.monotonic() > t_end:
                    raise SystemExit("workbench_latency: the page drew nothing within 60 s")
                time.sleep(0.05)
            lo, hi, step = driver.execute_script(
                "const s = document.getElementById(arguments[0]);"
                "return s && !s.disabled ? [Number(s.min), Number(s.max), Number(s.step)] : [null, null, null]",
                args.slider)
            if lo is None:
                raise SystemExit(f"workbench_latency: {args.env} has no parameter for the slider {args.slider!r}")
            driver.execute_script("const s = document.getElementById('pulse'); s.value = arguments[0];"
                                  "s.dispatchEvent(new Event('change'))", args.pulse)
            time.sleep(0.5)
            screen, server = [], []
            steps = round((hi - lo) / step)
            for i in range(n + 1):
                # a new value each move, spread over the slider's range (backset: 20-99 mm)
                value = 20 + (i * 7) % 80 if args.slider == "backset" else lo + ((i * 7) % steps) * step
                dt, srv_ms = driver.execute_async_script(_MOVE, args.slider, value)
                if dt is None:
                    raise SystemExit(f"workbench_latency: the page showed an error: {srv_ms}")
                if i > 0:  # the first move after the pulse change is not counted (a new case warms up)
                    screen.append(float(dt))
                    server.append(float(srv_ms))
                time.sleep(0.1)
        finally:
            driver.quit()
            srv.stop()
    path = {"backset": "head_restraint.backset", "back_plane": "seat.planes.seat_back.normal_angle"}.get(args.slider)
    over = {path: (55.0 if args.slider == "backset" else lo + step * (steps // 3))} if path else {}
    last = bench.run(over, args.pulse, seq=10**9, client="bench")["timing_ms"]
    print(f"env={args.env} pulse={args.pulse} slider={args.slider} moves={n}")
    print("server_phases_ms=" + ",".join(f"{k}:{v:.1f}" for k, v in last.items() if k != "wait"))
    print(f"slider_to_screen_median_ms={statistics.median(screen):.1f}")
    print(f"slider_to_screen_p95_ms={_pct(screen, 0.95):.1f}")
    print(f"server_median_ms={statistics.median(server):.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
