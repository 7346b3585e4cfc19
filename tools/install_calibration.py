"""Install a finished `bmh calibrate` folder as the shipped bmh50m / jari files.

    python tools/install_calibration.py CAL_DIR [--dry-run]
    python tools/install_calibration.py CAL_DIR --as-paper [--dry-run]

``--as-paper``: the folder of ``bmh calibrate himmetoglu2009_paper`` (occupant parameters only,
in the shipped jari seat) becomes ``src/bmh/data/models/bmh50m_paper.toml`` (``[meta] name``
bmh50m_paper) and ``bmh50m_paper_calibration.json``; the seat files are not touched.

Copies ``CAL_DIR/<model>_calibrated.toml`` to ``src/bmh/data/models/bmh50m.toml`` and
``CAL_DIR/<environment>_calibrated.toml`` to ``src/bmh/data/environments/jari_rigid_seat.toml``
with the shipped ``[meta] name`` (bmh50m, jari_rigid_seat) and a description naming the
targets, the starting files and the objective, and ``CAL_DIR/calibration.json`` to
``src/bmh/data/models/bmh50m_calibration.json``. Then rerun ``python tools/derive_models.py
--write`` and ``bmh scale bmh50m --to {05f,50f,95m} ...`` (docs/calibration.md): the tests
``test_derived_models`` and ``test_builtin_files_are_what_the_command_writes`` fail until
the derived files match.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))

from bmh.calibration.calibrate import set_meta  # noqa: E402  (the same meta rewrite bmh calibrate uses)

DATA = ROOT / "src" / "bmh" / "data"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cal_dir", type=Path)
    ap.add_argument("--dry-run", action="store_true")
    ap.add_argument("--as-paper", action="store_true", help="install the model only, as bmh50m_paper")
    a = ap.parse_args(argv)
    rec_path = a.cal_dir / "calibration.json"
    if not rec_path.is_file():
        sys.exit(f"install_calibration: {rec_path}: not found; expected the folder of a finished `bmh calibrate`")
    rec = json.loads(rec_path.read_text())
    mfile = next(f for f in rec["files"] if f.endswith(".toml") and "calibrated" in f and "bmh" in f)
    efile = next(f for f in rec["files"] if f.endswith(".toml") and f != mfile)
    how = (f"calibrated by `bmh calibrate {rec['targets']}` from {rec['model']} / {rec['environment']} "
           f"(objective {rec['initial_objective']:.4g} -> {rec['objective']:.4g} after {rec['evaluations']} evaluations)")
    jobs = [
        (a.cal_dir / mfile, DATA / "models" / "bmh50m.toml", "bmh50m",
         f"BMH model, 50th-percentile male, sagittal plane -- {how}"),
        (a.cal_dir / efile, DATA / "environments" / "jari_rigid_seat.toml", "jari_rigid_seat",
         f"JARI rigid-seat sled test, no head restraint, no belt -- seat and pulse parameters {how}"),
    ]
    stem = "bmh50m"
    if a.as_paper:
        if rec["targets"] != "himmetoglu2009_paper":
            sys.exit(f"install_calibration: --as-paper expects a calibration of himmetoglu2009_paper, "
                     f"not {rec['targets']!r}")
        stem = "bmh50m_paper"
        jobs = [(a.cal_dir / mfile, DATA / "models" / "bmh50m_paper.toml", "bmh50m_paper",
                 f"The seed paper's BMH model (paper damping, every paper target, no physiological bounds; "
                 f"for reproducing the paper, not for seats: docs/calibration.md) -- {how}")]
    header = (f"# {'The paper-faithful model' if a.as_paper else 'The shipped model'}: {how}\n"
              f"# (written by tools/install_calibration.py from the calibration folder; the calibrated values are\n"
              f"# marked 'calibrated: {rec['targets']}', every other value is the starting file's)\n\n")
    for src, dst, name, desc in jobs:
        text = set_meta(src.read_text(), name, desc)
        # the starting file's own preamble (e.g. "Physiological first estimate ... not calibrated")
        # describes the start, not the result: replaced by the header above
        first, _sep, rest = text.partition("\n\n")
        if first.startswith("#") and "first estimate" in first.lower() and not dst.name.startswith("jari"):
            text = rest
        text = header + text
        if dst.name == "jari_rigid_seat.toml" and "\n[seating]\n" not in text:
            text = _with_seating(text)
        print(f"{src} -> {dst} ({name})")
        if not a.dry_run:
            dst.write_text(text)
    print(f"{a.cal_dir / 'calibration.json'} -> {DATA / 'models' / f'{stem}_calibration.json'}")
    if not a.dry_run:
        shutil.copyfile(a.cal_dir / "calibration.json", DATA / "models" / f"{stem}_calibration.json")
    return 0


def _with_seating(text: str) -> str:
    """The JARI seat with its ``[seating]`` table (docs/model.md, "Seating"): the posture was
    calibrated at the calibrated seat-back and seat-pan angles, so those are the set-up angles
    (DERIVED from the file's own planes); inserted before ``[posture]``."""
    import tomllib

    planes = tomllib.loads(text)["seat"]["planes"]
    back = planes["seat_back"]["normal_angle"]["value"]
    cushion = round(planes["seat_pan"]["normal_angle"]["value"] - 90.0, 9)
    table = ("[seating]\n"
             f'back_angle = {{ value = {back}, unit = "deg", source = "DERIVED: this file\'s seat.planes.seat_back.normal_angle '
             '(the adjustment the posture and the calibration were set up at)" }\n'
             f'cushion_angle = {{ value = {cushion}, unit = "deg", source = "DERIVED: this file\'s seat.planes.seat_pan.normal_angle '
             '- 90 deg (cushion from horizontal, + front up)" }\n\n')
    if "\n[posture]\n" not in text:
        sys.exit("install_calibration: the environment has no [posture] table to put [seating] before")
    return text.replace("\n[posture]\n", "\n" + table + "[posture]\n", 1)


if __name__ == "__main__":
    raise SystemExit(main())
