"""Morris elementary-effects screening of model parameters (SALib).

The parameters are :class:`bmh.calibration.calibrate.ParamDef` objects: each has
physiological bounds in its model or environment file and maps the unit interval onto
them (``ParamDef.value``, log scale for bounds spanning a factor of 10 or more). The
Morris design is built on the unit cube ``[0, 1]^k`` with :func:`SALib.sample.morris.sample`;
every design point is one model run (``simulate(..., criteria=False)``) submitted through
the one executor interface (:func:`bmh.study.make_executor`), and the elementary effects are
evaluated with :func:`SALib.analyze.morris.analyze`.

Units of the indices: an elementary effect is ``(y(u + delta e_i) - y(u)) / delta`` with
``delta`` a step of the unit cube, so ``mu_star``, ``sigma`` and ``mu_star_conf`` are in the
output's unit per *full bounds range* of the parameter (per full log range for a log-scaled
parameter): ``mu_star = 3 deg`` means that moving the parameter across its bounds changes
the output by about 3 deg on average.

Equilibrium by continuation: a run whose initial equilibrium on the seat is not found from
the solver's fixed starts (:func:`bmh.core.assemble.equilibrate`) is run again with the
balance followed from the shipped case: the parameters move from their shipped values to
the design point in :data:`CONTINUATION_STEPS` steps, each solve starting from the last
balance. Why: the seated balance is a root of a non-smooth residual (contacts that touch
or lift off, saturated friction), and from the fixed starts the solver stalls at a kink or
lands on a nonsense root (e.g. the thighs turned 98 deg) although a seated balance exists
-- measured on the default screen of bmh50m in JARI (10 trajectories, seed 1): 74 of 390
runs failed so, e.g. the seat back at 25 deg alone (balance by continuation: 13 mm forward,
9 mm down, 1.9 deg), while 15, 20 and 30 deg solve directly. The other runs are untouched
(each equals ``simulate(model, environment, overrides=...)``); the retried ones are
counted (``failed.continued``) and listed (``continued``). The default screen then has 5
failed runs (measured), all at one design point where six contact and seat parameters sit
at or near their bounds together (torso loading_linear 2e6 Pa/m, its upper bound, with
loading_quadratic 1e6 Pa/m^2; buttock loading_quadratic 2e8 Pa/m^2, its upper bound; the
seat pan at 95 deg, its lower bound; the back at 25 deg; torso friction 0.43): along the
continuation the thighs lift off the pan (thigh-on-pan force 6 N at 70 % of the way, 0 from
77 %) and beyond 82.5 % no balance is left within the seated limits (the only root turns
the thigh by -257 deg); with any one of the six back at its shipped value the balance is
found. A corner of the joint range, not of any one parameter's range: no bound is narrowed.

Failed runs: a run that fails numerically (:class:`bmh.errors.SimulationError`) or whose
parameter combination the loader rejects (another :class:`bmh.errors.BmhError`, e.g.
sampled damping times out of order ``t1 <= t2 <= t3 <= t4``), and a run that does not
produce an output (e.g. the pelvis never leaves the seat back), give no value. Such
missing values are replaced by the mean of that output over the runs that produced it,
which pulls the affected elementary effects towards zero; the counts are returned
(``failed``, ``missing``) and must be read with the indices.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from concurrent.futures import Executor
from pathlib import Path
from typing import Any

import numpy as np

from bmh.errors import BmhError, InputError
from bmh.study.params import ParamDef

__all__ = ["morris_screening", "param_label", "write_morris_chart"]

_MAX_MESSAGES = 3  # distinct failure messages kept per kind
#: steps of the equilibrium continuation from the shipped case (module docstring)
CONTINUATION_STEPS = 10
_EQUILIBRIUM_FAILED = "initial equilibrium on the seat not found"


def param_label(paths: Sequence[str]) -> str:
    """A short unique name for a parameter made of one or more TOML paths.

    Parameters
    ----------
    paths : sequence of str
        The paths sharing one value, e.g. ``("joints.t3.damping_t1", "joints.t5.damping_t1")``.

    Returns
    -------
    str
        The path itself for one path; for paths that differ in one dotted segment only,
        that segment as a set, e.g. ``"joints.{t3,t5}.damping_t1"``; otherwise the paths
        joined by ``"+"``.
    """
    paths = list(paths)
    if len(paths) == 1:
        return paths[0]
    parts = [p.split(".") for p in paths]
    n = len(parts[0])
    if all(len(p) == n for p in parts):
        differ = [i for i in range(n) if len({p[i] for p in parts}) > 1]
        if len(differ) == 1:
            i = differ[0]
            seg = "{" + ",".join(p[i] for p in parts) + "}"
            return ".".join([*parts[0][:i], seg, *parts[0][i + 1:]])
    return "+".join(paths)


def _check_args(parameters: Sequence[ParamDef], outputs: Sequence[str], trajectories: int, levels: int) -> None:
    if not parameters:
        raise InputError("morris_screening: no parameters to screen")
    if not outputs:
        raise InputError("morris_screening: no outputs to screen")
    for p in parameters:
        if not isinstance(p, ParamDef):
            raise InputError(f"morris_screening: parameter {p!r}, expected a ParamDef (bmh.calibration.calibrate.parameter_defs)")
    labels = [param_label(p.paths) for p in parameters]
    if len(set(labels)) != len(labels):
        dup = sorted({x for x in labels if labels.count(x) > 1})[0]
        raise InputError(f"morris_screening: parameter {dup!r} given twice")
    if isinstance(trajectories, bool) or not isinstance(trajectories, int) or trajectories < 2:
        raise InputError(f"morris_screening: trajectories {trajectories!r}, expected an integer >= 2")
    if isinstance(levels, bool) or not isinstance(levels, int) or levels < 2 or levels % 2:
        raise InputError(f"morris_screening: levels {levels!r}, expected an even integer >= 2")


def _steps(X: np.ndarray, k: int) -> list[tuple[int, int, int]]:
    """The elementary-effect steps of a Morris design: (row a, row b, parameter index)."""
    out = []
    for base in range(0, X.shape[0], k + 1):
        for s in range(k):
            a, b = base + s, base + s + 1
            out.append((a, b, int(np.argmax(np.abs(X[b] - X[a])))))
    return out


def morris_screening(
    parameters: list[ParamDef],
    outputs: list[str],
    *,
    model: str | Path = "bmh50m",
    environment: str | Path = "jari",
    trajectories: int = 10,
    levels: int = 4,
    seed: int = 1,
    executor: Executor | None = None,
    overrides: Mapping[str, float] | None = None,
    pulse_scale: float = 1.0,
    conf_level: float = 0.95,
    num_resamples: int = 100,
) -> dict[str, Any]:
    """Screen ``parameters`` for their influence on ``outputs`` with the Morris method.

    Parameters
    ----------
    parameters : list of ParamDef
        The parameters and their bounds (e.g. :func:`bmh.calibration.calibrate.parameter_defs`).
    outputs : list of str
        Dotted paths into the run summary, e.g. ``"torso_max_rotation_deg.TS1"``,
        ``"events.max_head_retraction_s"``, ``"peaks.t1_x_m.min"``.
    model, environment : str or Path
        Built-in names or TOML paths.
    trajectories : int
        Number of Morris trajectories ``r`` (>= 2); the design has ``r (k + 1)`` runs for
        ``k`` parameters.
    levels : int
        Number of grid levels ``p`` of the unit interval (even); the step is
        ``p / (2 (p - 1))``.
    seed : int
        Seed of the design and of the bootstrap of the confidence intervals.
    executor : concurrent.futures.Executor, optional
        Where the runs go (:func:`bmh.study.make_executor`); default: this process.
    overrides : mapping, optional
        Fixed parameter overrides applied to every run (the sampled values win).
    pulse_scale : float
        Factor on the sled pulse of every run.
    conf_level, num_resamples
        Bootstrap confidence level and resamples of ``mu_star_conf``.

    Returns
    -------
    dict
        ``parameters`` (labels), ``paths``, ``bounds``, ``log_scale``, ``units``,
        ``outputs``, ``trajectories``, ``levels``, ``seed``, ``runs``, ``failed``
        (``count``, ``numerical``, ``invalid``, ``messages``: the first distinct messages
        of each kind; ``continued``: runs whose balance was found by continuation),
        ``continued`` (their run indices), ``missing`` (per output:
        runs without a value, failures included), ``replacement`` (how missing values were
        filled), ``results`` (per output: ``mu_star``, ``mu``, ``sigma``, ``mu_star_conf``
        -- each ``{label: value}`` --, ``valid_effects`` (per parameter, the number of its
        ``trajectories`` elementary effects whose two runs both produced the output; the
        others involve a replaced value) and ``ranking``, labels by decreasing ``mu_star``; or
        ``None`` when no run produced the output), ``ranking`` (labels by decreasing mean
        over the outputs of ``mu_star / max mu_star``), ``index_units``, and the raw
        design: ``samples_u`` (runs x parameters, unit cube), ``values`` (runs x outputs,
        None where missing, before replacement) and ``failures`` (per run: None,
        ``"numerical"`` or ``"invalid"``).

    Raises
    ------
    bmh.errors.InputError
        For an empty parameter or output list, a repeated parameter, or bad
        ``trajectories``/``levels``.
    """
    from SALib.analyze import morris as morris_analyze
    from SALib.sample import morris as morris_sample

    from bmh.case import CaseSpec, get_case, run_chunk
    from bmh.study.engine import chunk_size_for, run_chunks
    from bmh.study.executor import SerialExecutor, worker_count

    parameters = list(parameters)
    outputs = list(outputs)
    _check_args(parameters, outputs, trajectories, levels)
    labels = [param_label(p.paths) for p in parameters]
    problem = {"num_vars": len(parameters), "names": labels, "bounds": [[0.0, 1.0]] * len(parameters)}
    X = morris_sample.sample(problem, trajectories, num_levels=levels, seed=seed)
    base = dict(overrides or {})
    sampled = {path for d in parameters for path in d.paths}

    def point_overrides(u: np.ndarray) -> dict[str, float]:
        out = dict(base)
        for d, ui in zip(parameters, u):
            # clamp: exp(log(upper)) can round to just above the bound, which the loader rejects
            v = min(max(d.value(float(ui)), d.lower), d.upper)
            for path in d.paths:
                out[path] = v
        return out

    ex = executor if executor is not None else SerialExecutor()
    # the study machinery: one parsed case, several runs per task (no warm start: each
    # run equals simulate(model, environment, overrides=...))
    case = CaseSpec(str(model), str(environment), pulse_scale=float(pulse_scale),
                    overrides=tuple(sorted(base.items())), responses=tuple(outputs), warm_start=False)
    try:
        get_case(case)  # the base case must load: one clear error before any run
    except BmhError as exc:
        raise InputError(f"morris_screening: base case: {exc}") from None
    items = [(i, {k: v for k, v in point_overrides(x).items() if k in sampled})
             for i, x in enumerate(X)]
    got: dict[int, dict[str, Any]] = {}

    def on_done(chunk, results):
        for r in results:
            got[r["run"]] = {"values": [r["responses"].get(q) for q in outputs],
                             "failure": r.get("failure") if r["status"] != "ok" else None, "error": r["error"]}

    workers = worker_count(ex)
    run_chunks(ex, run_chunk, case, items, chunk_size=chunk_size_for(len(items), workers), workers=workers,
               on_done=on_done, what="sensitivity screening", journaled=False)
    # runs whose seated balance the solver's fixed starts missed: follow it from the shipped case
    u_base = np.array([p.u(p.initial) for p in parameters])
    continued = []
    for i, x in enumerate(X):
        if got[i]["failure"] == "numerical" and got[i]["error"].startswith(_EQUILIBRIUM_FAILED):
            r = _continued_run(case, u_base, x, point_overrides, sampled, outputs)
            if r is not None:
                got[i] = r
                continued.append(i)
    recs = [got[i] for i in range(len(X))]

    Y = np.array([[np.nan if v is None else float(v) for v in r["values"]] for r in recs], dtype=float).reshape(len(X), len(outputs))
    failures = [r for r in recs if r["failure"] is not None]
    messages: list[str] = []
    for kind in ("numerical", "invalid"):
        seen = [r["error"] for r in failures if r["failure"] == kind]
        messages += list(dict.fromkeys(seen))[:_MAX_MESSAGES]
    missing = {q: int(np.count_nonzero(~np.isfinite(Y[:, j]))) for j, q in enumerate(outputs)}

    steps = _steps(X, len(parameters))
    results: dict[str, Any] = {}
    for j, q in enumerate(outputs):
        y = Y[:, j].copy()
        ok = np.isfinite(y)
        if not ok.any():
            results[q] = None
            continue
        valid = dict.fromkeys(labels, 0)
        for a, b, i in steps:
            if ok[a] and ok[b]:
                valid[labels[i]] += 1
        y[~ok] = float(np.mean(y[ok]))
        si = morris_analyze.analyze(problem, X, y, num_resamples=num_resamples, conf_level=conf_level,
                                    print_to_console=False, num_levels=levels, seed=seed)
        res_q: dict[str, Any] = {key: {lab: float(v) for lab, v in zip(labels, np.asarray(si[key], dtype=float))}
                                 for key in ("mu_star", "mu", "sigma", "mu_star_conf")}
        res_q["valid_effects"] = valid
        res_q["ranking"] = sorted(labels, key=lambda lab: (-res_q["mu_star"][lab], lab))
        results[q] = res_q

    scores = dict.fromkeys(labels, 0.0)
    n_out = 0
    for q in outputs:
        r = results[q]
        if r is None:
            continue
        top = max(r["mu_star"].values())
        if top > 0 and math.isfinite(top):
            n_out += 1
            for lab in labels:
                scores[lab] += r["mu_star"][lab] / top
    ranking = sorted(labels, key=lambda lab: (-scores[lab], lab))

    return {
        "method": "Morris elementary effects on the unit cube of the parameter bounds (SALib)",
        "parameters": labels,
        "paths": [list(p.paths) for p in parameters],
        "bounds": [[p.lower, p.upper] for p in parameters],
        "log_scale": [p.log for p in parameters],
        "units": [p.unit for p in parameters],
        "outputs": outputs,
        "model": str(model),
        "environment": str(environment),
        "pulse_scale": float(pulse_scale),
        "trajectories": trajectories,
        "levels": levels,
        "seed": seed,
        "runs": len(X),
        "failed": {"count": len(failures),
                   "numerical": sum(r["failure"] == "numerical" for r in failures),
                   "invalid": sum(r["failure"] == "invalid" for r in failures),
                   "messages": messages,
                   "continued": len(continued)},
        "continued": continued,
        "missing": missing,
        "replacement": "a missing value (failed run, or the run does not produce the output) is replaced by "
                       "the mean of that output over the runs that produced it",
        "results": results,
        "ranking": ranking,
        "ranking_score": {lab: (scores[lab] / n_out if n_out else 0.0) for lab in labels},
        "index_units": "output unit per full bounds range of the parameter (full log range if log-scaled)",
        "samples_u": X.tolist(),
        "values": [[None if not math.isfinite(v) else float(v) for v in row] for row in Y],
        "failures": [r["failure"] for r in recs],
    }


def _continued_run(case: Any, u_base: np.ndarray, u: np.ndarray, point_overrides: Any, sampled: set[str],
                   outputs: list[str]) -> dict[str, Any] | None:
    """The run at the design point ``u`` with its initial balance followed from the shipped
    parameters ``u_base`` (module docstring); None when the continuation loses the balance
    too (the run stays failed with its first message)."""
    from bmh.case import get_case
    from bmh.core import assemble

    fc = get_case(case)
    x_eq = fc.x_eq.copy()
    try:
        for lam in np.linspace(0.0, 1.0, CONTINUATION_STEPS + 1)[1:-1]:
            ov = {k: v for k, v in point_overrides(u_base + lam * (u - u_base)).items() if k in sampled}
            cm, _, _ = fc.core_model(ov)
            x_eq = assemble.equilibrate(cm, x_eq).x_eq.copy()
        r = fc.simulate({k: v for k, v in point_overrides(u).items() if k in sampled}, x0=x_eq)
    except BmhError:
        return None
    return {"values": [r["responses"].get(q) for q in outputs], "failure": None, "error": None}


def write_morris_chart(result: Mapping[str, Any], path: str | Path, *, top: int = 8) -> Path:
    """Bar chart of ``mu_star`` (with its confidence half-width) per output, one panel each.

    Parameters
    ----------
    result : mapping
        The return value of :func:`morris_screening`.
    path : str or Path
        PNG file to write (overwritten).
    top : int
        Number of parameters shown per output (largest ``mu_star`` first).

    Returns
    -------
    Path
        ``path``.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    outs = [q for q in result["outputs"] if result["results"].get(q) is not None]
    n = max(len(outs), 1)
    ncols = 2 if n > 1 else 1
    nrows = math.ceil(n / ncols)
    k = min(top, len(result["parameters"]))
    fig = Figure(figsize=(6.4 * ncols, 0.32 * k * nrows + 1.0 * nrows + 0.6), dpi=100)
    FigureCanvasAgg(fig)
    for i, q in enumerate(outs):
        r = result["results"][q]
        ax = fig.add_subplot(nrows, ncols, i + 1)
        names = r["ranking"][:k][::-1]
        ax.barh(range(len(names)), [r["mu_star"][m] for m in names],
                xerr=[r["mu_star_conf"][m] for m in names], color="tab:blue", ecolor="0.3", capsize=2)
        ax.set_yticks(range(len(names)))
        ax.set_yticklabels(names, fontsize=7)
        ax.set_title(q, fontsize=9)
        ax.set_xlabel("mu* [output unit per bounds range]", fontsize=8)
        ax.tick_params(axis="x", labelsize=7)
        ax.grid(True, axis="x", linewidth=0.4, color="0.85")
        ax.set_xlim(left=0.0)  # mu* >= 0; the error bar is a half-width, not a negative value
    if not outs:
        ax = fig.add_subplot(1, 1, 1)
        ax.text(0.5, 0.5, "no output was produced by any run", ha="center", va="center")
        ax.set_axis_off()
    fig.suptitle(f"Morris screening: {result['runs']} runs, {result['trajectories']} trajectories, "
                 f"{result['failed']['count']} failed (missing values replaced by the mean)", fontsize=10)
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.45 / fig.get_size_inches()[1]))
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p, format="png")
    return p
