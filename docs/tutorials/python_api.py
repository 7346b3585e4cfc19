"""Tutorial 5: drive bmh from Python -- simulate, override, read the results as xarray, run a small study.

Everything the command line does is a function call away (``import bmh``). This script
runs the JARI case, reads its responses (an xarray Dataset with units), changes two
parameters by their TOML paths, and runs a small Latin-hypercube study through the public
API, drawing its own figures with matplotlib.

    python docs/tutorials/python_api.py              # figures into docs/tutorials/img/python_api
    python docs/tutorials/python_api.py --smoke      # the CI size: 4 study runs instead of 24
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import arguments

import bmh
from bmh.study import run_study


def figure(size_in: tuple[float, float]):
    """A matplotlib figure on its own Agg canvas (no pyplot, no display needed)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size_in, dpi=100)
    FigureCanvasAgg(fig)
    return fig


def main() -> None:
    args = arguments("python_api", __doc__)

    # 1. one case in memory: the model and environment by built-in name (or a TOML path)
    base = bmh.simulate("bmh50m", "jari")
    ds = base.responses  # xarray.Dataset: one variable per channel, coordinate time_s [s]
    head = ds["head_rel_t1_rot_deg"]
    print(f"{head.attrs['long_name']} [{head.attrs['units']}]: peak {float(head.max()):.1f} at "
          f"{float(head.idxmax()) * 1e3:.0f} ms")
    at_100ms = ds.sel(time_s=0.100, method="nearest")
    print(f"at 100 ms: T1 x {float(at_100ms['t1_x_m']) * 1e3:.1f} mm, OC rel. T1 x "
          f"{float(at_100ms['oc_rel_t1_x_m']) * 1e3:.1f} mm")
    table = ds[["t1_x_m", "head_rel_t1_rot_deg"]].to_dataframe()  # pandas, one row per sample
    print(f"as a pandas table: {len(table)} rows x {len(table.columns)} columns")
    print("summary (as summary.json): TS1", f"{base.summary['torso_max_rotation_deg']['TS1']:.1f} deg")

    # 2. overrides: any parameter by its TOML path, the value in the file's unit. The
    #    current value (and its unit and source) comes from the parameter table.
    model, _env = bmh.load_case("bmh50m", "jari")
    neck = next(p for p in model.parameters if p.path == "neck_defaults.stiffness")
    print(f"{neck.path} = {neck.value:g} {neck.unit} ({neck.source[:40]}...)")
    softer = bmh.simulate("bmh50m", "jari", overrides={neck.path: 0.5 * neck.value})
    print(f"neck stiffness x0.5: head-T1 peak {float(softer.responses['head_rel_t1_rot_deg'].max()):.1f} deg "
          f"(base {float(head.max()):.1f} deg)")
    fig = figure((6.5, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    for res, label, style in ((base, f"base ({neck.value:g} {neck.unit})", "-"),
                              (softer, f"neck stiffness x0.5 ({0.5 * neck.value:g} {neck.unit})", "--")):
        r = res.responses
        ax.plot(r["time_s"] * 1e3, r["head_rel_t1_rot_deg"], style, label=label)
    ax.set_xlabel("time [ms]")
    ax.set_ylabel("head rotation relative to T1 [deg]")
    ax.set_title("Two variants by bmh.simulate(..., overrides=...)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.subplots_adjust(left=0.12, right=0.98, top=0.9, bottom=0.14)
    fig.savefig(args.out / "overrides.png")

    # 3. a small study through the API: the same file format as `bmh study` (docs/study.md),
    #    here as a dict; the factor ranges lie inside the parameters' bounds
    spec = {
        "study": {"name": "tutorial_api", "seed": 1},
        "base": {"model": "bmh50m", "environment": "jari"},
        "factors": [
            {"path": "neck_defaults.stiffness", "name": "neck_stiffness", "range": [40.0, 100.0], "unit": "N*m/rad"},
            {"path": "contact_laws.torso.friction", "name": "torso_friction", "range": [0.15, 0.55], "unit": "1"},
        ],
        "design": {"method": "lhs", "runs": 4 if args.smoke else 24},
        "responses": {"keep": ["peaks.head_rel_t1_rot_deg.max", "torso_max_rotation_deg.TS1"]},
        "report": {"best": 0},
    }
    with tempfile.TemporaryDirectory() as tmp:
        runs = run_study(spec, Path(tmp) / "study", report=False)  # a pandas DataFrame
    ok = runs[runs["status"] == "ok"]
    print(f"study: {len(runs)} runs, {len(ok)} ok")
    print(ok[["run", "neck_stiffness", "torso_friction", "peaks.head_rel_t1_rot_deg.max"]].round(3).to_string(index=False))
    fig = figure((6.5, 3.6))
    ax = fig.add_subplot(1, 1, 1)
    sc = ax.scatter(ok["neck_stiffness"], ok["peaks.head_rel_t1_rot_deg.max"], c=ok["torso_friction"], cmap="viridis")
    fig.colorbar(sc, ax=ax, label="torso friction [1]")
    ax.set_xlabel("neck stiffness (every neck joint) [N m/rad]")
    ax.set_ylabel("peak head rotation rel. T1 [deg]")
    ax.set_title(f"A {len(runs)}-run study by bmh.study.run_study", fontsize=10)
    ax.grid(alpha=0.3)
    fig.subplots_adjust(left=0.12, right=0.98, top=0.9, bottom=0.14)
    fig.savefig(args.out / "study.png")
    print(f"wrote {args.out / 'overrides.png'} and {args.out / 'study.png'}")


if __name__ == "__main__":
    main()
