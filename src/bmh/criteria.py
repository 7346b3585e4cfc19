"""Whiplash injury criteria: pure functions on sampled time series.

Every function takes a uniform time base ``time_s`` [s] and one or more channels in SI units
(signs as in ``docs/conventions.md``), filters them with the channel frequency class given
in its signature (``None`` = no filtering, for data that is already filtered) and returns a
:class:`CriterionResult`: the value, its unit, the time of the peak, the filter classes
used, the defining publication and how well the definition is sourced. Definitions, source
status and filter choices are documented in ``docs/criteria.md``.

:func:`criteria_summary` evaluates all criteria on a responses dataset (schema in
``docs/conventions.md``) and returns the JSON-serialisable ``criteria`` object of
``summary.json``.

References
----------
.. [1] Bostrom O, Svensson MY, Aldman B, et al. (1996) A new neck injury criterion candidate
   based on injury findings in the cervical spinal ganglia after experimental neck extension
   trauma. Proc. IRCOBI, Dublin. NIC as written in UN GTR No. 7 (head restraints).
.. [2] Schmitt K-U, Muser MH, Walz FH, Niederer PF (2002) Nkm -- a proposal for a neck
   protection criterion for low-speed rear-end impacts. Traffic Inj. Prev. 3(2):117-126.
.. [3] Viano DC, Davidsson J (2002) Neck displacements of volunteers, BioRID P3 and Hybrid III
   in rear impacts: implications to whiplash assessment by a neck displacement criterion
   (NDC). Traffic Inj. Prev. 3(2):105-116.
.. [4] SAE J211-1 (1995), Instrumentation for impact test, Appendix C (CFC filters).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from bmh.errors import InputError
from bmh.fsutil import json_safe
from bmh.signal import as_signal, cfc_filter, sample_interval_s
from bmh.units import DEG

__all__ = [
    "CFC_CHOICE",
    "NKM_INTERCEPTS",
    "CriterionResult",
    "NkmIntercepts",
    "channel_peak",
    "criteria_summary",
    "head_rebound_velocity",
    "lnl",
    "ndc",
    "nic",
    "nkm",
    "t_hrc",
]

#: Minimum number of samples of any criterion input.
MIN_SAMPLES = 3

#: Filter class used per channel by :func:`criteria_summary` (see docs/criteria.md).
CFC_CHOICE: dict[str, int] = {
    "head_accel_x_m_s2": 60,  # NIC: CFC 60 on head and T1 x-acceleration (GTR 7)
    "t1_accel_x_m_s2": 60,  # NIC and T1 x-acceleration peak
    "upper_neck_fx_n": 1000,  # neck forces CFC 1000
    "upper_neck_fz_n": 1000,
    "upper_neck_my_nm": 600,  # neck moments CFC 600
    "lower_neck_fx_n": 1000,
    "lower_neck_fz_n": 1000,
    "lower_neck_my_nm": 600,
    "oc_rel_t1_x_m": 180,  # NDC kinematics: CFC 180 (bmh choice)
    "oc_rel_t1_z_m": 180,
    "head_rel_t1_rot_rad": 180,
    "head_cg_vx_m_s": 180,  # head velocity relative to the sled (rebound)
}

_SRC_NIC = ("Bostrom et al. 1996, IRCOBI Dublin; definition as written in UN GTR No. 7 "
            "(head restraints)")
_SRC_NKM = "Schmitt, Muser, Walz, Niederer 2002, Traffic Inj. Prev. 3(2):117-126"
_SRC_NDC = "Viano & Davidsson 2002, Traffic Inj. Prev. 3(2):105-116"
_SRC_LNL = "Heitplatz et al. 2003 (Lower Neck Load index)"
_SRC_EURO_NCAP = "Euro NCAP whiplash assessment (rear impact sled test)"


@dataclass(frozen=True)
class CriterionResult:
    """Result of one criterion.

    Attributes
    ----------
    name : str
        Criterion name (e.g. ``"NIC"``).
    value : float or None
        Value of the criterion (``None`` if not available; ``reason`` in ``details``).
    unit : str or None
        Unit of ``value`` (``"1"`` for dimensionless).
    t_s : float or None
        Time of the peak that gives ``value`` [s].
    cfc : Mapping[str, int or None]
        Channel frequency class applied to each input channel (``None`` = unfiltered).
    source : str
        Defining publication.
    status : str
        How well the definition (and any parameter) is sourced.
    details : Mapping[str, Any]
        Further JSON-serialisable items (per-mode peaks, channel peaks, parameters).
    """

    name: str
    value: float | None
    unit: str | None
    t_s: float | None
    cfc: Mapping[str, int | None]
    source: str
    status: str
    details: Mapping[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-serialisable dict: ``value, unit, t_s, cfc, source, status`` and details."""
        out: dict[str, Any] = {
            "value": _f(self.value),
            "unit": self.unit,
            "t_s": _f(self.t_s),
            "cfc": dict(self.cfc),
            "source": self.source,
            "status": self.status,
        }
        out.update(json_safe(dict(self.details)))
        return out


