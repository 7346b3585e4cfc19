"""Tutorial 1: my seat, from its drawing and lab curves to a Euro NCAP whiplash score.

A seat engineer has a drawing (recliner pivot, seat-back face, cushion, head-restraint
position, masses) and the lab's curves (foam force-deflection, recliner moment-rotation).
This script writes them into a bmh seat file -- from the small dictionaries below, so every
number is in one place with its unit and its source -- checks the file (and shows once what
a malformed curve gives), seats the occupant, runs the Euro NCAP whiplash protocol and reads
the score and the report.

    python docs/tutorials/my_seat.py                     # figures into docs/tutorials/img/my_seat
    python docs/tutorials/my_seat.py --smoke             # the CI size: both pulses, 150 ms each
    python docs/tutorials/my_seat.py --keep my_seat/     # also keep the seat file, its curves and the protocol folder
"""

from __future__ import annotations

import base64
import json
import math
import re
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from _common import arguments

# ------------------------------------------------------------------ 1. the drawing
# SAE sled axes (x forward, z down), millimetres, origin at the H-point of the occupant's
# reference posture (bmh's H-point is the hip joint centre). Angles in degrees. The
# numbers are the tutorial's own: a mid-size front seat drawn for this page (estimates,
# each with its reasoning), standing in for the numbers of your drawing.
DRAWING = {
    "recliner_pivot": ([-200.0, 70.0], "mm", "estimate: tutorial drawing -- recliner pivot 200 mm behind and 70 mm below the H-point (behind the lower back, as front-seat recliners sit)"),
    "back_mass": (14.0, "kg", "estimate: tutorial drawing -- seat-back frame, foam, trim and head restraint (a whole front seat is ~20-25 kg)"),
    "back_face_point": ([-258.0, -205.0], "mm", "estimate: tutorial drawing -- a point of the back foam's front face at the occupant's lower back"),
    "back_face_angle": (23.0, "deg", "estimate: tutorial drawing -- design back angle 23 deg from vertical (production set-ups are ~20-25 deg)"),
    "back_face_extent": ([-320.0, 420.0], "mm", "estimate: tutorial drawing -- the face runs 320 mm down to the cushion and 420 mm up to the shoulders from its point"),
    "cushion_point": ([-45.0, 106.0], "mm", "estimate: tutorial drawing -- the cushion surface under the ischial tuberosities"),
    "cushion_angle": (10.0, "deg", "estimate: tutorial drawing -- cushion 10 deg front-up (production cushions 5-15 deg)"),
    "cushion_extent": ([-430.0, 140.0], "mm", "estimate: tutorial drawing -- from 140 mm behind the ischia to the front edge 430 mm forward"),
    "floor_point": ([660.0, 321.0], "mm", "estimate: heel height of the shipped seats (generic_seat.toml)"),
    "hr_backset": (35.0, "mm", "estimate: tutorial drawing -- 35 mm from the back of the head to the head-restraint face (below the Euro NCAP 45 mm full-credit limit)"),
    "hr_height": (-25.0, "mm", "estimate: tutorial drawing -- head-restraint top 25 mm below the top of the head"),
    "hr_face_angle": (8.0, "deg", "estimate: tutorial drawing -- head-restraint front face 8 deg from vertical"),
    "hr_pad_height": (210.0, "mm", "estimate: tutorial drawing -- pad height"),
    "hr_thickness": (90.0, "mm", "estimate: tutorial drawing -- pad thickness"),
}

