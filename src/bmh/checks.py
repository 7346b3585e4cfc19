"""The checks before a run: the duration, the time options, the rk4 step, the pulse as
the occupant feels it (scaled, signed, overridden), the masses and inertias, the
head-restraint placement. ``force`` runs anyway and returns the refusals it overrode (the
summary's ``warnings``). Used by the case pipeline (:mod:`bmh.case`) before every run."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from bmh.env import pulse as pulse_mod
from bmh.errors import InputError
from bmh.model.spec import EnvironmentSpec, ModelSpec

if TYPE_CHECKING:
    from bmh.core import assemble

__all__ = ["MAX_DURATION_S", "RK4_MAX_DT_S", "check_case_plausible", "check_duration", "check_time_options",
           "rk4_failure_hint"]

#: longest simulated time [s]. estimate: a rear-impact sled test is over in < 0.5 s; each
#: simulated second at the default 0.1 ms output is ~25 MB of files and ~35 s of integration
MAX_DURATION_S = 5.0
#: largest step of the rk4 integrator [s] for the shipped models. Explicit RK4 is stable
#: only while dt * lambda <= 2.785, lambda the fastest decay rate of the joint damping
#: (D x = lambda M x; bmh.core.stability). computed: the neck's damping schedule raises
#: lambda to 6.6e5 1/s (bmh50m, from 250 ms; limit 0.0042 ms), 7.5e5 (bmh05f, 0.0037 ms),
#: 7.8e5 (bmh50f, 0.0036 ms), 6.0e5 (bmh95m, 0.0047 ms). 0.0025 ms: below the smallest
#: with a 30 % margin for the posture's change of M (~1 %) and for the contacts, and a
#: divisor of the 0.1 ms output interval. (The earlier 0.02 ms was the limit of the first
#: estimate's neck damping, 0.0199 ms; after the calibration rk4 ran away at 0.02 ms at
#: 135 ms into the JARI run, at 0.01 ms at 220 ms.) tests/test_convergence.py checks it
#: against every shipped model and that rk4 converges to the euler answer.
RK4_MAX_DT_S = 2.5e-6

def rk4_failure_hint(cm: assemble.CoreModel, dt: float, duration: float) -> str:
    """What to say after an rk4 run ran away at the step dt [s]: this case's stability
    limit of the joint damping (bmh.core.stability), and a step below it -- never the step
    that just failed."""
    from bmh.core.stability import rk4_step_limit

    lim = rk4_step_limit(cm, duration)
    where = f"{lim.joint}'s damping, lambda = {lim.rate_1_s:.3g} 1/s at t = {lim.t_s * 1e3:.4g} ms"
    if dt > lim.dt_s:
        return (f"; rk4 is stable for this case only at dt < {lim.dt_s * 1e3:.3g} ms ({where}): pass a smaller "
                f"--dt, or use euler (damping implicit)")
    return (f"; dt = {dt * 1e3:.4g} ms is within this case's joint-damping limit of rk4 ({lim.dt_s * 1e3:.3g} ms, "
            f"{where}), so another law is too stiff for it (contacts, end stops): try --dt "
            f"{dt * 1e3 / 4:.3g}ms, or use euler")




def check_time_options(dt_s: Any = None, duration_s: Any = None, output_interval_s: Any = None) -> None:
    """Refuse a time option (``--dt``, ``--duration``, ``--output-interval``; SI) that is
    not a finite number > 0 -- before anything divides by it."""
    for opt, v in (("--dt", dt_s), ("--duration", duration_s), ("--output-interval", output_interval_s)):
        if v is None:
            continue
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
            raise InputError(f"{opt} {v!r} s: expected a finite time > 0, e.g. {opt} "
                             + {"--dt": "0.1ms", "--duration": "300ms", "--output-interval": "0.1ms"}[opt])


def check_duration(duration_s: float, name: str = "--duration") -> None:
    """Refuse a simulated time above :data:`MAX_DURATION_S` (not overridable: the memory of
    the run grows with it); ``name``: the setting's name in the message."""
    if not duration_s <= MAX_DURATION_S:
        raise InputError(
            f"{name} {duration_s:.6g} s: expected at most {MAX_DURATION_S:g} s (a sled test is over "
            f"in < 0.5 s; each simulated second writes ~25 MB)")


def check_case_plausible(
    mspec: ModelSpec, espec: EnvironmentSpec, *, pulse: Any = None, pulse_scale: float = 1.0,
    duration_s: float | None = None, dt_s: float | None = None, integrator: str | None = None,
    force: bool = False, at_rest: bool = False,
) -> list[str]:
    """The checks before a run (see the module docstring): raise :class:`InputError` on the
    first refusal unless ``force``; return the refusals that ``force`` overrode.

    The pulse checked is the one the occupant feels: the environment's (or ``pulse``) times
    ``pulse_scale`` (sign included), so a scaled or overridden pulse meets the same limits.
    ``at_rest``: a run without a pulse on purpose (``pulse_scale`` 0, e.g. a settling
    check): the pulse is not checked. A zero pulse without ``at_rest`` is refused."""
    from bmh.model.environment_file import head_restraint_problems
    from bmh.model.plausibility import check_masses

    warnings: list[str] = []
    check_duration(duration_s or espec.duration, "--duration" if duration_s else "simulation.duration")
    step = dt_s or espec.dt
    if (integrator or espec.integrator) == "rk4" and step > RK4_MAX_DT_S * (1 + 1e-9):
        msg = (f"rk4 needs dt <= {RK4_MAX_DT_S * 1e3:g} ms for the shipped models (at {step * 1e3:.4g} ms it "
               f"runs away: explicit RK4 is stable only for dt < 2.785/lambda, and the neck's joint damping "
               f"on vertebrae of ~1.5e-4 kg m^2 decays at lambda up to 7.8e5 1/s); pass --dt "
               f"{RK4_MAX_DT_S * 1e3:g}ms, or use euler (damping implicit) at {espec.dt * 1e3:.4g} ms")
        if not force:
            raise InputError(msg + "; pass --force to run anyway")
        warnings.append(msg)
    duration = duration_s or espec.duration
    column = pulse_mod.pulse_unit_column(pulse) if isinstance(pulse, (str, Path)) else None
    if column is None and espec.pulse.name.startswith("csv:"):
        column = pulse_mod.pulse_unit_column(espec.pulse.name[4:])
    what = f"pulse {espec.pulse.name}" if pulse is None else (
        f"pulse file {str(pulse)!r}" if isinstance(pulse, (str, Path)) else "pulse")
    if pulse_scale != 1:
        what += f" scaled by {pulse_scale:g}"
    origin = ("csv" if isinstance(pulse, (str, Path)) or espec.pulse.name.startswith("csv:") else
              "array" if pulse is not None else "parametric")
    if at_rest:
        if pulse_scale != 0:
            raise InputError(f"pulse_scale: {pulse_scale:g} with at_rest, expected 0 (an at-rest run has no pulse)")
    else:
        _, problems = pulse_mod.check_pulse_plausible(
            np.asarray(espec.pulse.time_s), np.asarray(espec.pulse.accel_m_s2) * pulse_scale,
            what=what, run_duration_s=duration, column=column, origin=origin, force=force)
        warnings += problems
    warnings += check_masses(mspec, force=force, whole_occupant=not espec.root_fixed)
    hr_problems = head_restraint_problems(espec)
    if hr_problems and not force:
        more = f" ({len(hr_problems) - 1} more)" if len(hr_problems) > 1 else ""
        raise InputError(f"{hr_problems[0]}{more}; pass --force to run anyway")
    warnings += hr_problems
    return warnings
