"""ISO-MME (ISO/TS 13499) export and import of bmh responses.

A test is a folder ``<out>/`` holding ``<test>.mme`` (test information), and
``Channel/<test>.chn`` (channel index) with one file per channel, ``Channel/<test>.001``,
``Channel/<test>.002``, ...: a header of ``key :value`` lines (keys padded to 28 characters)
followed by one sample per line. Values are written in SI units (angles in rad, the unit of
the physical dimension ``AN``; the laboratory channel code then says ``_rad``: ``t1_rot_deg``
is written as ``t1_rot_rad``) as the shortest decimal that reads back as the same float64,
so a round trip through
:func:`write_isomme` and :func:`read_isomme` restores the data exactly.

Channel codes (16 characters): test object, position, main location (4), fine locations 1, 2
and 3 (2 each), physical dimension (2), direction, filter class. bmh writes:

- test object ``S`` (sled test), position ``1`` for the occupant and the seat (``0`` for the
  sled itself), fine location 3 ``VH`` (50th percentile human male, "intended for human
  models") on the occupant's channels;
- main locations ``HEAD``, ``NECK`` (fine location 1 ``UP``/``LO`` for the upper/lower neck
  loads), ``THSP`` with fine location 1 ``01`` for T1, ``SPIN`` with ``01``-``05`` for the
  torso segments TS1-TS5, ``ILAC`` (iliocristale), ``SEBA``/``SEPN`` (seat back/pan),
  ``SLED``; fine location 2 ``DI`` ("difference") marks relative channels (OC relative to
  T1, head relative to T1);
- physical dimensions ``AC`` (m/(s*s)), ``DS`` (m), ``DC`` (m, a distance), ``AN`` (rad),
  ``FO`` (N), ``MO`` (Nm); directions ``X``/``Y``/``Z`` (bmh signs follow SAE J211,
  docs/conventions.md), ``0`` for the seat normal forces;
- filter class ``0`` (unfiltered): the model output is not filtered.

The code lists come from the ISO/TS 13499 RED B v1.6.2 channel-code table (as distributed
with pyisomme, ``channel_codes.xml``); the choice of ``S``/position and the T1 and torso
fine locations are bmh's reading of that table [UNVERIFIED against RED B itself].

References
----------
.. [1] ISO/TS 13499:2003 "Road vehicles -- Multimedia data exchange format for impact tests"
   and the ISO-MME RED A/B documents v1.6.2 (2020), https://www.iso-mme.org .
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from bmh.errors import InputError
from bmh.fsutil import output_directory
from bmh.signal import as_signal, sample_interval_s
from bmh.units import DEG

__all__ = [
    "CHANNEL_SPECS",
    "ChannelSpec",
    "MmeChannel",
    "MmeTest",
    "channel_code",
    "isomme_to_dataset",
    "read_isomme",
    "write_isomme",
]

_KEY_WIDTH = 28
_NOVALUE = "NOVALUE"


@dataclass(frozen=True)
class ChannelSpec:
    """ISO-MME coding of one bmh channel.

    Attributes
    ----------
    main : str
        Main location (4 characters).
    fine1, fine2 : str
        Fine locations 1 and 2 (2 characters each).
    dimension : str
        Physical dimension (2 characters).
    direction : str
        Direction (1 character).
    unit : str
        Unit written in the file (SI).
    scale : float
        Factor from the dataset unit to ``unit`` (``DEG`` for ``_deg`` channels).
    occupant : bool
        True for occupant channels (fine location 3 = human model code).
    position : str
        Position code: ``"occupant"`` (the export's position) or a fixed code (``"0"``).
    """

    main: str
    fine1: str
    fine2: str
    dimension: str
    direction: str
    unit: str
    scale: float = 1.0
    occupant: bool = True
    position: str = "occupant"


_ACC = "m/(s*s)"

#: bmh channel name -> ISO-MME coding.
CHANNEL_SPECS: dict[str, ChannelSpec] = {
    "sled_accel_x_m_s2": ChannelSpec("SLED", "00", "00", "AC", "X", _ACC, occupant=False,
                                     position="0"),
    "t1_x_m": ChannelSpec("THSP", "01", "00", "DS", "X", "m"),
    "t1_z_m": ChannelSpec("THSP", "01", "00", "DS", "Z", "m"),
    "t1_rot_deg": ChannelSpec("THSP", "01", "00", "AN", "Y", "rad", DEG),
    "t1_accel_x_m_s2": ChannelSpec("THSP", "01", "00", "AC", "X", _ACC),
    "t1_accel_z_m_s2": ChannelSpec("THSP", "01", "00", "AC", "Z", _ACC),
    "head_rot_deg": ChannelSpec("HEAD", "00", "00", "AN", "Y", "rad", DEG),
    "head_rel_t1_rot_deg": ChannelSpec("HEAD", "00", "DI", "AN", "Y", "rad", DEG),
    "oc_rel_t1_x_m": ChannelSpec("NECK", "00", "DI", "DS", "X", "m"),
    "oc_rel_t1_z_m": ChannelSpec("NECK", "00", "DI", "DS", "Z", "m"),
    "head_accel_x_m_s2": ChannelSpec("HEAD", "00", "00", "AC", "X", _ACC),
    "head_accel_z_m_s2": ChannelSpec("HEAD", "00", "00", "AC", "Z", _ACC),
    "ic_x_m": ChannelSpec("ILAC", "00", "00", "DS", "X", "m"),
    "ic_z_m": ChannelSpec("ILAC", "00", "00", "DS", "Z", "m"),
    "spine_elongation_m": ChannelSpec("SPIN", "00", "00", "DC", "0", "m"),
    **{f"ts{i}_rot_deg": ChannelSpec("SPIN", f"0{i}", "00", "AN", "Y", "rad", DEG)
       for i in range(1, 6)},
    "upper_neck_fx_n": ChannelSpec("NECK", "UP", "00", "FO", "X", "N"),
    "upper_neck_fz_n": ChannelSpec("NECK", "UP", "00", "FO", "Z", "N"),
    "upper_neck_my_nm": ChannelSpec("NECK", "UP", "00", "MO", "Y", "Nm"),
    "lower_neck_fx_n": ChannelSpec("NECK", "LO", "00", "FO", "X", "N"),
    "lower_neck_fz_n": ChannelSpec("NECK", "LO", "00", "FO", "Z", "N"),
    "lower_neck_my_nm": ChannelSpec("NECK", "LO", "00", "MO", "Y", "Nm"),
    "seatback_force_n": ChannelSpec("SEBA", "00", "00", "FO", "0", "N", occupant=False),
    "seatpan_force_n": ChannelSpec("SEPN", "00", "00", "FO", "0", "N", occupant=False),
    "pelvis_seatback_force_n": ChannelSpec("SEBA", "LO", "00", "FO", "0", "N",
                                           occupant=False),
}

#: ISO-MME unit spelling -> bmh unit spelling (bmh.units).
_BMH_UNIT = {"m/(s*s)": "m/s^2", "Nm": "N*m", "m": "m", "N": "N", "rad": "rad"}

_CODE_RE = re.compile(r"^[A-Za-z0-9?]{16}$")
_TEST_NUMBER_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def channel_code(name: str, *, test_object: str = "S", position: str = "1",
                 human_model: str = "VH", filter_class: str = "0") -> str:
    """ISO/TS 13499 channel code of a bmh channel.

    Parameters
    ----------
    name : str
        bmh channel name (a key of :data:`CHANNEL_SPECS`).
    test_object : str
        Test object code (1 character; ``S`` = sled).
    position : str
        Position code of the occupant (1 character; ``1`` = front left).
    human_model : str
        Fine location 3 of occupant channels (``VH`` = 50th percentile human male model).
    filter_class : str
        Filter class code (``0`` = unfiltered, ``A``/``B``/``C``/``D`` = CFC 1000/600/180/60).

    Returns
    -------
    str
        The 16-character code, e.g. ``"S1HEAD0000VHACX0"``.

    Raises
    ------
    InputError
        Unknown channel or malformed code parts.
    """
    spec = CHANNEL_SPECS.get(name)
    if spec is None:
        raise InputError(f"ISO-MME channel {name!r} is unknown; expected one of "
                         f"{sorted(CHANNEL_SPECS)}")
    pos = position if spec.position == "occupant" else spec.position
    fine3 = human_model if spec.occupant else "00"
    code = (f"{test_object}{pos}{spec.main}{spec.fine1}{spec.fine2}{fine3}{spec.dimension}"
            f"{spec.direction}{filter_class}")
    if not _CODE_RE.match(code):
        raise InputError(f"ISO-MME channel code {code!r} for {name!r} is malformed; expected "
                         "16 characters from [A-Za-z0-9?] (check test_object, position, "
                         "human_model, filter_class)")
    return code


@dataclass(frozen=True)
class MmeChannel:
    """One channel of an ISO-MME test.

    Attributes
    ----------
    code : str
        16-character channel code.
    name : str
        ``Name of the channel`` from the header.
    unit : str
        Unit from the header.
    time_s : numpy.ndarray
        Sample times [s] (from ``Time of first sample`` and ``Sampling interval``).
    values : numpy.ndarray
        Samples, in ``unit``.
    header : dict
        All header items (``key -> value`` strings).
    """

    code: str
    name: str
    unit: str
    time_s: NDArray[np.float64]
    values: NDArray[np.float64]
    header: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class MmeTest:
    """An ISO-MME test read from a folder.

    Attributes
    ----------
    test_number : str
        Test number (the files' base name).
    info : dict
        ``.mme`` items; repeated keys (``Comments``) give a list of strings.
    channels : dict
        Channel code -> :class:`MmeChannel`, in file order.
    """

    test_number: str
    info: dict[str, Any]
    channels: dict[str, MmeChannel]


# ---------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------
def _line(key: str, value: Any) -> str:
    return f"{key:<{_KEY_WIDTH}}:{value}\n"


def laboratory_name(name: str) -> str:
    """The laboratory channel code written for a bmh channel: its name with the unit suffix
    of the values in the file (``t1_rot_deg`` is written in rad, as ``t1_rot_rad``)."""
    spec = CHANNEL_SPECS.get(name)
    if spec is not None and spec.unit == "rad" and name.endswith("_deg"):
        return name[: -len("_deg")] + "_rad"
    return name


def _clean(dt: float) -> float:
    # the sampling interval as the user set it (1e-4, not the 9.999999999999999e-05 a mean of
    # differences gives): 12 significant digits are far below the time resolution
    return float(f"{dt:.12g}")


def _num(x: float) -> str:
    # shortest decimal string that reads back as the same float64 (exact round trip)
    return repr(float(x))


def write_isomme(ds: Any, out_dir: str | os.PathLike[str], *, test_number: str | None = None,
                 channels: Sequence[str] | None = None, position: str = "1",
                 overwrite: bool = False, notes: list[str] | None = None) -> Path:
    """Export a responses dataset as an ISO-MME test folder, atomically.

    The folder is written under a temporary name and moved into place when complete
    (:func:`bmh.fsutil.output_directory`); on any error ``out_dir`` is left as it was.

    Parameters
    ----------
    ds : xarray.Dataset
        Responses dataset (schema in ``docs/conventions.md``).
    out_dir : path
        The test folder to create. Its parent must exist.
    test_number : str, optional
        Test number = base name of the files (letters, digits, ``_ . -``); default: the
        name of ``out_dir``.
    channels : sequence of str, optional
        bmh channels to export; default: every channel of :data:`CHANNEL_SPECS` present in
        ``ds`` (other variables, such as the 2-D node positions, are not exported).
    position : str
        Occupant position code (``1`` = front left).
    overwrite : bool
        Write into a folder holding files bmh did not write (kept); a folder bmh exported
        before is replaced without it (:func:`bmh.fsutil.output_directory`).
    notes : list, optional
        Receives the lines to tell the user (files kept, stale temporary folders removed).

    Returns
    -------
    pathlib.Path
        The test folder.

    Raises
    ------
    InputError
        Unknown or missing channel, bad test number, bad time base or data, ``out_dir``
        exists (without ``overwrite``) or its parent does not.
    """
    out = Path(out_dir)
    tn = out.name if test_number is None else test_number
    if not _TEST_NUMBER_RE.match(tn):
        raise InputError(f"ISO-MME test number {tn!r} is invalid; expected 1-64 letters, "
                         "digits, '_', '.' or '-' starting with a letter or digit")
    if not out.parent.is_dir():
        raise InputError(f"ISO-MME output folder {str(out)!r}: parent folder does not exist; "
                         "expected an existing parent folder")
    od = output_directory(out, overwrite=overwrite, kind="export")  # refuses files bmh did not write
    if "time_s" not in ds.variables:
        raise InputError("responses dataset: coordinate 'time_s' is missing; expected a "
                         "uniform time coordinate 'time_s'")
    t = as_signal(ds["time_s"].values, "time_s", min_length=2)
    dt = sample_interval_s(t)
    if channels is None:
        names = [n for n in CHANNEL_SPECS if n in ds.variables]
        if not names:
            raise InputError("responses dataset has none of the ISO-MME channels; expected "
                             f"some of {sorted(CHANNEL_SPECS)}")
    else:
        names = list(channels)
        for n in names:
            if n not in CHANNEL_SPECS:
                raise InputError(f"ISO-MME channel {n!r} is unknown; expected one of "
                                 f"{sorted(CHANNEL_SPECS)}")
            if n not in ds.variables:
                raise InputError(f"responses dataset: channel {n!r} is missing; expected it "
                                 "for the export")
    data = []
    for n in names:
        if tuple(ds[n].dims) != ("time_s",):
            raise InputError(f"responses dataset: channel {n!r} has dimensions "
                             f"{ds[n].dims}; expected ('time_s',)")
        data.append(as_signal(ds[n].values, n, length=t.size) * CHANNEL_SPECS[n].scale)
    codes = [channel_code(n, position=position) for n in names]

    with od as tmp:
        _write_folder(tmp, tn, ds, names, codes, data, t, dt)
    if notes is not None:
        notes.extend(od.notes())
    return out


def _write_folder(folder: Path, tn: str, ds: Any, names: list[str], codes: list[str],
                  data: list[NDArray], t: NDArray, dt: float) -> None:
    attrs = dict(getattr(ds, "attrs", {}))
    lines = [_line("Data format", "ISO-MME"), _line("Version", "1.6"),
             _line("Test number", tn), _line("Test date", _NOVALUE),
             _line("Test type", "Rear impact sled test (simulation)"),
             _line("Laboratory name", _NOVALUE),
             _line("Test object", "Sled"), _line("Number of test objects", 1),
             _line("Comments", "Simulated with bmh (BMH rear-impact human model)"),
             _line("Comments", f"Model: {attrs.get('model_name', _NOVALUE)}"),
             _line("Comments", f"Environment: {attrs.get('environment_name', _NOVALUE)}"),
             _line("Comments", "Signs: SAE J211 (x forward, z down, +y rotation = "
                               "extension); loads of the lower on the upper body"),
             _line("Comments", "Data unfiltered (filter class 0), SI units")]
    (folder / f"{tn}.mme").write_text("".join(lines), encoding="utf-8")
    chdir = folder / "Channel"
    chdir.mkdir()
    chn = [_line("Instrumentation standard", "SAEJ211"),
           _line("Number of channels", len(names))]
    for k, (n, code) in enumerate(zip(names, codes, strict=True), start=1):
        chn.append(_line(f"Name of channel {k:03d}", f"{code} / {laboratory_name(n)}"))
    (chdir / f"{tn}.chn").write_text("".join(chn), encoding="utf-8")
    for k, (n, code, x) in enumerate(zip(names, codes, data, strict=True), start=1):
        spec = CHANNEL_SPECS[n]
        long_name = str(ds[n].attrs.get("long_name", n)).replace("\n", " ")
        imax, imin = int(np.argmax(x)), int(np.argmin(x))
        head = [_line("Channel code", code), _line("Laboratory channel code", laboratory_name(n)),
                _line("Name of the channel", long_name),
                _line("Data source", "calculation"),
                _line("Reference channel", "implicit"),
                _line("Direction", spec.direction),
                _line("Channel frequency class", _NOVALUE),
                _line("Unit", spec.unit), _line("Sampling interval", _num(_clean(dt))),
                _line("Time of first sample", _num(float(t[0]))),
                _line("Number of samples", x.size),
                _line("First global maximum value", _num(float(x[imax]))),
                _line("Time of maximum value", _num(float(t[imax]))),
                _line("First global minimum value", _num(float(x[imin]))),
                _line("Time of minimum value", _num(float(t[imin]))),
                _line("Dimension", spec.dimension), _line("Data status", "ok")]
        body = "\n".join(_num(v) for v in x.tolist())
        (chdir / f"{tn}.{k:03d}").write_text("".join(head) + body + "\n", encoding="utf-8")


# ---------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------
def _read_text(path: Path) -> str:
    raw = path.read_bytes()
    try:
        return raw.decode("utf-8")
    except UnicodeDecodeError:
        return raw.decode("iso-8859-1")


def _parse_header(lines: list[str], path: Path) -> tuple[dict[str, Any], int]:
    items: dict[str, Any] = {}
    k = 0
    for k, line in enumerate(lines):
        if ":" not in line:
            return items, k
        key, value = line.split(":", 1)
        key, value = key.strip(), value.strip()
        if not key:
            raise InputError(f"ISO-MME file {str(path)!r}: line {k + 1} {line!r} has no key; "
                             "expected 'key :value'")
        if key in items:
            prev = items[key]
            items[key] = [*prev, value] if isinstance(prev, list) else [prev, value]
        else:
            items[key] = value
    return items, len(lines)


def _float(items: dict[str, Any], key: str, path: Path) -> float:
    try:
        v = float(items[key])
    except KeyError:
        raise InputError(f"ISO-MME file {str(path)!r}: header item {key!r} is missing; "
                         "expected it in every channel file") from None
    except (TypeError, ValueError):
        raise InputError(f"ISO-MME file {str(path)!r}: {key} = {items[key]!r}; expected a "
                         "number") from None
    if not math.isfinite(v):
        raise InputError(f"ISO-MME file {str(path)!r}: {key} = {items[key]!r}; expected a "
                         "finite number")
    return v


def read_isomme(folder: str | os.PathLike[str]) -> MmeTest:
    """Read an ISO-MME test folder (``<test>.mme``, ``Channel*/<test>.chn`` and data files).

    Parameters
    ----------
    folder : path
        The test folder.

    Returns
    -------
    MmeTest
        Test information and channels (values in the units of their headers).

    Raises
    ------
    InputError
        Missing or malformed files.
    """
    root = Path(folder)
    if not root.is_dir():
        raise InputError(f"ISO-MME folder {str(root)!r} does not exist; expected a test folder")
    mmes = sorted(p for p in root.iterdir() if p.is_file() and p.suffix.lower() == ".mme")
    if len(mmes) != 1:
        raise InputError(f"ISO-MME folder {str(root)!r} holds {len(mmes)} .mme files; "
                         "expected exactly one")
    mme = mmes[0]
    tn = mme.stem
    info, _ = _parse_header(_read_text(mme).splitlines(), mme)
    chn = None
    for sub in sorted(p for p in root.iterdir() if p.is_dir()
                      and p.name.lower().startswith("channel")):
        for entry in sub.iterdir():
            if entry.name.lower() == f"{tn}.chn".lower():
                chn = entry
                break
        if chn is not None:
            break
    if chn is None:
        raise InputError(f"ISO-MME folder {str(root)!r}: 'Channel/{tn}.chn' is missing; "
                         "expected a channel index")
    index, _ = _parse_header(_read_text(chn).splitlines(), chn)
    try:
        n_ch = int(index["Number of channels"])
    except (KeyError, ValueError):
        raise InputError(f"ISO-MME file {str(chn)!r}: 'Number of channels' is missing or not "
                         "an integer; expected the channel count") from None
    files = {p.name.lower(): p for p in chn.parent.iterdir()}
    channels: dict[str, MmeChannel] = {}
    for k in range(1, n_ch + 1):
        p = files.get(f"{tn}.{k:03d}".lower())
        if p is None:
            raise InputError(f"ISO-MME folder {str(root)!r}: channel file '{tn}.{k:03d}' is "
                             f"missing; expected {n_ch} channel files")
        lines = _read_text(p).splitlines()
        head, start = _parse_header(lines, p)
        code = str(head.get("Channel code", ""))
        if not _CODE_RE.match(code):
            raise InputError(f"ISO-MME file {str(p)!r}: channel code {code!r} is malformed; "
                             "expected 16 characters from [A-Za-z0-9?]")
        dt = _float(head, "Sampling interval", p)
        t0 = _float(head, "Time of first sample", p)
        n = int(_float(head, "Number of samples", p))
        try:
            values = np.array([float(s) for s in lines[start:] if s.strip()], dtype=np.float64)
        except ValueError as exc:
            raise InputError(f"ISO-MME file {str(p)!r}: a sample is not a number ({exc}); "
                             "expected one number per line") from None
        if values.size != n:
            raise InputError(f"ISO-MME file {str(p)!r}: holds {values.size} samples but "
                             f"'Number of samples' is {n}; expected them equal")
        channels[code] = MmeChannel(code=code, name=str(head.get("Name of the channel", "")),
                                    unit=str(head.get("Unit", "")),
                                    time_s=t0 + dt * np.arange(n), values=values,
                                    header={key: (v if isinstance(v, str) else "; ".join(v))
                                            for key, v in head.items()})
    return MmeTest(test_number=tn, info=info, channels=channels)


def isomme_to_dataset(test: MmeTest) -> Any:
    """Turn an ISO-MME test written by bmh back into a responses dataset.

    Channels whose code matches a bmh channel (any position, filter class or human-model
    code) get their bmh name and unit back (rad -> deg for ``_deg`` channels); others keep
    their code as the variable name. All channels must share one time base.

    Parameters
    ----------
    test : MmeTest
        A test read by :func:`read_isomme`.

    Returns
    -------
    xarray.Dataset
        Variables on the dimension ``time_s`` with attrs ``units`` and ``iso_mme_code``.

    Raises
    ------
    InputError
        Channels with different time bases, or no channels.
    """
    import xarray as xr

    if not test.channels:
        raise InputError(f"ISO-MME test {test.test_number!r} has no channels; expected some")
    by_key = {}
    for name, spec in CHANNEL_SPECS.items():
        by_key[(spec.main, spec.fine1, spec.fine2, spec.dimension, spec.direction)] = name
    first = next(iter(test.channels.values()))
    t = first.time_s
    data_vars = {}
    for code, ch in test.channels.items():
        if ch.time_s.size != t.size or not np.allclose(ch.time_s, t, rtol=0.0,
                                                       atol=1e-9 * max(1.0, abs(t[-1]))):
            raise InputError(f"ISO-MME channel {code!r} has another time base than "
                             f"{first.code!r}; expected one common time base")
        key = (code[2:6], code[6:8], code[8:10], code[12:14], code[14])
        name = by_key.get(key, code)
        if name in CHANNEL_SPECS:
            values = ch.values / CHANNEL_SPECS[name].scale
            unit = "deg" if name.endswith("_deg") else _BMH_UNIT.get(ch.unit, ch.unit)
        else:
            values, unit = ch.values, ch.unit
        data_vars[name] = ("time_s", values, {"units": unit, "iso_mme_code": code,
                                              "long_name": ch.name})
    return xr.Dataset(data_vars, coords={"time_s": ("time_s", t, {"units": "s"})},
                      attrs={"iso_mme_test_number": test.test_number})
