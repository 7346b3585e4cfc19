"""Draw the geometry of the built-in environments with the occupant at t = 0 (docs/img).

Usage::

    PYTHONPATH=src python tools/draw_environments.py [--out docs/img] [ENV ...]

For each environment (default: every built-in one) the shipped occupant is put into its
initial equilibrium (a 1 ms run) and drawn with :class:`bmh.viz.stick.SceneArtists`: body
outlines, contact surfaces, labelled landmarks, the seat parts as solids with their names,
and the plane angles, the head-restraint placement (``summary.json`` ``seat``, when the
environment has one) and the hip joint centre position printed beside it. The output is
``OUT/env_<name>.png``.
"""

from __future__ import annotations

import argparse
import math
import pathlib
import sys


def draw(env: str, out: pathlib.Path) -> pathlib.Path:
    from bmh.run import simulate
    from bmh.viz._common import SIGN_NOTE, _new_figure, _save_png
    from bmh.viz.scene import scene
    from bmh.viz.stick import CAPTION, SceneArtists, legend_handles, stick_axes

    # only t = 0 is drawn: a 1 ms run (force: the pulse goes on after it, on purpose)
    res = simulate("bmh50m", env, duration_s=0.001, criteria=False, force=True)
    ds = res.responses
    sc = scene(ds, "the environment picture")
    fig = _new_figure((9.8, 6.6), 110)
    ax = stick_axes(fig, (0.08, 0.16, 0.56, 0.76), sc.limits, labelsize=8)
    ax.grid(True, linewidth=0.4, color="0.9", zorder=0)
    ax.set_xlabel("x [mm] (forward), sled frame; origin: hip joint centre of the reference posture", fontsize=8)
    ax.set_ylabel("z [mm] (down)", fontsize=8)
    SceneArtists(ax, sc, 0, animated=False)
    for part, pts in zip(sc.seats, sc.seat_points(0), strict=True):
        c = pts.mean(axis=0)
        ax.text(c[0], c[1], part.name.replace("_", " "), fontsize=7, ha="center", va="center", color="#111",
                zorder=9, bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.7})
    fig.legend(handles=legend_handles(sc), loc="upper left", bbox_to_anchor=(0.66, 0.92), fontsize=7.5,
               frameon=False)
    lines = [f"environment {res.environment.name} (model {res.model.name}), initial posture after the equilibrium"]
    for pl in res.environment.planes:
        ang = math.degrees(pl.normal_angle)
        if "back" in pl.name:
            lines.append(f"{pl.name}: {ang:.1f} deg from vertical (outward normal {ang:.1f} deg above +x)")
        else:
            lines.append(f"{pl.name}: outward normal {ang:.1f} deg from +x")
    seat = res.summary.get("seat") or {}
    for key, label in (("backset_mm", "backset"), ("height_mm", "head-restraint height (top above head top)"),
                       ("back_angle_deg", "seat-back angle from vertical")):
        if seat.get(key) is not None:
            lines.append(f"{label}: {seat[key]:.1f} {key.rsplit('_', 1)[1]} (as placed, summary.json seat)")
    nodes = list(ds["node"].values)
    if "hip" in nodes:
        i = nodes.index("hip")
        hx, hz = ds["node_x_m"].values[0, i] * 1e3, ds["node_z_m"].values[0, i] * 1e3
        lines.append(f"hip joint centre (~H-point) at t = 0: x = {hx:.0f} mm, z = {hz:.0f} mm")
    fig.text(0.67, 0.55, "\n".join(lines[1:]), fontsize=7, va="top", wrap=True)
    fig.suptitle(lines[0], fontsize=9)
    fig.text(0.01, 0.045, CAPTION, fontsize=6.5, color="0.3")
    fig.text(0.01, 0.015, SIGN_NOTE, fontsize=6.5, color="0.3")
    out.mkdir(parents=True, exist_ok=True)
    return _save_png(fig, out / f"env_{env}.png")


def main(argv: list[str] | None = None) -> int:
    from bmh.model.load import BUILTIN_ENVIRONMENTS

    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("envs", nargs="*", help="environment names (default: the built-in ones, not *_first_estimate)")
    ap.add_argument("--out", type=pathlib.Path, default=pathlib.Path("docs/img"))
    args = ap.parse_args(argv)
    envs = args.envs or [e for e in BUILTIN_ENVIRONMENTS if not e.endswith("_first_estimate")]
    for env in envs:
        print(draw(env, args.out))
    return 0


if __name__ == "__main__":
    sys.exit(main())