@dataclass(frozen=True)
class NkmIntercepts:
    """Normalising intercepts of Nkm.

    Attributes
    ----------
    shear_anterior_n : float
        Intercept for shear with the force on the head pointing forward (Fx > 0) [N].
    shear_posterior_n : float
        Intercept for shear with the force on the head pointing rearward (Fx < 0) [N].
    moment_flexion_nm : float
        Intercept for a flexion moment [N m].
    moment_extension_nm : float
        Intercept for an extension moment [N m].
    status : str
        Source status of the numbers.
    """

    shear_anterior_n: float = 845.0
    shear_posterior_n: float = 845.0
    moment_flexion_nm: float = 88.1
    moment_extension_nm: float = 47.5
    status: str = ("secondary source: Schmitt et al. 2002 values as implemented in one "
                   "public injury-criteria module (literature-2.md section 6.1); primary "
                   "source (Schmitt 2002 / Euro NCAP TB021) not read [UNVERIFIED]")

    def as_dict(self) -> dict[str, Any]:
        """The intercepts as a plain dict."""
        return {"shear_anterior_n": self.shear_anterior_n,
                "shear_posterior_n": self.shear_posterior_n,
                "moment_flexion_nm": self.moment_flexion_nm,
                "moment_extension_nm": self.moment_extension_nm,
                "status": self.status}


#: Default Nkm intercepts (845 N, 845 N, 88.1 N m, 47.5 N m), secondary source.
NKM_INTERCEPTS = NkmIntercepts()


# ---------------------------------------------------------------------------------------
# helpers
# ---------------------------------------------------------------------------------------
def _f(x: Any) -> float | None:
    if x is None:
        return None
    v = float(x)
    return v if math.isfinite(v) else None


def _prepare(time_s: ArrayLike, channels: Mapping[str, tuple[ArrayLike, int | None]]
             ) -> tuple[NDArray[np.float64], dict[str, NDArray[np.float64]]]:
    """Check a time base and channels; return the time and the filtered channels."""
    t = as_signal(time_s, "time_s", min_length=MIN_SAMPLES)
    dt = sample_interval_s(t, min_length=MIN_SAMPLES)
    out = {}
    for name, (values, cfc) in channels.items():
        x = as_signal(values, name, length=t.size, min_length=MIN_SAMPLES)
        if cfc is not None:
            try:
                x = cfc_filter(x, 1.0 / dt, cfc)
            except InputError as exc:
                raise InputError(f"channel {name!r}: {exc}") from None
        out[name] = x
    return t, out


def _extremes(t: NDArray, x: NDArray) -> dict[str, float]:
    imax = int(np.argmax(x))
    imin = int(np.argmin(x))
    return {"max": float(x[imax]), "t_max_s": float(t[imax]),
            "min": float(x[imin]), "t_min_s": float(t[imin])}