# ------------------------------------------------------------------ 2. the lab curves
# (branch, x, y) rows as a lab exports them; the header names the units. These are
# ESTIMATES standing in for your lab's records: production-seat foam and recliner curves
# were not found in any readable publication. Their shapes are the usual ones (foam
# stiffening as it compresses, unloading below loading with a residual set; a recliner
# that softens as it yields and keeps a permanent set); their size is that of the shipped
# generic seat's estimates (docs/model.md), the recliner's initial slope between the
# generic seat (100 N m/deg) and the 1997 high-retention class (157 N m/deg, docs/seats.md).
INDENTER_AREA_MM2 = math.pi * 100.0**2  # a flat 200 mm diameter indenter (ISO 2439 kind of test)
CURVES = {
    "back_foam": ("deflection_mm", "force_N",
                  "estimate: tutorial stand-in for a flat-indenter (200 mm) force-deflection test of the back pad, 80 mm deep",
                  [(0, 0), (5, 60), (10, 135), (20, 320), (30, 560), (40, 860), (50, 1240), (60, 1720), (70, 2300), (80, 3000)],
                  [(80, 3000), (70, 1900), (60, 1150), (50, 650), (40, 330), (30, 130), (20, 30), (12, 0)]),
    "cushion_foam": ("deflection_mm", "force_N",
                     "estimate: tutorial stand-in for a flat-indenter (200 mm) force-deflection test of the cushion, 80 mm deep",
                     [(0, 0), (5, 85), (10, 200), (20, 520), (30, 960), (40, 1520), (50, 2220), (60, 3060), (70, 4050), (80, 5200)],
                     [(80, 5200), (70, 3500), (60, 2200), (50, 1300), (40, 700), (30, 320), (20, 100), (12, 0)]),
    "hr_foam": ("deflection_mm", "force_N",
                "estimate: tutorial stand-in for a flat-indenter (200 mm) force-deflection test of the head-restraint pad, 50 mm deep",
                [(0, 0), (2.5, 45), (5, 110), (10, 300), (15, 560), (20, 900), (25, 1330), (30, 1850), (40, 3150), (50, 4800)],
                [(50, 4800), (40, 2600), (30, 1300), (20, 550), (10, 120), (5, 0)]),
    "recliner": ("rotation_deg", "moment_N*m",
                 "estimate: tutorial stand-in for a quasi-static seat-back moment-rotation test about the recliner pivot, to 25 deg and back",
                 [(0, 0), (2, 260), (4, 520), (6, 770), (8, 990), (10, 1170), (12, 1300), (15, 1420), (20, 1540), (25, 1620)],
                 [(25, 1620), (24, 1380), (22, 900), (20, 420), (19, 180), (18.2, 0)]),
}


def q(value, unit: str, source: str) -> dict:
    """One parameter as a seat file writes it: value, unit, source."""
    return {"value": value, "unit": unit, "source": source}


def along(point: list[float], angle_deg: float, s: float, n: float = 0.0) -> list[float]:
    """A point s along a face (the normal at angle_deg from +x, turned +90 deg: up the
    back) and n along its outward normal, SAE x-z (z down)."""
    a = math.radians(angle_deg)
    nx, nz = math.cos(a), -math.sin(a)
    tx, tz = math.cos(a + math.pi / 2), -math.sin(a + math.pi / 2)
    return [round(point[0] + s * tx + n * nx, 1), round(point[1] + s * tz + n * nz, 1)]


