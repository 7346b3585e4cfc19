"""What the tutorial scripts share: their command line (``--out``, ``--smoke``)."""

from __future__ import annotations

import argparse
from pathlib import Path

HERE = Path(__file__).resolve().parent


def arguments(name: str, doc: str | None) -> argparse.Namespace:
    """``--out DIR`` (default: this tutorial's figures, docs/tutorials/img/<name>) and
    ``--smoke`` (the smallest run that goes through every step: CI)."""
    p = argparse.ArgumentParser(description=(doc or "").strip().splitlines()[0])
    p.add_argument("--out", type=Path, default=HERE / "img" / name,
                   help=f"folder for the figures (default: docs/tutorials/img/{name}, the ones the page shows)")
    p.add_argument("--smoke", action="store_true", help="smallest size (CI): fewer runs, same steps")
    args = p.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    return args