# ---------------------------------------------------------------------------------------
# criteria
# ---------------------------------------------------------------------------------------
def nic(time_s: ArrayLike, head_accel_x_m_s2: ArrayLike, t1_accel_x_m_s2: ArrayLike, *,
        t_end_s: float | None = None, cfc: int | None = 60) -> CriterionResult:
    """Neck Injury Criterion NIC (Bostrom et al. 1996), maximum up to ``t_end_s``.

    .. math::

        a_{rel}(t) = a_{x,T1}(t) - a_{x,head}(t), \\quad
        v_{rel}(t) = \\int_{t_0}^{t} a_{rel}\\,dt, \\quad
        NIC(t) = 0.2\\,\\mathrm{m} \\cdot a_{rel}(t) + v_{rel}(t)^2

    and NICmax is the maximum of NIC(t) from the start of the record to the end of
    head-restraint contact (T-HRC end) or ``t_end_s``. ``v_rel`` is the trapezoidal
    integral from the first sample (``v_rel = 0`` there).

    Parameters
    ----------
    time_s : array_like
        Uniform time base [s], starting at the start of the pulse.
    head_accel_x_m_s2 : array_like
        x-acceleration of the head CG, head frame [m/s^2].
    t1_accel_x_m_s2 : array_like
        x-acceleration of T1, T1 accelerometer frame [m/s^2].
    t_end_s : float, optional
        End of the search window [s] (T-HRC end); default: the end of the record.
    cfc : int or None
        Filter class applied to both accelerations (GTR 7: CFC 60); ``None`` = no filter.

    Returns
    -------
    CriterionResult
        ``value`` = NICmax [m^2/s^2] at ``t_s``; details ``t_end_s``, ``a_rel_m_s2`` and
        ``v_rel_m_s`` at the peak.

    Raises
    ------
    InputError
        Bad time base, mismatched lengths, NaN, too short, sample rate too low for the CFC,
        or ``t_end_s`` outside the record.

    References
    ----------
    .. [1] Bostrom O et al. (1996) Proc. IRCOBI, Dublin.
    .. [2] UN GTR No. 7 (head restraints), definition of NIC.
    """
    t, ch = _prepare(time_s, {"head_accel_x_m_s2": (head_accel_x_m_s2, cfc),
                              "t1_accel_x_m_s2": (t1_accel_x_m_s2, cfc)})
    a_rel = ch["t1_accel_x_m_s2"] - ch["head_accel_x_m_s2"]
    v_rel = np.concatenate([[0.0], np.cumsum(0.5 * (a_rel[1:] + a_rel[:-1]) * np.diff(t))])
    nic_t = 0.2 * a_rel + v_rel ** 2
    if t_end_s is None:
        n_use = t.size
        t_end = float(t[-1])
    else:
        t_end = float(t_end_s)
        tol = 1e-9 * max(1.0, abs(t[-1]))
        if not (math.isfinite(t_end) and t[0] - tol <= t_end <= t[-1] + tol):
            raise InputError(f"NIC t_end_s = {t_end_s!r} s is outside the record "
                             f"[{float(t[0])!r}, {float(t[-1])!r}] s; expected a time "
                             "inside it")
        n_use = int(np.searchsorted(t, t_end + tol, side="right"))
    i = int(np.argmax(nic_t[:n_use]))
    return CriterionResult(
        name="NIC", value=float(nic_t[i]), unit="m^2/s^2", t_s=float(t[i]),
        cfc={"head_accel_x_m_s2": cfc, "t1_accel_x_m_s2": cfc},
        source=_SRC_NIC, status="definition sourced (GTR 7 text, secondary quotation)",
        details={"t_end_s": t_end, "a_rel_m_s2": float(a_rel[i]),
                 "v_rel_m_s": float(v_rel[i])})


_NKM_MODES = ("flexion_anterior", "flexion_posterior", "extension_anterior",
              "extension_posterior")