def seat_file(drawing: dict | None = None, curves: dict | None = None) -> dict:
    """The seat file as a dict (TOML tables -> dicts), every number from the drawing and the curves."""
    drawing = DRAWING if drawing is None else drawing
    curves = CURVES if curves is None else curves

    def d(name: str) -> dict:
        return q(*drawing[name])

    face, ang, ext = drawing["back_face_point"][0], drawing["back_face_angle"][0], drawing["back_face_extent"][0]
    mass = drawing["back_mass"][0]
    length_m = (ext[1] - ext[0]) / 1e3
    k0 = curves["recliner"][3][1][1] / curves["recliner"][3][1][0] * 180 / math.pi  # initial slope [N m/rad]
    pivot = drawing["recliner_pivot"][0]
    lever_m = math.dist(pivot, along(face, ang, 0.5 * (ext[0] + ext[1]), -60.0)) / 1e3
    i_pivot = mass * (length_m**2 + 0.15**2) / 12 + mass * lever_m**2
    damping = 0.15 * 2 * math.sqrt(k0 * i_pivot)
    foam = {"law": "measured_curve", "indenter_area": q(round(INDENTER_AREA_MM2, 3), "mm^2",
            "estimate: the 200 mm diameter flat indenter of the lab test (pi x 100^2 mm^2): pressure = force / area"),
            "damping": q(3.0e3, "Pa*s/m", "estimate: foam viscosity, ~3 kPa at 1 m/s (as generic_seat.toml)"),
            "friction": q(0.4, "1", "estimate: clothing on a seat cover (0.3-0.5 commonly assumed)"),
            "friction_velocity": q(0.05, "m/s", "estimate: as the occupant's torso law"),
            "friction_stick_length": q(5.0, "mm", "estimate: as the occupant's torso law")}
    return {
        "meta": {"name": "my_seat", "description": "tutorial 1: a seat from its drawing and lab curves (docs/tutorials/my_seat.md)"},
        "seat.bodies.seat_back": {
            "role": "seat_back", "hinge": d("recliner_pivot"), "mass": d("back_mass"),
            "cg": q(along(face, ang, 0.5 * (ext[0] + ext[1]), -60.0), "mm",
                    "DERIVED: mid-height of the back face, 60 mm behind it (estimate: the frame's centre)"),
            "inertia": q(round(mass * (length_m**2 + 0.15**2) / 12, 3), "kg*m^2",
                         f"DERIVED: uniform plate of the back mass, the face length {length_m:.2f} m x 0.15 m deep, m(L^2+D^2)/12"),
            "top": q(along(face, ang, ext[1]), "mm", "DERIVED: the upper end of the back face, where the head-restraint posts come out"),
            "law": "recliner_curve",
            "curve": {"file": "my_seat_curves/recliner.csv", "source": curves["recliner"][2]},
            "damping": q(round(damping, 1), "N*m*s/rad",
                         f"DERIVED: 15 % (estimate, as generic_seat.toml) of the critical damping 2 sqrt(k I): k = the curve's "
                         f"initial slope {k0:.0f} N m/rad, I = {i_pivot:.2f} kg m^2 about the pivot (the plate above)"),
        },
        "seat.surfaces.seat_back_face": {"role": "seat_back", "body": "seat_back", "point": d("back_face_point"),
                                         "normal_angle": d("back_face_angle"), "extent": d("back_face_extent"),
                                         "foam": "back_foam"},
        "seat.surfaces.cushion": {"role": "seat_pan", "body": "sled", "point": d("cushion_point"),
                                  "normal_angle": q(90.0 + drawing["cushion_angle"][0], "deg",
                                                    "DERIVED: 90 deg + the drawing's cushion angle (the normal of a face 'front-up')"),
                                  "extent": d("cushion_extent"), "foam": "cushion_foam"},
        "seat.planes.floor": {"role": "floor", "point": d("floor_point"),
                              "normal_angle": q(90.0, "deg", "estimate: horizontal floor")},
        **{f"seat.foams.{name}": {**foam, "curve": {"file": f"my_seat_curves/{name}.csv", "source": curves[name][2]}}
           for name in ("back_foam", "cushion_foam", "hr_foam")},
        "head_restraint": {
            "enabled": True, "role": "head_restraint", "body": "seat_back",
            "backset": d("hr_backset"), "height": d("hr_height"), "normal_angle": d("hr_face_angle"),
            "pad_height": d("hr_pad_height"), "thickness": d("hr_thickness"),
            "round_radius": q(30.0, "mm", "estimate: rounded top and bottom edges of the pad"),
            "max_reach": q(250.0, "mm", "estimate: the posts let the top rise 250 mm above the back frame"),
            "foam": "hr_foam", "surfaces": ["head_back"],
        },
        "contacts": {"pairs": [["ub1", "seat_back_face"], ["ub2", "seat_back_face"], ["s1", "seat_back_face"],
                               ["s2", "seat_back_face"], ["s3", "seat_back_face"], ["s4", "seat_back_face"],
                               ["s5", "seat_back_face"], ["s6", "seat_back_face"], ["s6", "cushion"], ["s7", "cushion"],
                               ["s8", "cushion"], ["thigh", "cushion"], ["foot", "floor"]]},
        # the posture below is the shipped occupant's, set up at back 25 / cushion 7 deg (as
        # generic_seat.toml): at this seat's 23 / 10 deg bmh seats it first (docs/model.md, "Seating")
        "seating": {"back_angle": q(25.0, "deg", "DERIVED: the adjustment the posture below was set up at (generic_seat.toml)"),
                    "cushion_angle": q(7.0, "deg", "DERIVED: the adjustment the posture below was set up at (generic_seat.toml)")},
        "posture": {"t11_t12": q(2.0, "deg", "SEED: §3.3 (as the JARI set-up)"),
                    "l3_l4": q(2.0, "deg", "SEED: §3.3 (as the JARI set-up)")},
        # a default pulse for a plain `bmh run --env my_seat.toml`; the protocol runs its own pulses
        "pulse": {"shape": "power_triangle",
                  "delta_v": q(16.0, "km/h", "SRC: 16 km/h of the Euro NCAP Rear-Mid test (as generic_seat.toml)"),
                  "peak": q(10.0, "g", "estimate: ~10 g peak of the medium triangle (as generic_seat.toml)"),
                  "mean": q(5.0, "g", "DERIVED: a triangle's mean is half its peak"),
                  "peak_time_fraction": q(0.5, "1", "estimate: symmetric triangle"),
                  "start": q(0.0, "ms", "estimate: pulse starts at t = 0")},
        "frames": {k: q(0.0, "deg", "estimate: aligned with the sled at t = 0")
                   for k in ("t1_accelerometer", "t1_anatomical", "head")},
        "simulation": {"duration": q(300.0, "ms", "estimate: loading, head-restraint contact and rebound (as the shipped seats)"),
                       "dt": q(0.1, "ms", "estimate: as the shipped seats (< 1 % peak change on halving)"),
                       "output_interval": q(0.1, "ms", "estimate: 10 kHz output (CFC 1000 needs >= 10 kHz)"),
                       "integrator": "euler"},
    }


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{ " + ", ".join(f"{k} = {toml_value(x)}" for k, x in v.items()) + " }"


