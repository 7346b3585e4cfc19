"""Edit parameter entries of bmh TOML data files in place, keeping comments and layout.

The data files document themselves with comments next to each entry, so a rewrite must
change only the edited fields. ``tomllib`` reads but cannot write; ``tomlkit`` is a
round-trip TOML library (it keeps comments, order and the text of every untouched value),
used here for the calibrated output files (:mod:`bmh.calibration.calibrate`) and the
geometry tool (``tools/estimate_geometry.py``).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import tomlkit
from tomlkit.items import InlineTable, Item, Table

__all__ = ["literal", "set_entries"]


def literal(text: str) -> Item:
    """A TOML value written exactly as ``text`` (e.g. ``"1.34334e+06"``, ``"[1.0, 2.0]"``)."""
    return tomlkit.parse(f"v = {text}\n")["v"]


def _entry(doc: Any, path: str) -> InlineTable | Table | None:
    node = doc
    for key in path.split("."):
        if not isinstance(node, (Mapping, Table, InlineTable)) or key not in node:
            return None
        node = node[key]
    if isinstance(node, (InlineTable, Table)) and "value" in node:
        return node
    return None


def set_entries(text: str, edits: Mapping[str, Mapping[str, Any]]) -> tuple[str, list[str]]:
    """Set fields of ``{ value, unit, source }`` entries by dotted path.

    ``edits`` maps a path (``joints.t3.stiffness``) to the fields to set, e.g.
    ``{"value": literal("600"), "source": "calibrated: ..."}``; a callable field value is
    called with the entry's current value of that field (``lambda old: f"... {old}"``).
    Returns the new text and the paths that are not entries of the file (in the order
    given); everything else -- comments, blank lines, other fields -- is kept as written.
    """
    doc = tomlkit.parse(text)
    missing = []
    for path, fields in edits.items():
        entry = _entry(doc, path)
        if entry is None:
            missing.append(path)
            continue
        for k, v in fields.items():
            entry[k] = v(entry.get(k)) if callable(v) else v
    return tomlkit.dumps(doc), missing