def nkm(time_s: ArrayLike, upper_neck_fx_n: ArrayLike, upper_neck_my_nm: ArrayLike, *,
        intercepts: NkmIntercepts = NKM_INTERCEPTS, cfc_force: int | None = 1000,
        cfc_moment: int | None = 600) -> CriterionResult:
    """Neck criterion Nkm (Schmitt et al. 2002) from OC shear force and moment.

    .. math::

        N_{km}(t) = \\frac{|F_x(t)|}{F_{int}} + \\frac{|M_y(t)|}{M_{int}}

    with the intercepts chosen by the signs at each instant (four modes):

    =====================  =============================  ==========================
    mode                   bmh signs (docs/conventions)    intercepts
    =====================  =============================  ==========================
    flexion-anterior       My > 0, Fx > 0                 M_flexion, F_anterior
    flexion-posterior      My > 0, Fx <= 0                M_flexion, F_posterior
    extension-anterior     My <= 0, Fx > 0                M_extension, F_anterior
    extension-posterior    My <= 0, Fx <= 0               M_extension, F_posterior
    =====================  =============================  ==========================

    Loads are those of C1 on the head at the occipital condyles, head frame, SAE J211 axes
    (x forward, z down). +My is a moment about +y on the head, i.e. the neck resisting a
    flexion of the head: SAE J211 calls this a flexion moment (it is how the flexion-positive
    convention of neck load cells reads in these axes). Anterior/posterior name the direction
    of the shear force on the head (+x / -x). The sign-to-label mapping is bmh's reading of
    the conventions [UNVERIFIED against the primary source]; with the default intercepts
    the two shear intercepts are equal, so only the moment sign matters for the value.

    Parameters
    ----------
    time_s : array_like
        Uniform time base [s].
    upper_neck_fx_n : array_like
        Upper-neck (OC) shear force Fx, head frame [N].
    upper_neck_my_nm : array_like
        Upper-neck (OC) moment My, head frame [N m].
    intercepts : NkmIntercepts
        Normalising intercepts (default 845 N, 845 N, 88.1 N m, 47.5 N m; secondary source).
    cfc_force, cfc_moment : int or None
        Filter classes of Fx and My (default 1000 and 600); ``None`` = no filter.

    Returns
    -------
    CriterionResult
        ``value`` = max Nkm [1] at ``t_s``; details ``mode`` (of the maximum), ``modes``
        (peak value and time of each mode, ``None`` if the mode never occurs) and
        ``intercepts``.

    Raises
    ------
    InputError
        Bad inputs, or non-positive intercepts.

    References
    ----------
    .. [1] Schmitt K-U et al. (2002) Traffic Inj. Prev. 3(2):117-126.
    """
    for key, val in intercepts.as_dict().items():
        if key != "status" and not (math.isfinite(val) and val > 0):
            raise InputError(f"Nkm intercept {key} = {val!r}; expected a positive number")
    t, ch = _prepare(time_s, {"upper_neck_fx_n": (upper_neck_fx_n, cfc_force),
                              "upper_neck_my_nm": (upper_neck_my_nm, cfc_moment)})
    fx = ch["upper_neck_fx_n"]
    my = ch["upper_neck_my_nm"]
    anterior = fx > 0.0
    flexion = my > 0.0
    f_int = np.where(anterior, intercepts.shear_anterior_n, intercepts.shear_posterior_n)
    m_int = np.where(flexion, intercepts.moment_flexion_nm, intercepts.moment_extension_nm)
    n_t = np.abs(fx) / f_int + np.abs(my) / m_int
    masks = {"flexion_anterior": flexion & anterior,
             "flexion_posterior": flexion & ~anterior,
             "extension_anterior": ~flexion & anterior,
             "extension_posterior": ~flexion & ~anterior}
    modes: dict[str, dict[str, float | None]] = {}
    for mode in _NKM_MODES:
        m = masks[mode]
        if m.any():
            idx = np.flatnonzero(m)
            j = int(idx[np.argmax(n_t[idx])])
            modes[mode] = {"value": float(n_t[j]), "t_s": float(t[j])}
        else:
            modes[mode] = {"value": None, "t_s": None}
    i = int(np.argmax(n_t))
    mode_max = next(mode for mode in _NKM_MODES if masks[mode][i])
    return CriterionResult(
        name="Nkm", value=float(n_t[i]), unit="1", t_s=float(t[i]),
        cfc={"upper_neck_fx_n": cfc_force, "upper_neck_my_nm": cfc_moment},
        source=_SRC_NKM,
        status="definition sourced (linear shear/moment combination, four modes); "
               "intercepts from a secondary source [UNVERIFIED]",
        details={"mode": mode_max, "modes": modes, "intercepts": intercepts.as_dict(),
                 "fx_n": float(fx[i]), "my_nm": float(my[i])})


def ndc(time_s: ArrayLike, oc_rel_t1_x_m: ArrayLike, oc_rel_t1_z_m: ArrayLike,
        head_rel_t1_rot_rad: ArrayLike, *, cfc: int | None = 180) -> CriterionResult:
    """Neck Displacement Criterion channels (Viano & Davidsson 2002), without limits.

    NDC compares the OC-T1 displacement (x, z) and the head-to-T1 angle against corridors;
    neither the corridors nor limits could be sourced (literature.md section 5.3), so this
    returns ``value = None`` and the peaks (max, min and their times) of the three channels.

    Parameters
    ----------
    time_s : array_like
        Uniform time base [s].
    oc_rel_t1_x_m, oc_rel_t1_z_m : array_like
        Displacement of the occipital condyles relative to T1, T1 anatomical frame [m].
    head_rel_t1_rot_rad : array_like
        Head rotation relative to T1 (positive = extension) [rad].
    cfc : int or None
        Filter class applied to the three channels (bmh choice: CFC 180).

    Returns
    -------
    CriterionResult
        ``value = None``; details ``channels`` (peaks per channel with unit) and ``reason``.

    References
    ----------
    .. [1] Viano DC, Davidsson J (2002) Traffic Inj. Prev. 3(2):105-116.
    """
    t, ch = _prepare(time_s, {"oc_rel_t1_x_m": (oc_rel_t1_x_m, cfc),
                              "oc_rel_t1_z_m": (oc_rel_t1_z_m, cfc),
                              "head_rel_t1_rot_rad": (head_rel_t1_rot_rad, cfc)})
    units = {"oc_rel_t1_x_m": "m", "oc_rel_t1_z_m": "m", "head_rel_t1_rot_rad": "rad"}
    channels = {name: {"unit": units[name], **_extremes(t, x)} for name, x in ch.items()}
    return CriterionResult(
        name="NDC", value=None, unit=None, t_s=None, cfc={k: cfc for k in ch},
        source=_SRC_NDC,
        status="channels only: NDC corridors/limits not sourced [MISSING]",
        details={"channels": channels,
                 "reason": "NDC corridors and limits not sourced: channel peaks only"})


