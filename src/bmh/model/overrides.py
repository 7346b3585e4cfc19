"""``--set KEY=VALUE`` overrides, applied to the raw TOML before validation (so an override
is validated exactly like a value in the file)."""

from __future__ import annotations

import copy
from collections.abc import Mapping
from typing import Any

from bmh.model.quantities import _err


def apply_overrides(
    raw: dict[str, Any], overrides: Mapping[str, Any], *, what: str
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Apply ``{path: value}`` overrides to a raw TOML dict.

    A path names a parameter (``joints.t3.stiffness``: its ``value`` is replaced, in the
    file's unit, and its source becomes ``user: --set``) or a plain entry
    (``simulation.integrator``). Returns (new raw dict, overrides not found in it).
    """
    out = copy.deepcopy(raw)
    rest: dict[str, Any] = {}
    for path, value in overrides.items():
        if type(value).__module__ == "numpy":  # np.float64(600.0) -> 600.0: plain values in messages and files
            value = value.tolist()
        keys = path.split(".")
        node: Any = out
        ok = True
        for k in keys[:-1]:
            if isinstance(node, Mapping) and k in node:
                node = node[k]
            else:
                ok = False
                break
        if not ok or not isinstance(node, dict) or keys[-1] not in node:
            rest[path] = value
            continue
        target = node[keys[-1]]
        if isinstance(target, dict) and "value" in target:
            target["value"] = value
            target["source"] = f"user: --set {path}={value!r} (was {target.get('source', '')})"
        elif isinstance(target, dict):
            raise _err(path, f"is a table in the {what} file; name a parameter inside it")
        else:
            node[keys[-1]] = value
            if keys[-1] in ("value", "unit") and "value" in node and isinstance(node.get("source"), str):
                # --set joints.t3.stiffness.unit=...: the provenance follows the change
                node["source"] = f"user: --set {path}={value!r} (was {node['source']})"
    return out, rest


