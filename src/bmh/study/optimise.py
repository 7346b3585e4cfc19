"""The one journaled optimisation loop of bmh: CMA-ES (the ``cma`` package) on the unit cube,
used by design studies (``design.method = "cmaes"``) and by the calibration.

The loop asks a generation, cuts the last one to the budget (a cut generation is evaluated
and journaled but not told: CMA-ES needs whole generations), and stops at the budget or at
CMA-ES's own stopping rules. What an evaluation is -- and how it is journaled -- is the
caller's: ``evaluate(generation, points)`` returns one objective per point. A resumed run
replays journaled points through :func:`replayed` (the same ask sequence from the same seed
gives the same points; a point is taken from the journal only if it matches).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["cmaes", "replayed"]


def cmaes(x0: Sequence[float], sigma0: float, *, seed: int, popsize: int, budget: int,
          evaluate: Callable[[int, list[np.ndarray]], Sequence[float]],
          options: Mapping[str, Any] | None = None) -> int:
    """Minimise with CMA-ES in [0, 1]^k from ``x0`` (step ``sigma0``) for at most ``budget``
    evaluations; ``evaluate(generation, points)`` gives the objectives of a generation's
    points (its first ``n`` points when cut). Returns the number of evaluations made.
    ``options``: more ``cma`` options (e.g. ``maxfevals``)."""
    import cma

    es = cma.CMAEvolutionStrategy(list(x0), sigma0, {"bounds": [0.0, 1.0], "seed": seed, "popsize": popsize,
                                                     "verbose": -9, **dict(options or {})})
    n_done, gen = 0, 0
    while n_done < budget and not es.stop():
        X = es.ask()
        n = min(len(X), budget - n_done)  # the last generation is cut to the budget
        F = [float(f) for f in evaluate(gen, [np.asarray(x) for x in X[:n]])]
        if n == len(X):
            es.tell(X, F)
        n_done += n
        gen += 1
    return n_done


def replayed(done: Mapping[Any, Mapping[str, Any]], key: Any, x: np.ndarray) -> Mapping[str, Any] | None:
    """The journal's record of the point ``key`` if it was evaluated at ``x`` (to 1e-12 on
    the unit cube), else None (to be computed)."""
    rec = done.get(key)
    if rec is not None and np.allclose(rec["u"], x, rtol=0, atol=1e-12):
        return rec
    return None