def channel_peak(time_s: ArrayLike, values: ArrayLike, *, name: str, unit: str,
                 cfc: int | None, source: str = _SRC_EURO_NCAP,
                 status: str = "peak of a filtered channel") -> CriterionResult:
    """Peak of one channel: the signed extreme of largest magnitude, plus max and min.

    Parameters
    ----------
    time_s : array_like
        Uniform time base [s].
    values : array_like
        The channel (unit ``unit``).
    name : str
        Channel name (used in errors and in ``cfc``), e.g. ``"upper_neck_fx_n"``.
    unit : str
        Unit of the channel.
    cfc : int or None
        Filter class applied before taking the peak; ``None`` = no filter.
    source, status : str
        Source and status strings carried into the result.

    Returns
    -------
    CriterionResult
        ``value`` = the sample with the largest absolute value (sign kept) at ``t_s``;
        details ``max``, ``t_max_s``, ``min``, ``t_min_s``.
    """
    t, ch = _prepare(time_s, {name: (values, cfc)})
    x = ch[name]
    ext = _extremes(t, x)
    if abs(ext["max"]) >= abs(ext["min"]):
        value, t_peak = ext["max"], ext["t_max_s"]
    else:
        value, t_peak = ext["min"], ext["t_min_s"]
    return CriterionResult(name=name, value=value, unit=unit, t_s=t_peak, cfc={name: cfc},
                           source=source, status=status, details=ext)


def head_rebound_velocity(time_s: ArrayLike, head_cg_x_m: ArrayLike, *,
                          cfc: int | None = 180) -> CriterionResult:
    """Head rebound velocity: peak forward velocity of the head CG after its rearmost point.

    bmh definition: ``v(t) = d x_headCG / dt`` with ``x_headCG`` the head-CG position along
    the sled x axis (forward) in the sled frame, i.e. relative to the sled; ``v`` is taken by
    central differences (``numpy.gradient``) and filtered with ``cfc``. The rebound velocity
    is ``max v(t)`` for ``t`` at or after the time of the minimum of ``x_headCG`` (maximum
    rearward excursion). Euro NCAP assesses a "rebound velocity", but its exact definition
    (film target, time window) was not retrieved [UNVERIFIED], so this is bmh's own.

    Parameters
    ----------
    time_s : array_like
        Uniform time base [s].
    head_cg_x_m : array_like
        Head-CG x position in the sled frame (x forward) [m].
    cfc : int or None
        Filter class applied to the velocity (bmh choice: CFC 180).

    Returns
    -------
    CriterionResult
        ``value`` [m/s] at ``t_s``; details ``t_max_rearward_s`` and
        ``max_rearward_excursion_m``; ``value = None`` with ``reason`` if the head is still
        at its rearmost position at the end of the record.
    """
    t, ch = _prepare(time_s, {"head_cg_x_m": (head_cg_x_m, None)})
    x = ch["head_cg_x_m"]
    v = np.gradient(x, t)
    if cfc is not None:
        try:
            v = cfc_filter(v, 1.0 / sample_interval_s(t), cfc)
        except InputError as exc:
            raise InputError(f"channel 'head_cg_vx_m_s': {exc}") from None
    i_rear = int(np.argmin(x))
    details: dict[str, Any] = {"t_max_rearward_s": float(t[i_rear]),
                               "max_rearward_excursion_m": float(x[i_rear] - x[0])}
    status = "bmh definition (Euro NCAP definition not retrieved) [UNVERIFIED]"
    if i_rear >= t.size - 1:
        details["reason"] = ("the head is still at its rearmost position at the end of the "
                             "record: no rebound")
        return CriterionResult(name="head_rebound_velocity", value=None, unit="m/s", t_s=None,
                               cfc={"head_cg_vx_m_s": cfc}, source=_SRC_EURO_NCAP,
                               status=status, details=details)
    j = i_rear + int(np.argmax(v[i_rear:]))
    return CriterionResult(name="head_rebound_velocity", value=float(v[j]), unit="m/s",
                           t_s=float(t[j]), cfc={"head_cg_vx_m_s": cfc},
                           source=_SRC_EURO_NCAP, status=status, details=details)


