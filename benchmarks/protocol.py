"""Benchmark: the whole Euro NCAP whiplash protocol (two pulses + scoring + report), warm,
on one core.

Run: ``python benchmarks/protocol.py [--env ENV] [--repeat 5]``. The process pins itself to
one CPU (``os.sched_setaffinity``) and sets one thread for the numeric libraries before
importing them. The first run (Numba cache load, matplotlib font cache) is not timed. Prints
the wall and CPU time of each repeat and its parts, the system load average (the machine is shared: a load
above the core count slows everything), and as its last line ``seconds=<median>``
(target: <= 3 s).
"""

from __future__ import annotations

import os

os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import statistics
import tempfile
import time
from pathlib import Path


def main() -> float:
    ap = argparse.ArgumentParser()
    ap.add_argument("--env", default="jari")
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--smoke", action="store_true", help="one repeat (checks the benchmark runs; CI)")
    args = ap.parse_args()
    if args.smoke:
        args.repeat = 1
    if hasattr(os, "sched_setaffinity"):
        cpu = min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
        print(f"pinned to CPU {cpu}")
    from bmh.protocols import run_protocol

    with tempfile.TemporaryDirectory(prefix="bmh-bench-protocol-") as tmp:
        out = Path(tmp) / "run"
        t0 = time.perf_counter()
        run_protocol("euroncap-whiplash", environment=args.env, out_dir=out)
        print(f"first run (caches, imports): {time.perf_counter() - t0:.2f} s")
        times, cpu = [], []
        for i in range(args.repeat):
            t0, c0 = time.perf_counter(), time.process_time()
            r = run_protocol("euroncap-whiplash", environment=args.env, out_dir=out)
            dt = time.perf_counter() - t0
            times.append(dt)
            cpu.append(time.process_time() - c0)
            parts = ", ".join(f"{k} {v:.2f} s" for k, v in r.timings_s.items() if k != "total")
            print(f"repeat {i + 1}: {dt:.2f} s wall, {cpu[-1]:.2f} s CPU ({parts})")
    med = statistics.median(times)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"environment {args.env}: median {med:.2f} s wall, min {min(times):.2f} s; median "
          f"{statistics.median(cpu):.2f} s CPU (this process on its one core) over {args.repeat} "
          f"warm runs; load average {load:.1f} on {os.cpu_count()} CPUs; target <= 3 s")
    print(f"seconds={med:.3f}")
    return med


if __name__ == "__main__":
    main()
