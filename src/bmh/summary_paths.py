"""Dotted paths into a run summary (``summary.json``): lookup and units (one lookup for the
case pipeline, targets, studies and ensembles)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

__all__ = ["lookup", "path_exists", "unit_of"]

_SUFFIX_UNITS = (("_deg", "deg"), ("_kmh", "km/h"), ("_m_s2", "m/s^2"), ("_m_s", "m/s"), ("_nm", "N*m"),
                 ("_n", "N"), ("_kg", "kg"), ("_mm", "mm"), ("_m", "m"), ("_s", "s"), ("_g", "g"))


def _node(summary: Mapping[str, Any], path: str) -> tuple[bool, Any]:
    node: Any = summary
    for k in path.split("."):
        if not isinstance(node, Mapping) or k not in node:
            return False, None
        node = node[k]
    return True, node


def lookup(summary: Mapping[str, Any], path: str) -> float | None:
    """The number at a dotted path of a summary (a criteria entry's ``value``); None if
    absent, null or not a number."""
    ok, node = _node(summary, path)
    if not ok:
        return None
    if isinstance(node, Mapping) and "value" in node:  # criteria entries
        node = node["value"]
    if node is None or isinstance(node, bool) or not isinstance(node, (int, float)):
        return None
    return float(node)


def path_exists(summary: Mapping[str, Any], path: str) -> bool:
    """Whether ``path`` names a number (or a null event / criterion) of the summary."""
    ok, node = _node(summary, path)
    if not ok:
        return False
    if isinstance(node, Mapping):
        return "value" in node
    return node is None or (isinstance(node, (int, float)) and not isinstance(node, bool))


def unit_of(summary: Mapping[str, Any], path: str) -> str:
    """The unit of a summary value: the ``unit`` next to it (peaks, criteria), else the
    unit suffix of its name (``_deg``, ``_s``, ...); "" if none."""
    parts = path.split(".")
    ok, node = _node(summary, path)
    if ok and isinstance(node, Mapping) and isinstance(node.get("unit"), str):
        return node["unit"]
    if len(parts) > 1:
        ok, parent = _node(summary, ".".join(parts[:-1]))
        if ok and isinstance(parent, Mapping) and isinstance(parent.get("unit"), str) and parts[-1] in ("max", "min"):
            return parent["unit"]
        if parts[-1].startswith("t_") and parts[-1].endswith("_s"):
            return "s"
    for name in reversed(parts):
        for suf, unit in _SUFFIX_UNITS:
            if name.endswith(suf):
                return unit
    return ""