def t_hrc(time_s: ArrayLike | None = None, head_restraint_force_n: ArrayLike | None = None,
          *, threshold_n: float = 0.0) -> CriterionResult:
    """Time of head-restraint contact (T-HRC): first and last sample with contact.

    Contact is a head-restraint contact force above ``threshold_n``. Without a head
    restraint (``head_restraint_force_n`` is ``None``) the result is ``value = None`` with
    a reason. T-HRC(start) is the Euro NCAP criterion; T-HRC(end) ends the NIC window.

    Parameters
    ----------
    time_s : array_like, optional
        Uniform time base [s].
    head_restraint_force_n : array_like, optional
        Normal contact force between head and head restraint [N]; ``None`` if the
        environment has no head restraint.
    threshold_n : float
        Contact threshold [N].

    Returns
    -------
    CriterionResult
        ``value`` = T-HRC(start) [s] (also ``t_s``), details ``t_start_s``, ``t_end_s``.
    """
    status = "contact times from the model's contact force (bmh definition of contact)"
    if head_restraint_force_n is None or time_s is None:
        return CriterionResult(
            name="T_HRC", value=None, unit="s", t_s=None, cfc={}, source=_SRC_EURO_NCAP,
            status=status, details={"t_start_s": None, "t_end_s": None,
                                    "reason": "the environment has no head restraint"})
    t, ch = _prepare(time_s, {"head_restraint_force_n": (head_restraint_force_n, None)})
    contact = ch["head_restraint_force_n"] > threshold_n
    if not contact.any():
        return CriterionResult(
            name="T_HRC", value=None, unit="s", t_s=None,
            cfc={"head_restraint_force_n": None}, source=_SRC_EURO_NCAP, status=status,
            details={"t_start_s": None, "t_end_s": None,
                     "reason": "the head never touches the head restraint"})
    idx = np.flatnonzero(contact)
    t0, t1 = float(t[idx[0]]), float(t[idx[-1]])
    return CriterionResult(name="T_HRC", value=t0, unit="s", t_s=t0,
                           cfc={"head_restraint_force_n": None}, source=_SRC_EURO_NCAP,
                           status=status, details={"t_start_s": t0, "t_end_s": t1})


def lnl() -> CriterionResult:
    """Lower Neck Load index (Heitplatz et al. 2003): not available.

    Its formula and normalising values could not be sourced (literature.md section 5.4), so
    bmh reports it as not available rather than guessing.

    Returns
    -------
    CriterionResult
        ``value = None`` with a reason.
    """
    return CriterionResult(name="LNL", value=None, unit=None, t_s=None, cfc={},
                           source=_SRC_LNL, status="not available [MISSING]",
                           details={"reason": "LNL formula and normalising values not "
                                              "sourced"})


# ---------------------------------------------------------------------------------------
# dataset summary
# ---------------------------------------------------------------------------------------
_PEAK_CHANNELS: dict[str, tuple[str, str]] = {
    # key in summary: (dataset channel, unit)
    "upper_neck_fx": ("upper_neck_fx_n", "N"),
    "upper_neck_fz": ("upper_neck_fz_n", "N"),
    "upper_neck_my": ("upper_neck_my_nm", "N*m"),
    "lower_neck_fx": ("lower_neck_fx_n", "N"),
    "lower_neck_fz": ("lower_neck_fz_n", "N"),
    "lower_neck_my": ("lower_neck_my_nm", "N*m"),
    "t1_accel_x": ("t1_accel_x_m_s2", "m/s^2"),
}

#: Optional channel that, when present, gives T-HRC and the end of the NIC window.
HEAD_RESTRAINT_FORCE_CHANNEL = "head_restraint_force_n"
#: head-restraint contact: force above this [N] (as bmh.responses.CONTACT_THRESHOLD_N)
HEAD_RESTRAINT_CONTACT_THRESHOLD_N = 1.0


def _channel(ds: Any, name: str) -> NDArray[np.float64]:
    if name not in ds.variables:
        raise InputError(f"responses dataset: channel {name!r} is missing; expected the "
                         "channels listed in docs/conventions.md")
    da = ds[name]
    if tuple(da.dims) != ("time_s",):
        raise InputError(f"responses dataset: channel {name!r} has dimensions {da.dims}; "
                         "expected ('time_s',)")
    return as_signal(da.values, name)


@dataclass(frozen=True)
class CriterionDef:
    """One criterion of the summary's ``criteria`` object, declared once: its key, unit,
    what it is (the summary schema and docs read it), the channels it needs, and the
    function that evaluates it on a :class:`CriteriaContext` (returns the entry's dict)."""

    key: str
    unit: str | None
    description: str
    channels: tuple[str, ...]
    compute: Callable[[CriteriaContext], dict[str, Any]]
    #: listed in the summary schema as a number (``criteria.<key>``)
    in_schema: bool = True


#: the criteria, in the order of the summary's ``criteria`` object (:func:`register_criterion`)
CRITERIA: dict[str, CriterionDef] = {}


def register_criterion(key: str, unit: str | None, description: str, channels: tuple[str, ...] = (),
                       *, in_schema: bool = True) -> Callable[[Callable[[CriteriaContext], dict[str, Any]]],
                                                              Callable[[CriteriaContext], dict[str, Any]]]:
    """Decorator: add ``compute(ctx) -> dict`` to :data:`CRITERIA` under ``key`` (a key
    registered twice is refused: one declaration per criterion)."""
    def deco(compute: Callable[[CriteriaContext], dict[str, Any]]) -> Callable[[CriteriaContext], dict[str, Any]]:
        if key in CRITERIA:
            raise ValueError(f"criterion {key!r} is registered already")
        CRITERIA[key] = CriterionDef(key, unit, description, tuple(channels), compute, in_schema)
        return compute
    return deco


