"""Throughput of many-run work: `bmh study` end to end, before/after the fast path.

    PYTHONPATH=src python benchmarks/study_throughput.py [--runs 1000] [--workers 2]

Prints (one ``key=value`` per line, times in ms per run):

- ``before_*``: the path every many-run job took before ``bmh.study``: one
  ``bmh.run.simulate(..., criteria=False)`` per run (read + validate the TOML files, build,
  equilibrium from the fixed starts, integrate, every response), serially and through a
  2-process pool with one task per run (pool already started);
- ``after_*``: the case pipeline (:mod:`bmh.case`) per JARI variant, and ``bmh.study.run_study``
  end to end on ``--runs`` variants of the issue's case -- the generic seat at the Euro NCAP
  Rear-Mid pulse with the summary criteria kept (docs/examples/generic_seat_rear_mid.toml:
  ``runs_per_s_serial=``, ``runs_per_s_2workers=``, pool start excluded and included) -- and
  of JARI (5 factors, 5 kept responses: ``jari_runs_per_s_*``);
- with ``--dask``: the same studies on a ``distributed.LocalCluster`` (``runs_per_s_dask_2workers=``);
- the 12 000-evaluation calibration (``bmh calibrate himmetoglu2009_bmh``: two runs per
  evaluation) estimated from a short measured calibration on the same machinery.

No timing is asserted. The machine may be shared: the load average is printed before and
after; compare the ratios (before/after, serial/2 workers) rather than absolute numbers.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

FACTORS = [
    {"path": "joints.t3.damping_a", "range": [0.5, 5.0], "unit": "N*m*s/rad"},  # within the bounds [0.5, 5]
    {"path": "joints.l3_l4.damping_a", "range": [0.5, 5.0], "unit": "N*m*s/rad", "scale": "log"},
    {"path": "contact_laws.torso.friction", "range": [0.3, 0.6], "unit": "1"},
    {"path": "posture.l3_l4", "range": [0.0, 4.0], "unit": "deg"},
    # 20-24 deg: from about 24.8 to 26 deg the initial equilibrium is not found (bmh50m, JARI; reported)
    {"path": "seat.planes.seat_back.normal_angle", "range": [20.0, 24.0], "unit": "deg"},
]
KEEP = ["torso_max_rotation_deg.TS1", "peaks.head_rel_t1_rot_deg.max", "events.max_head_retraction_s",
        "peaks.t1_x_m.min", "events.pelvis_seatback_separation_s"]


def study(runs: int) -> dict:
    return {"study": {"name": "throughput", "seed": 1}, "base": {"model": "bmh50m", "environment": "jari"},
            "factors": FACTORS, "design": {"method": "lhs", "runs": runs}, "responses": {"keep": KEEP},
            "report": {"best": 0}}


def old_point(overrides: dict) -> dict:
    """One run the way many-run work did it before bmh.study (top level: picklable)."""
    from bmh.run import simulate
    from bmh.summary_paths import lookup

    res = simulate("bmh50m", "jari", overrides=overrides, criteria=False)
    return {"values": [lookup(res.summary, q) for q in KEEP], "timings_s": res.timings_s}


def old_phases_cpu(overrides: dict) -> dict:
    """CPU ms of the phases of bmh.run.simulate (criteria=False), timed one by one."""
    from bmh import responses as resp
    from bmh.core import assemble
    from bmh.model import load_case

    c = time.process_time
    t0 = c()
    m, e = load_case("bmh50m", "jari", overrides=overrides)
    t1 = c()
    cm = assemble.equilibrate(assemble.build(m, e))
    t2 = c()
    raw = assemble.run(cm)
    t3 = c()
    ds = resp.compute_responses(raw)
    resp.summarize(ds, raw)
    t4 = c()
    return {"parse": 1e3 * (t1 - t0), "build+equilibrium": 1e3 * (t2 - t1), "integrate": 1e3 * (t3 - t2),
            "responses": 1e3 * (t4 - t3)}


def variants(n: int) -> list[dict]:
    from bmh.study.study import _variant, design_points, load_study, validate_study

    spec, _, _ = validate_study(load_study(study(n)))
    return [_variant(spec, u)[1] for u in design_points(spec)]


REAR_MID_EXAMPLE = Path(__file__).resolve().parents[1] / "docs" / "examples" / "generic_seat_rear_mid.toml"


def rear_mid_study(runs: int) -> dict:
    """The shipped example study (generic seat, Euro NCAP Rear-Mid, 5 seat factors, the
    summary criteria kept) with ``runs`` LHS runs."""
    import tomllib

    doc = tomllib.loads(REAR_MID_EXAMPLE.read_text(encoding="utf-8"))
    doc["design"] = {"method": "lhs", "runs": runs}
    doc["report"] = {"best": 0}
    return doc


def end_to_end(prefix: str, make: object, runs: int, workers: int, dask: bool, root: Path) -> tuple[float, float]:
    """bmh.study.run_study of ``make(runs)``: serially, on a started process pool and (with
    ``dask``) on a distributed.LocalCluster; prints ``{prefix}runs_per_s_*``; returns
    (serial, pool) runs/s."""
    from bmh.study import make_executor
    from bmh.study.study import run_study

    assert callable(make)
    run_study(make(2), root / "warm_serial", report=False)  # the case built, the kernels loaded
    t0 = time.perf_counter()
    run_study(make(runs), root / "serial", report=False)
    dt = time.perf_counter() - t0
    serial = runs / dt
    print(f"{prefix}runs_per_s_serial={serial:.1f}  ({runs} runs, {dt:.1f} s, validation included)")
    t0 = time.perf_counter()
    with make_executor("process", workers) as ex:
        # start the workers and load the base case in each (a small study)
        run_study(make(4 * workers), root / "warm", executor=ex, report=False)
        t1 = time.perf_counter()
        run_study(make(runs), root / "pool", executor=ex, report=False)
        t2 = time.perf_counter()
    par = runs / (t2 - t1)
    print(f"{prefix}runs_per_s_{workers}workers={par:.1f}  (workers started; {runs / (t2 - t0):.1f} "
          f"including the pool start and a warm-up study, {t1 - t0:.1f} s)")
    print(f"{prefix}speedup_{workers}workers_vs_serial={par / serial:.2f}")
    if dask:
        import distributed

        with distributed.LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                      dashboard_address=None) as cluster:
            with make_executor("dask", address=cluster.scheduler_address) as ex:
                run_study(make(4 * workers), root / "dwarm", executor=ex, report=False)
                t1 = time.perf_counter()
                run_study(make(runs), root / "dask", executor=ex, report=False)
                t2 = time.perf_counter()
        print(f"{prefix}runs_per_s_dask_{workers}workers={runs / (t2 - t1):.1f}  (LocalCluster, workers started; "
              f"ratio to the process pool {runs / (t2 - t1) / par:.2f})")
    return serial, par


def main() -> None:
    if "--smoke" in sys.argv[1:]:  # CI (tests/test_docs_commands.py): the smallest run that checks it works
        sys.argv = [a for a in sys.argv if a != "--smoke"] + ["--runs", "8", "--before-runs", "4",
                                                              "--calibration-evaluations", "30"]  # one generation
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=1000)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--before-runs", type=int, default=60)
    ap.add_argument("--calibration-evaluations", type=int, default=120)
    ap.add_argument("--dask", action="store_true", help="also a distributed.LocalCluster with --workers processes")
    args = ap.parse_args()

    from bmh.calibration.calibrate import calibrate
    from bmh.case import Case, CaseSpec
    from bmh.study import make_executor

    print(f"load_average_start={os.getloadavg()[0]:.2f} cpus={os.cpu_count()}")
    old_point({})  # compile / load the Numba cache
    var = variants(max(args.before_runs, 50))

    # ---------------------------------------------------------------- before
    t0 = time.perf_counter()
    tim = [old_point(v)["timings_s"] for v in var[:args.before_runs]]
    dt = time.perf_counter() - t0
    print(f"before_runs_per_s_serial={args.before_runs / dt:.1f}")
    for k in ("setup", "integrate", "responses"):
        print(f"before_ms_{k}={1e3 * np.mean([t[k] for t in tim]):.2f}")
    print(f"before_ms_total_wall={1e3 * dt / args.before_runs:.2f}")
    cpu = [old_phases_cpu(v) for v in var[:30]]
    for k in cpu[0]:
        print(f"before_cpu_ms_{k}={np.mean([t[k] for t in cpu]):.2f}")
    print(f"before_cpu_ms_total={np.mean([sum(t.values()) for t in cpu]):.2f}")
    with make_executor("process", args.workers) as ex:
        list(ex.map(old_point, var[:args.workers * 2]))  # start the workers
        n = args.before_runs * 2
        vv = (var * 4)[:n]
        t0 = time.perf_counter()
        list(ex.map(old_point, vv))
        dt = time.perf_counter() - t0
    print(f"before_runs_per_s_{args.workers}workers={n / dt:.1f}  (one task per run, pool started)")

    # ---------------------------------------------------------------- after: per run
    fc = Case(CaseSpec("bmh50m", "jari", responses=tuple(KEEP)))
    fc.simulate(var[0])
    res = [fc.simulate(v) for v in var[:50]]
    for key in ("timing_ms", "cpu_ms"):
        tms = [r[key] for r in res]
        name = "ms" if key == "timing_ms" else "cpu_ms"
        for k in ("setup", "equilibrium", "integrate", "responses"):
            print(f"after_{name}_{k}={np.mean([t[k] for t in tms]):.2f}")
        print(f"after_{name}_total={np.mean([sum(t.values()) for t in tms]):.2f}")

    # ---------------------------------------------------------------- after: end to end
    with tempfile.TemporaryDirectory() as tmp:
        # the case: the generic seat at the Euro NCAP Rear-Mid pulse, the summary
        # criteria kept (docs/examples/generic_seat_rear_mid.toml's factors and responses)
        rm = end_to_end("", rear_mid_study, args.runs, args.workers, args.dask, Path(tmp) / "rm")
        jr = end_to_end("jari_", study, args.runs, args.workers, args.dask, Path(tmp) / "jari")
        dt, par = args.runs / rm[0], rm[1]
        print(f"rear_mid_over_jari_serial={rm[0] / jr[0]:.2f}  (runs/s ratio)")

        # ------------------------------------------------------------ calibration
        from bmh.calibration.calibrate import _case_specs, evaluate_chunk, overrides_for, parameter_defs
        from bmh.calibration.targets import load_targets

        ts = load_targets("himmetoglu2009_bmh")
        defs = parameter_defs(ts, ts.model, ts.environment)
        rng = np.random.default_rng(1)
        pts = [(i, overrides_for(defs, rng.uniform(0.3, 0.7, len(defs)))) for i in range(args.calibration_evaluations)]
        ctx = (_case_specs(ts.model, ts.environment, ts), ts)
        evaluate_chunk(ctx, pts[:1])
        t0 = time.perf_counter()
        evaluate_chunk(ctx, pts)
        ms_ev = 1e3 * (time.perf_counter() - t0) / len(pts)
        print(f"calibration_ms_per_evaluation_serial={ms_ev:.1f}  (2 runs: the case + the 35 km/h scenario)")
        print(f"calibration_12000_estimate_min={12001 * ms_ev / 1e3 / par * (args.runs / dt) / 60:.1f}  "
              f"(serial time / the measured {args.workers}-worker speedup)")
        cal_min = None
        with make_executor("process", args.workers) as ex:
            calibrate("himmetoglu2009_bmh", Path(tmp) / "calw", executor=ex, max_evaluations=30)
            t0 = time.perf_counter()
            res = calibrate("himmetoglu2009_bmh", Path(tmp) / "cal", executor=ex, max_evaluations=args.calibration_evaluations)
            dtc = time.perf_counter() - t0
        print(f"calibration_evaluations_per_s_{args.workers}workers={res.evaluated_now / dtc:.1f}  "
              f"(bmh.calibration.calibrate, {res.evaluated_now} evaluations in {dtc:.1f} s, workers started)")
        cal_min = 12001 / (res.evaluated_now / dtc) / 60
        print(f"calibration_12000_measured_rate_estimate_min={cal_min:.1f}")
        print(f"calibration_12000_min={cal_min:.1f}  (12 000 evaluations of himmetoglu2009_bmh, 2 runs each, at the "
              f"measured {args.workers}-worker rate)")
    print(f"load_average_end={os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
