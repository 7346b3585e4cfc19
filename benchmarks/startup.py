"""Benchmark: how fast bmh answers a person -- whole processes, as a user starts them.

    python benchmarks/startup.py [--repeat 5] [--smoke] [--no-compile]

Prints one ``key=value`` per line (seconds, median of ``--repeat`` processes):

- ``python_s=``: ``python -c pass`` (the floor every figure below stands on);
- ``help_s=``: ``bmh --help``;
- ``import_bmh_s=``: ``python -c "import bmh"``; ``import_bmh_run_s=``: ``import bmh.run``
  (NumPy, Numba, SciPy, xarray, the model loader: what any run pays first);
- ``run_jari_warm_s=``: ``bmh run jari --out TMP`` with plots, GIF and viewer, with a warm
  Numba cache; ``run_jari_warm_noplots_s=``: the same with ``--no-plots --no-animation``;
  ``run_jari_warm_cpu_s=`` and ``run_jari_warm_noplots_cpu_s=``: their CPU time (user +
  system of the process and the child drawing the plots when a core is free), which a busy
  machine inflates much less than the wall time;
- ``first_run_compile_s=``: one ``bmh run jari --no-plots --no-animation`` with an empty
  ``NUMBA_CACHE_DIR`` (what a fresh clone's first run compiles) minus the warm one;
  skipped with ``--no-compile``. ``first_run_compile_cpu_s=``: the same difference in CPU
  time (user + system of the process), which a busy machine inflates much less than the
  wall time.

``--smoke`` runs every process once (a check that the benchmark works, not a measurement).
No timing is asserted. The machine may be shared: the load average is printed first and
last; compare ratios rather than absolute numbers.
"""

from __future__ import annotations

import argparse
import os
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path


def _bmh() -> list[str]:
    """The ``bmh`` console script of this interpreter's environment (else ``python -m``)."""
    script = Path(sys.executable).with_name("bmh")
    if script.is_file():
        return [str(script)]
    found = shutil.which("bmh")
    return [found] if found else [sys.executable, "-m", "bmh.cli.main"]


def _children_cpu() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def _timed_cpu(cmd: list[str], env: dict[str, str] | None = None) -> tuple[float, float]:
    """(wall, CPU) seconds of one process running ``cmd``."""
    c0 = _children_cpu()
    t0 = time.perf_counter()
    p = subprocess.run(cmd, capture_output=True, text=True, env=env)
    dt = time.perf_counter() - t0
    if p.returncode != 0:
        raise SystemExit(f"failed ({p.returncode}): {' '.join(cmd)}\n{p.stderr.strip()[-2000:]}")
    return dt, _children_cpu() - c0


def _timed(cmd: list[str], env: dict[str, str] | None = None) -> float:
    return _timed_cpu(cmd, env)[0]


def _median(cmd_of: Callable[[int], list[str]], n: int) -> float:
    """Median time of ``n`` processes, the i-th running ``cmd_of(i)``."""
    return statistics.median(_timed(cmd_of(i)) for i in range(n))


def _load() -> str:
    try:
        return " ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "n/a"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeat", type=int, default=5, help="processes per figure (median)")
    ap.add_argument("--smoke", action="store_true", help="one process per figure (checks the benchmark runs)")
    ap.add_argument("--no-compile", action="store_true", help="skip first_run_compile_s (a full Numba compile)")
    args = ap.parse_args(argv)
    n = 1 if args.smoke else max(1, args.repeat)
    bmh = _bmh()
    py = sys.executable
    print(f"load_average_before={_load()}")
    print(f"bmh_command={' '.join(bmh)}")
    with tempfile.TemporaryDirectory(prefix="bmh-startup-") as tmp:
        d = Path(tmp)
        _timed([*bmh, "run", "jari", "--out", str(d / "warmup"), "--no-plots", "--no-animation"])  # fill the cache
        print(f"python_s={_median(lambda i: [py, '-c', 'pass'], n):.3f}")
        print(f"help_s={_median(lambda i: [*bmh, '--help'], n):.3f}")
        print(f"import_bmh_s={_median(lambda i: [py, '-c', 'import bmh'], n):.3f}")
        print(f"import_bmh_run_s={_median(lambda i: [py, '-c', 'import bmh.run'], n):.3f}")
        plotted = [_timed_cpu([*bmh, "run", "jari", "--out", str(d / f"p{i}")]) for i in range(n)]
        print(f"run_jari_warm_s={statistics.median(w for w, _ in plotted):.3f}")
        print(f"run_jari_warm_cpu_s={statistics.median(c for _, c in plotted):.3f}")
        noplots = [_timed_cpu([*bmh, "run", "jari", "--out", str(d / f"n{i}"), "--no-plots", "--no-animation"])
                   for i in range(n)]
        warm_np = statistics.median(w for w, _ in noplots)
        warm_np_cpu = statistics.median(c for _, c in noplots)
        print(f"run_jari_warm_noplots_s={warm_np:.3f}")
        print(f"run_jari_warm_noplots_cpu_s={warm_np_cpu:.3f}")
        if not args.no_compile:
            cache = d / "numba-cache"
            cache.mkdir()
            env = {**os.environ, "NUMBA_CACHE_DIR": str(cache)}
            cold, cold_cpu = _timed_cpu([*bmh, "run", "jari", "--out", str(d / "cold"), "--no-plots", "--no-animation"],
                                        env=env)
            print(f"first_run_s={cold:.3f}")
            print(f"first_run_compile_s={cold - warm_np:.3f}")
            print(f"first_run_compile_cpu_s={cold_cpu - warm_np_cpu:.3f}")
    print(f"load_average_after={_load()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