@dataclass
class CriteriaContext:
    """What a criterion's function reads: the responses ``ds``, their time ``t`` [s], the
    filter classes ``cfc`` (:data:`CFC_CHOICE`), and the end of the NIC window
    (``t_end_s``, None = end of record; ``t_end_basis`` says why)."""

    ds: Any
    t: np.ndarray
    cfc: Mapping[str, Any]
    t_end_s: float | None = None
    t_end_basis: str = ""

    def channel(self, name: str) -> np.ndarray:
        return _channel(self.ds, name)


@register_criterion("NIC", "m^2/s^2", "Neck Injury Criterion (value of the criteria entry)",
                    ("head_accel_x_m_s2", "t1_accel_x_m_s2"))
def _nic_entry(ctx: CriteriaContext) -> dict[str, Any]:
    r = nic(ctx.t, ctx.channel("head_accel_x_m_s2"), ctx.channel("t1_accel_x_m_s2"),
            t_end_s=ctx.t_end_s, cfc=ctx.cfc["t1_accel_x_m_s2"])
    return {**r.to_dict(), "t_end_basis": ctx.t_end_basis}


@register_criterion("Nkm", "1", "Nkm neck criterion", ("upper_neck_fx_n", "upper_neck_my_nm"))
def _nkm_entry(ctx: CriteriaContext) -> dict[str, Any]:
    # Nkm up to T-HRC(end) as NIC (consumer-test definition); the channels are cut
    # there before filtering, so the filter sees only the evaluated window
    t = ctx.t
    n = t.size if ctx.t_end_s is None else int(np.searchsorted(t, ctx.t_end_s, side="right"))
    n = max(n, min(t.size, MIN_SAMPLES))
    r = nkm(t[:n], ctx.channel("upper_neck_fx_n")[:n], ctx.channel("upper_neck_my_nm")[:n],
            cfc_force=ctx.cfc["upper_neck_fx_n"], cfc_moment=ctx.cfc["upper_neck_my_nm"])
    return {**r.to_dict(), "t_end_s": float(t[n - 1]), "t_end_basis": ctx.t_end_basis}


@register_criterion("NDC", None, "Neck Displacement Criterion", ("oc_rel_t1_x_m", "oc_rel_t1_z_m",
                                                                 "head_rel_t1_rot_deg"), in_schema=False)
def _ndc_entry(ctx: CriteriaContext) -> dict[str, Any]:
    return ndc(ctx.t, ctx.channel("oc_rel_t1_x_m"), ctx.channel("oc_rel_t1_z_m"),
               ctx.channel("head_rel_t1_rot_deg") * DEG, cfc=ctx.cfc["oc_rel_t1_x_m"]).to_dict()


def _peak_entry(name: str, unit: str) -> Callable[[CriteriaContext], dict[str, Any]]:
    def compute(ctx: CriteriaContext) -> dict[str, Any]:
        return channel_peak(ctx.t, ctx.channel(name), name=name, unit=unit, cfc=ctx.cfc[name]).to_dict()
    return compute


for _key, (_name, _unit) in _PEAK_CHANNELS.items():
    register_criterion(_key, _unit, f"peak of {_name} after its CFC filter", (_name,))(_peak_entry(_name, _unit))


def head_cg_x(ds: Any) -> np.ndarray:
    """x [m] of the head CG node over time: the node of the point with the landmark role
    ``head_cg`` (the dataset's ``landmark_roles``; the shipped name ``head_cg`` if the
    dataset has none)."""
    import json

    if "node_x_m" not in ds.variables or "node" not in ds.dims:
        raise InputError("responses dataset: 'node_x_m(time_s, node)' is missing; "
                         "expected node positions with the head CG landmark")
    try:
        name = json.loads(getattr(ds, "attrs", {}).get("landmark_roles", "{}")).get("head_cg") or "head_cg"
    except (TypeError, ValueError):
        name = "head_cg"
    nodes = [str(n) for n in ds["node"].values]
    if name not in nodes:
        raise InputError(f"responses dataset: node {name!r} (the head CG landmark) is missing (nodes: "
                         f"{nodes}); expected the node of the point with the role 'head_cg'")
    return as_signal(ds["node_x_m"].sel(node=name).transpose("time_s").values, f"node_x_m[{name}]")