def write_seat(folder: Path, drawing: dict | None = None, curves: dict | None = None) -> Path:
    """Write my_seat.toml and my_seat_curves/*.csv into ``folder`` (default: this page's
    DRAWING and CURVES); return the TOML path."""
    (folder / "my_seat_curves").mkdir(parents=True, exist_ok=True)
    for name, (xcol, ycol, source, loading, unloading) in (curves or CURVES).items():
        rows = [f"# {name}: {source}", f"branch,{xcol},{ycol}"]
        rows += [f"loading,{x:g},{y:g}" for x, y in loading] + [f"unloading,{x:g},{y:g}" for x, y in unloading]
        (folder / "my_seat_curves" / f"{name}.csv").write_text("\n".join(rows) + "\n", encoding="utf-8")
    lines = ["# tutorial 1 (docs/tutorials/my_seat.md): written by docs/tutorials/my_seat.py from its DRAWING and CURVES"]
    for table, body in seat_file(drawing, curves).items():
        lines.append(f"\n[{table}]")
        lines += [f"{k} = {toml_value(v)}" for k, v in body.items()]
    path = folder / "my_seat.toml"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def figure(size_in: tuple[float, float]):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=size_in, dpi=100)
    FigureCanvasAgg(fig)
    return fig


def draw_curves(path: Path) -> None:
    fig = figure((9.0, 6.0))
    for i, (name, (xcol, ycol, _src, loading, unloading)) in enumerate(CURVES.items()):
        ax = fig.add_subplot(2, 2, i + 1)
        for rows, style, label in ((loading, "o-", "loading"), (unloading, "s--", "unloading")):
            ax.plot([r[0] for r in rows], [r[1] for r in rows], style, ms=3, label=label)
        xn, xu = xcol.rsplit("_", 1)
        yn, yu = ycol.rsplit("_", 1)
        ax.set_xlabel(f"{xn} [{xu}]")
        ax.set_ylabel(f"{yn} [{yu.replace('*', ' ')}]")
        ax.set_title(f"{name}.csv", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("The lab curves of tutorial 1 (estimates standing in for measurements)", fontsize=10)
    fig.subplots_adjust(left=0.09, right=0.98, top=0.9, bottom=0.09, hspace=0.45, wspace=0.3)
    fig.savefig(path)


def main() -> None:
    import argparse

    keep = argparse.ArgumentParser(add_help=False)
    keep.add_argument("--keep", type=Path, default=None)
    extra, rest = keep.parse_known_args()
    sys.argv = [sys.argv[0], *rest]
    args = arguments("my_seat", __doc__)

    import bmh
    import bmh.criteria as crit
    from bmh.errors import ModelDefinitionError
    from bmh.protocols import run_protocol

    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        # 1-2. the seat file and its curve files, from the dictionaries above
        print("the drawing (SAE x forward, z down; mm from the H-point):")
        for name, (value, unit, _src) in DRAWING.items():
            print(f"  {name:<17} {value!s:>16} {unit}")
        print("the lab curves (loading branch, its last point; unloading to its residual deflection):")
        for name, (xcol, ycol, _src, loading, unloading) in CURVES.items():
            print(f"  {name:<13} {len(loading):>2} + {len(unloading)} points, {ycol} {loading[-1][1]:g} at {xcol} "
                  f"{loading[-1][0]:g}, residual {unloading[-1][0]:g}")
        seat = write_seat(work / "seat")
        print(f"wrote {seat.name} ({len(seat_file())} tables) and {len(CURVES)} curve files")
        draw_curves(args.out / "curves.png")

        # 3. check it: load it as a run would (bmh model show --env my_seat.toml prints this table)
        _model, env = bmh.load_case("bmh50m", seat)
        counts: dict[str, int] = {}
        for p in env.parameters:
            counts[p.source_class] = counts.get(p.source_class, 0) + 1
        print(f"seat loads: {len(env.parameters)} parameters (" + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())) + ")")
        for p in env.parameters:
            if p.path.startswith(("seat.bodies.seat_back.damping", "seat.bodies.seat_back.inertia", "seat.surfaces.cushion.normal")):
                print(f"  {p.path} = {p.value:g} {p.unit}  ({p.source[:60]}...)")
        #    once on purpose: a lab file whose unloading record stops before the force is back to 0
        bad = dict(CURVES)
        xcol, ycol, src, loading, unloading = CURVES["recliner"]
        bad["recliner"] = (xcol, ycol, src, loading, unloading[:-1])
        write_seat(work / "bad", curves=bad)
        try:
            bmh.load_case("bmh50m", work / "bad" / "my_seat.toml")
        except ModelDefinitionError as e:
            print(f"a malformed curve is refused: {e}")

        # 4-5. seat the occupant and run the Euro NCAP whiplash protocol (both pulses)
        overrides = {"simulation.duration": 150.0} if args.smoke else {}
        res = run_protocol("euroncap-whiplash", environment=seat, model="bmh50m", overrides=overrides,
                           out_dir=work / "protocol")
        summary = json.loads((work / "protocol" / "mid" / "summary.json").read_text(encoding="utf-8"))
        s = summary["seat"]
        print(f"seated ({s['seating_rule']} rule, hips relaxed: {s['hips_relaxed']}): recline {s['recline_deg']:.1f} deg "
              f"(pelvis {s['pelvis_turn_deg']:.1f}, spine {s['spine_recline_deg']:.1f}), thigh turn {s['thigh_turn_deg']:.1f} deg")
        print(f"seat at t = 0: H-point x {s['h_point_xz_mm'][0]:.1f} z {s['h_point_xz_mm'][1]:.1f} mm, back {s['back_angle_deg']:.1f} deg, "
              f"cushion {s['cushion_angle_deg']:.1f} deg, torso {s['torso_angle_deg']:.1f} deg")
        print(f"head restraint at t = 0: backset {s['backset_mm']:.1f} mm, height {s['height_mm']:.1f} mm")
        print("loaded contacts: " + ", ".join(k for k, v in s["contacts"].items() if v))

        sc = res.score
        for key, p in sc["pulses"].items():
            c = p["criteria"]
            win = p["head_restraint_contact"]
            print(f"{key}: {p['points']:.2f} / {p['max_points']:g} points, capped by: {', '.join(p['capped_by']) or 'none'}")
            for name in ("NIC", "upper_neck_fx_pos", "upper_neck_fz", "t1_accel_x", "t_hrc_start", "lower_neck_fx_abs",
                         "lower_neck_my_ext"):
                if name in c:
                    e = c[name]
                    lim = " / ".join("-" if e.get(k) is None else f"{e[k]:g}" for k in ("hpl", "lpl", "capping_limit"))
                    print(f"  {name} [{e['unit']}]: {e['value']:g} ({e['colour']}{', at its capping limit' if e['capped'] else ''}; "
                          f"HPL / LPL / capping {lim})")
            print(f"  head-restraint contact {win['start_s'] * 1e3:.1f}-{win['end_s'] * 1e3:.1f} ms, "
                  f"seat back peak {p['seatback_rotation_max_deg']:.1f} deg")
            for a in p["end_stop_artefacts"]:
                print(f"  possible model artefact: {a['criterion']} peaks at {a['t_s'] * 1e3:.1f} ms, {a['dt_ms']:+.1f} ms from "
                      f"the {a['joint']} reaching its {a['side']} end stop ({a['engagement_start_s'] * 1e3:.1f} ms)")
            if p["end_stop_artefacts"]:
                # how large is NIC before that stop? the protocol's own NIC call, its window ending
                # 5 ms before the first flagged limb stop instead of at T-HRC(end)
                ds = res.responses[key]
                t_stop = min(a["engagement_start_s"] for a in p["end_stop_artefacts"])
                cfc = crit.CFC_CHOICE["t1_accel_x_m_s2"]
                args_nic = (ds["time_s"].values, ds["head_accel_x_m_s2"].values, ds["t1_accel_x_m_s2"].values)
                full = crit.nic(*args_nic, t_end_s=win["end_s"], cfc=cfc)
                early = crit.nic(*args_nic, t_end_s=t_stop - 0.005, cfc=cfc)
                print(f"  NIC up to T-HRC(end) {full.value:.2f} m^2/s^2 at {full.t_s * 1e3:.1f} ms (as scored); up to "
                      f"{(t_stop - 0.005) * 1e3:.1f} ms, 5 ms before the first flagged limb stop: "
                      f"{early.value:.2f} m^2/s^2 at {early.t_s * 1e3:.1f} ms")
        g = sc["geometry"]
        print(f"static geometry: {g['points']:.2f} / {g['max_points']:g} points (backset {g['backset_mm']:.1f} mm, "
              f"effective height {g['effective_height_mm']:.1f} mm)")
        for name, e in g["seats"]["driver"]["criteria"].items():
            print(f"  driver {name} [{e['unit']}]: {e['value']:g} ({e['colour']}, {e['score_pct']:g} %; HPL {e['hpl']:g}, LPL {e['lpl']:g})")
        print(f"total: {sc['total']['points']:.2f} / {sc['total']['max_points']:g} points "
              f"(not assessed: {', '.join(sc['total']['not_assessed'])})")

        # 6. the report: its notice of possible model artefacts, and its figures
        page = (work / "protocol" / "report.html").read_text(encoding="utf-8")
        m = re.search(r"Possible model artefacts(.*?)</(?:p|ul|div)>", page, flags=re.S)
        print("report notice: " + (re.sub(r"\s+", " ", re.sub(r"<[^>]+>", " ", m.group(0))).strip() if m else
                                    "no possible model artefacts"))
        for alt, data in re.findall(r'<img alt="(time histories [a-z]+)" src="data:image/png;base64,([^"]+)"', page):
            (args.out / (alt.replace(" ", "_") + ".png")).write_bytes(base64.b64decode(data))
        shutil.copyfile(work / "protocol" / "mid" / "motion.png", args.out / "motion_mid.png")
        if extra.keep is not None:
            shutil.copytree(work / "seat", extra.keep, dirs_exist_ok=True)
            shutil.copytree(work / "protocol", extra.keep / "protocol", dirs_exist_ok=True)
    print(f"wrote {', '.join(sorted(f.name for f in args.out.iterdir()))} into {args.out}")


if __name__ == "__main__":
    main()
