"""Benchmark of bmh.plots on a synthetic 300 ms run sampled at 10 kHz (3001 samples).

Usage::

    python benchmarks/plots.py [--rate-hz 10000] [--repeat 3] [--outdir DIR]
                                              [--dataset responses.nc]

Prints the time to import matplotlib, then the wall times of ``write_plots`` (five
PNGs), ``write_animation`` (31-frame GIF), ``write_motion_strip`` and ``write_viewer``
(when the installed bmh has it) for ``--repeat`` calls. The synthetic dataset has no
body outlines (a stick figure only); ``--dataset DIR/responses.nc`` of a real run (e.g.
``bmh run jari --out DIR``) measures the drawing of the outlines. The first call of a process is the one ``bmh run`` pays (fonts are loaded then),
so the last line, ``plots_s=<value> animation_s=<value>``, gives the first call
(matplotlib already imported); a line before it gives the best later call. The synthetic
dataset is the one of the tests (``tests/test_plots.py::make_synthetic_responses``).
"""

from __future__ import annotations

import argparse
import importlib.util
import pathlib
import sys
import tempfile
import time

_ROOT = pathlib.Path(__file__).resolve().parents[1]


def _synthetic(rate_hz: float):
    spec = importlib.util.spec_from_file_location("_bmh_test_plots", _ROOT / "tests" / "test_plots.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.make_synthetic_responses(rate_hz=rate_hz)


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark and print the timings.

    Parameters
    ----------
    argv
        Command-line arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status (0).
    """
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--rate-hz", type=float, default=10_000.0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--outdir", type=pathlib.Path, default=None, help="keep the files here")
    ap.add_argument("--dataset", type=pathlib.Path, default=None, help="responses.nc of a run instead")
    ap.add_argument("--smoke", action="store_true", help="one repeat (checks the benchmark runs; CI)")
    args = ap.parse_args(argv)
    if args.smoke:
        args.repeat = 1

    if args.dataset is not None:
        import xarray as xr

        with xr.open_dataset(args.dataset, engine="h5netcdf") as f:
            ds = f.load()
    else:
        ds = _synthetic(args.rate_hz)
    t0 = time.perf_counter()
    import matplotlib.backends.backend_agg  # noqa: F401 - imported to time it
    import matplotlib.figure  # noqa: F401

    import_s = time.perf_counter() - t0
    from bmh import plots as plotmod
    from bmh.plots import write_animation, write_motion_strip, write_plots

    write_viewer = getattr(plotmod, "write_viewer", None)

    print(f"samples={ds.sizes['time_s']} nodes={ds.sizes['node']}")
    print(f"matplotlib_import_s={import_s:.3f}")
    with tempfile.TemporaryDirectory() as tmp:
        out = args.outdir or pathlib.Path(tmp)
        out.mkdir(parents=True, exist_ok=True)
        runs = []
        for k in range(max(1, args.repeat)):
            t0 = time.perf_counter()
            write_plots(ds, out)
            t1 = time.perf_counter()
            write_animation(ds, out / "motion.gif")
            t2 = time.perf_counter()
            write_motion_strip(ds, out / "motion_strip.png")
            t3 = time.perf_counter()
            if write_viewer is not None:
                write_viewer(ds, out / "viewer.html")
            t4 = time.perf_counter()
            runs.append({"plots": t1 - t0, "animation": t2 - t1, "strip": t3 - t2, "viewer": t4 - t3})
            print(f"call {k}: " + " ".join(f"{name}_s={v:.3f}" for name, v in runs[-1].items()))
        first = runs[0]
        if len(runs) > 1:
            best = {name: min(r[name] for r in runs[1:]) for name in first}
            print("best later call: " + " ".join(f"{name}_s={v:.3f}" for name, v in best.items()))
        print(
            f"first call incl. matplotlib import: "
            f"{import_s + first['plots'] + first['animation']:.3f} s (plots + animation), "
            f"motion_strip_s={first['strip']:.3f} viewer_s={first['viewer']:.3f}"
        )
        print(f"plots_s={first['plots']:.3f} animation_s={first['animation']:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