@register_criterion("head_rebound_velocity", "m/s", "head rebound velocity", ("node_x_m",))
def _rebound_entry(ctx: CriteriaContext) -> dict[str, Any]:
    return head_rebound_velocity(ctx.t, head_cg_x(ctx.ds), cfc=ctx.cfc["head_cg_vx_m_s"]).to_dict()


@register_criterion("T_HRC", "s", "head-restraint contact time (null without a head restraint)",
                    (HEAD_RESTRAINT_FORCE_CHANNEL,))
def _thrc_entry(ctx: CriteriaContext) -> dict[str, Any]:
    # bmh results always carry the channel (zeros without a head restraint); the
    # dataset attribute has_head_restraint says whether there is one
    ds = ctx.ds
    has_hr = bool(getattr(ds, "attrs", {}).get("has_head_restraint", 1))
    if HEAD_RESTRAINT_FORCE_CHANNEL in ds.variables and has_hr:
        return t_hrc(ctx.t, _channel(ds, HEAD_RESTRAINT_FORCE_CHANNEL),
                     threshold_n=HEAD_RESTRAINT_CONTACT_THRESHOLD_N).to_dict()
    return t_hrc().to_dict()


@register_criterion("LNL", None, "Lower Neck Load index (not available: its formula could not be sourced)", in_schema=False)
def _lnl_entry(ctx: CriteriaContext) -> dict[str, Any]:
    return lnl().to_dict()


def criteria_summary(ds: Any, *, nic_t_end_s: float | None = None,
                     strict: bool = True, only: Any = None) -> dict[str, Any]:
    """Evaluate all criteria on a responses dataset; return the ``criteria`` object.

    Parameters
    ----------
    ds : xarray.Dataset
        Responses dataset (schema in ``docs/conventions.md``): dimension ``time_s``
        (uniform, from 0), the channels named there, and ``node_x_m(time_s, node)`` with a
        node ``head_cg``. An optional channel ``head_restraint_force_n`` [N] gives T-HRC.
    nic_t_end_s : float, optional
        End of the NIC window [s]; default: T-HRC(end) if there is head-restraint contact,
        else the end of the record.
    strict : bool
        If True (default), any bad channel raises. If False, a criterion that cannot be
        evaluated (missing channel, sample rate too low for its filter class, ...) gets
        ``value = None``, ``status = "not evaluated"`` and the error message as ``reason``.
    only : collection of str, optional
        Evaluate only these criteria (keys of the result; ``T_HRC`` is always evaluated,
        it ends the NIC window, and ``LNL`` is always present); default: all.

    Returns
    -------
    dict
        JSON-serialisable: keys ``NIC, Nkm, NDC, upper_neck_fx, upper_neck_fz,
        upper_neck_my, lower_neck_fx, lower_neck_fz, lower_neck_my, t1_accel_x,
        head_rebound_velocity, T_HRC, LNL``, each ``{value, unit, t_s, cfc, source,
        status, ...}`` with plain floats (``None`` where not available).

    Raises
    ------
    InputError
        (``strict`` only) A required channel or the ``head_cg`` node is missing, a channel
        is bad, or the sample rate is too low for a filter class.
    """
    if "time_s" not in ds.variables:
        raise InputError("responses dataset: coordinate 'time_s' is missing; expected a "
                         "uniform time coordinate 'time_s'")
    t = as_signal(ds["time_s"].values, "time_s", min_length=MIN_SAMPLES)
    sample_interval_s(t, min_length=MIN_SAMPLES)
    ctx = CriteriaContext(ds, t, CFC_CHOICE)
    out: dict[str, Any] = {}
    # T-HRC ends the NIC window (always evaluated); LNL is always present
    wanted = None if only is None else {*only, "T_HRC", "LNL"}

    def evaluate(entry: CriterionDef) -> None:
        try:
            out[entry.key] = entry.compute(ctx)
        except InputError as exc:
            if strict:
                raise
            out[entry.key] = {"value": None, "unit": entry.unit, "t_s": None, "cfc": {}, "source": "",
                              "status": "not evaluated", "reason": str(exc)}

    evaluate(CRITERIA["T_HRC"])
    if nic_t_end_s is not None:
        ctx.t_end_s, ctx.t_end_basis = float(nic_t_end_s), "given by the caller"
    elif out["T_HRC"].get("t_end_s") is not None:
        ctx.t_end_s, ctx.t_end_basis = float(out["T_HRC"]["t_end_s"]), "T-HRC(end)"
    else:
        ctx.t_end_s, ctx.t_end_basis = None, "end of record (no head-restraint contact)"
    for key, entry in CRITERIA.items():
        if key != "T_HRC" and (wanted is None or key in wanted):
            evaluate(entry)
    return {k: out[k] for k in CRITERIA if k in out}
