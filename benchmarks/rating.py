"""Benchmark of bmh.rating.iso18571: milliseconds per rating of two 3000-sample signals.

Run: ``python benchmarks/rating.py``. The first call compiles (or loads from the numba cache)
the kernels and is not timed. The last line is ``ms_per_rating=<value>`` (median of the
timed repeats).
"""

from __future__ import annotations

import statistics
import time

import numpy as np

from bmh.rating import iso18571


def main(n_samples: int = 3000, repeats: int = 50) -> float:
    t_s = np.arange(n_samples) * 1e-4  # 0.3 s at 10 kHz
    u = t_s / t_s[-1]
    reference = np.sin(2 * np.pi * 2.0 * u) * np.exp(-2.0 * u)
    comparison = 1.15 * np.sin(2 * np.pi * 2.0 * (u - 0.04)) * np.exp(-2.2 * u) + 0.02
    t0 = time.perf_counter()
    iso18571(t_s, reference, comparison)
    print(f"first call (compile or cache load): {1e3 * (time.perf_counter() - t0):.1f} ms")
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        r = iso18571(t_s, reference, comparison)
        times.append(time.perf_counter() - t0)
    ms = 1e3 * statistics.median(times)
    print(f"{n_samples} samples, {repeats} repeats: median {ms:.2f} ms, min "
          f"{1e3 * min(times):.2f} ms; scores overall {r.overall:.4f} corridor "
          f"{r.corridor:.4f} phase {r.phase:.4f} magnitude {r.magnitude:.4f} slope "
          f"{r.slope:.4f}")
    print(f"ms_per_rating={ms:.3f}")
    return ms


if __name__ == "__main__":
    import sys

    # --smoke (CI, tests/test_docs_commands.py): two repeats, a check that the benchmark runs
    main(repeats=2 if "--smoke" in sys.argv[1:] else 50)
