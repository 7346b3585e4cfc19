"""Benchmark: one full JARI run (300 ms) of the BMH model after warm-up, and the same for
the generic production seat (seat-back DOF, foam in series, head restraint).

Prints where the time goes (load + equilibrium, integration, responses + summary, files),
steps/s of the integrator, the generic_seat integration time and its ratio to JARI
(target <= 1.5), the whole-process time of `bmh run jari` with a warm Numba cache, and as
its last line ``ms_per_run=<integration ms>`` (JARI).

    python benchmarks/run_jari.py [--repeat 20]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

from bmh import responses as resp
from bmh.core import assemble
from bmh.model import load_case


def main() -> None:
    if "--smoke" in sys.argv[1:]:  # CI (tests/test_docs_commands.py): the smallest run that checks it works
        sys.argv = [a for a in sys.argv if a != "--smoke"] + ["--repeat", "2", "--no-process"]
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--no-process", action="store_true", help="skip the whole-process timing")
    args = ap.parse_args()

    t0 = time.perf_counter()
    model, env = load_case()
    t_load = time.perf_counter() - t0
    t0 = time.perf_counter()
    cm = assemble.equilibrate(assemble.build(model, env))
    t_eq = time.perf_counter() - t0
    raw = assemble.run(cm)  # warm-up (JIT / cache load)
    resp.summarize(resp.compute_responses(raw), raw)

    steps = int(round(env.duration / env.dt))
    runs, post = [], []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        raw = assemble.run(cm)
        runs.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        ds = resp.compute_responses(raw)
        resp.summarize(ds, raw)
        post.append(time.perf_counter() - t0)
    best, med = min(runs), statistics.median(runs)
    print(f"integrator={env.integrator} dt_ms={env.dt * 1e3:g} steps={steps} dofs={cm.ndof} contact_pairs={cm.pr_body.size}")
    print(f"load_s={t_load:.3f} equilibrium_s={t_eq:.3f} (first call, includes JIT/cache load)")
    print(f"integration_ms best={best * 1e3:.2f} median={med * 1e3:.2f}  steps_per_s={steps / best:,.0f}  us_per_step={best / steps * 1e6:.2f}")
    print(f"responses_and_summary_ms median={statistics.median(post) * 1e3:.2f}")
    gm, ge = load_case("bmh50m", "generic_seat")
    gcm = assemble.equilibrate(assemble.build(gm, ge))
    assemble.run(gcm)  # warm-up
    gruns = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        assemble.run(gcm)
        gruns.append(time.perf_counter() - t0)
    # alternate runs of both cases: the ratio of the medians of pairs is robust to a busy machine
    pairs = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        assemble.run(cm)
        t1 = time.perf_counter()
        assemble.run(gcm)
        pairs.append((time.perf_counter() - t1) / (t1 - t0))
    print(f"generic_seat: dofs={gcm.ndof} contact_pairs={gcm.pr_body.size} integration_ms best={min(gruns) * 1e3:.2f} "
          f"median={statistics.median(gruns) * 1e3:.2f}")
    print(f"generic_seat_over_jari best={min(gruns) / best:.2f} median_of_pairs={statistics.median(pairs):.2f} (target <= 1.5)")
    for dt in (5e-5, 2e-4):
        try:
            t0 = time.perf_counter()
            assemble.run(cm, dt=dt, output_interval=dt)
            print(f"  at dt={dt * 1e3:g} ms: {(time.perf_counter() - t0) * 1e3:.2f} ms per run")
        except Exception as exc:  # noqa: BLE001 - report, do not hide
            print(f"  at dt={dt * 1e3:g} ms: failed ({exc})")
    if not args.no_process:
        exe = [sys.executable, "-m", "bmh.cli.main"]
        with tempfile.TemporaryDirectory() as d:
            subprocess.run([*exe, "run", "jari", "--out", os.path.join(d, "w")], check=True, capture_output=True)
            times = []
            for i in range(3):
                t0 = time.perf_counter()
                subprocess.run([*exe, "run", "jari", "--out", os.path.join(d, f"r{i}")], check=True, capture_output=True)
                times.append(time.perf_counter() - t0)
            times_np = []
            for i in range(3):
                t0 = time.perf_counter()
                subprocess.run([*exe, "run", "jari", "--out", os.path.join(d, f"n{i}"), "--no-plots", "--no-animation"], check=True, capture_output=True)
                times_np.append(time.perf_counter() - t0)
        print(f"process_bmh_run_jari_s best={min(times):.2f} (without plots/animation: {min(times_np):.2f}); target <= 3 s")
    print(f"target_ms_per_run=15 ratio={best * 1e3 / 15:.2f}")
    # issue 19's batched core (many variants per kernel call) is not written yet: no figure
    print("ms_per_variant_batched=n/a  (no batched core yet: variants run one per kernel call)")
    print(f"ms_per_run={best * 1e3:.2f}")


if __name__ == "__main__":
    main()
