"""Designs of experiments on the unit cube of the factors.

Each sampled design returns points ``u`` in ``[0, 1]^k`` (one row per run) that
:mod:`bmh.study.study` maps onto the factors' ranges or levels. The samplers are the
libraries': Latin hypercube, Sobol' and Halton from :mod:`scipy.stats.qmc`, Morris and
Saltelli from SALib; the full factorial is :func:`itertools.product` of level indices.
CMA-ES (the ``cma`` package) is not a fixed design: :mod:`bmh.study.study` asks it for
generations.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from bmh.errors import InputError

SAMPLED = ("lhs", "sobol", "halton", "morris", "saltelli", "full_factorial")
METHODS = (*SAMPLED, "cmaes")

#: design keys allowed per method (besides "method")
KEYS: dict[str, set[str]] = {
    "lhs": {"runs"},
    "sobol": {"runs", "scramble"},
    "halton": {"runs", "scramble"},
    "full_factorial": {"levels"},
    "morris": {"trajectories", "num_levels"},
    "saltelli": {"base_samples", "second_order"},
    "cmaes": {"objective", "minimize", "constraints", "max_evaluations", "popsize", "sigma0", "penalty"},
}


def _int(d: Mapping[str, Any], key: str, default: int | None, lo: int) -> int:
    v = d.get(key, default)
    if v is None:
        raise InputError(f"design.{key}: missing, expected an integer >= {lo}")
    if isinstance(v, bool) or not isinstance(v, int) or v < lo:
        raise InputError(f"design.{key}: {v!r}, expected an integer >= {lo}")
    return v


def check_design(design: Mapping[str, Any], n_factors: int) -> dict[str, Any]:
    """Validate a ``[design]`` table; returns it with defaults filled in."""
    method = design.get("method")
    if method not in METHODS:
        raise InputError(f"design.method: {method!r}, expected one of {list(METHODS)}")
    unknown = sorted(set(design) - KEYS[method] - {"method"})
    if unknown:
        raise InputError(f"design.{unknown[0]}: unknown key for method {method!r}, expected one of {sorted(KEYS[method])}")
    d = dict(design)
    if method in ("lhs", "sobol", "halton"):
        d["runs"] = _int(design, "runs", None, 0)
        if d["runs"] == 0:
            raise InputError("design.runs: 0, the study has no runs (expected an integer >= 1)")
        if method != "lhs":
            d["scramble"] = bool(design.get("scramble", True))
    elif method == "morris":
        d["trajectories"] = _int(design, "trajectories", 10, 2)
        d["num_levels"] = _int(design, "num_levels", 4, 2)
        if d["num_levels"] % 2:
            raise InputError(f"design.num_levels: {d['num_levels']}, expected an even integer >= 2")
    elif method == "saltelli":
        d["base_samples"] = _int(design, "base_samples", 64, 1)
        n = d["base_samples"]
        if n & (n - 1):
            raise InputError(f"design.base_samples: {n}, expected a power of 2 (Sobol' sequence)")
        d["second_order"] = bool(design.get("second_order", False))
    elif method == "full_factorial":
        if "levels" in design:
            d["levels"] = _int(design, "levels", None, 1)
    elif method == "cmaes":
        obj = design.get("objective")
        if not isinstance(obj, str) or not obj:
            raise InputError(f"design.objective: {obj!r}, expected the name of a kept response")
        d["minimize"] = bool(design.get("minimize", True))
        d["max_evaluations"] = _int(design, "max_evaluations", None, 1)
        d["popsize"] = _int(design, "popsize", 4 + int(3 * np.log(max(n_factors, 1))), 2)
        sig = design.get("sigma0", 0.25)
        if isinstance(sig, bool) or not isinstance(sig, (int, float)) or not 0 < sig <= 1:
            raise InputError(f"design.sigma0: {sig!r}, expected 0 < sigma0 <= 1 (on the unit cube)")
        d["sigma0"] = float(sig)
        cons = design.get("constraints", [])
        if not isinstance(cons, list) or not all(isinstance(c, str) for c in cons):
            raise InputError(f"design.constraints: {cons!r}, expected a list like [\"NAME <= 60\"]")
        d["constraints"] = [parse_constraint(c) for c in cons]
        pen = design.get("penalty", 1e3)
        if isinstance(pen, bool) or not isinstance(pen, (int, float)) or not pen > 0:
            raise InputError(f"design.penalty: {pen!r}, expected a number > 0")
        d["penalty"] = float(pen)
    return d


def parse_constraint(text: str) -> tuple[str, str, float]:
    """``"peaks.head_rel_t1_rot_deg.max <= 60"`` -> (response, op, bound)."""
    for op in ("<=", ">="):
        if op in text:
            name, _, rhs = text.partition(op)
            try:
                bound = float(rhs)
            except ValueError:
                break
            if name.strip():
                return name.strip(), op, bound
    raise InputError(f"design.constraints: {text!r}, expected 'RESPONSE <= NUMBER' or 'RESPONSE >= NUMBER'")


def sample(design: Mapping[str, Any], n_levels: Sequence[int | None], seed: int) -> np.ndarray:
    """The unit-cube points of a sampled design (rows = runs, columns = factors).

    ``n_levels[i]``: the number of levels of a levels factor, or None for a range factor
    (full factorial: the design's ``levels`` count for range factors).
    """
    k = len(n_levels)
    method = design["method"]
    if method == "lhs":
        from scipy.stats import qmc

        return qmc.LatinHypercube(d=k, seed=np.random.default_rng(seed)).random(design["runs"])
    if method == "sobol":
        from scipy.stats import qmc

        return qmc.Sobol(d=k, scramble=bool(design.get("scramble", True)), seed=np.random.default_rng(seed)).random(design["runs"])
    if method == "halton":
        from scipy.stats import qmc

        return qmc.Halton(d=k, scramble=bool(design.get("scramble", True)), seed=np.random.default_rng(seed)).random(design["runs"])
    if method == "morris":
        from SALib.sample import morris

        return morris.sample(unit_problem(k), design["trajectories"], num_levels=design["num_levels"], seed=seed)
    if method == "saltelli":
        from SALib.sample import sobol

        return sobol.sample(unit_problem(k), design["base_samples"], calc_second_order=design["second_order"],
                            scramble=True, seed=seed)
    if method == "full_factorial":
        counts, is_level = [], []
        for i, n in enumerate(n_levels):
            is_level.append(n is not None)
            if n is None:
                n = design.get("levels")
                if n is None:
                    raise InputError(f"factors[{i}]: a range factor in a full factorial needs design.levels "
                                     "(points per range) or a list of levels")
            counts.append(n)
        pts = []
        for idx in itertools.product(*[range(n) for n in counts]):
            # a levels factor: the middle of its level's cell; a range factor: the range
            # split into n points, ends included
            pts.append([(j + 0.5) / n if lev else (j / (n - 1) if n > 1 else 0.5)
                        for j, n, lev in zip(idx, counts, is_level)])
        return np.array(pts, dtype=float).reshape(-1, k)
    raise InputError(f"design.method {method!r}: not a sampled design")


def unit_problem(k: int) -> dict[str, Any]:
    return {"num_vars": k, "names": [f"x{i}" for i in range(k)], "bounds": [[0.0, 1.0]] * k}


def design_points(spec: Any) -> np.ndarray:
    """Unit-cube points of a sampled design (rows = runs) of a study spec
    (:class:`bmh.study.study.StudySpec`)."""
    return sample(spec.design, [len(f.levels) if f.levels is not None else None for f in spec.factors], spec.seed)
