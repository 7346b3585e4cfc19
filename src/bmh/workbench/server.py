"""The live seat workbench: a local web server that keeps one case warm and re-runs a variant
on every slider move (issue 24; docs/workbench.md).

Layers: the workbench sits above the case pipeline (:class:`bmh.case.Case`), the run writer
(:func:`bmh.run.run_case`), the protocols' scoring and the viewer's scene; nothing below
imports it. The web framework (FastAPI on Starlette, served by uvicorn) is imported only here.

Concurrency: one lock serialises the simulations (the Numba kernel uses one core; 2 cores are
shared); each request carries a per-client sequence number and a request that is older than
the newest one its client has sent is answered ``superseded`` without being run, so quick
slider moves never queue up behind each other (the page also debounces and draws only the
newest answer). A run that has started asks at each phase boundary (after the equilibrium,
the integration, the responses and the scoring) whether its client has sent a newer request
since, and stops there (answered ``superseded`` too).
"""

from __future__ import annotations

import hashlib
import ipaddress
import math
import secrets
import threading
import time
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from fastapi import Depends, FastAPI, HTTPException, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, HTMLResponse, JSONResponse
from pydantic import BaseModel, ConfigDict, Field

from bmh.case import Case, CaseSpec, Stopped
from bmh.errors import BmhError, InputError

__all__ = ["MAX_UPLOAD_BYTES", "MODEL_CHOICES", "Workbench", "create_app", "is_loopback"]

#: largest pulse CSV the page may upload [bytes]: a 1 ms-sampled 1 s pulse is ~30 kB, a
#: 0.1 ms-sampled one ~300 kB (estimate: 40 bytes a row); 1 MB leaves room and bounds memory
MAX_UPLOAD_BYTES = 1_000_000
#: warm cases kept (one per (occupant, pulse): each holds its compiled arrays, a few MB)
MAX_CASES = 8
#: uploaded pulses kept in memory
MAX_UPLOADS = 8
#: built-in pulses the page offers, besides the environment's own ("env")
PULSE_CHOICES = ("env", "euroncap-mid", "euroncap-high", "iiwpg-16", "fmvss202a")
#: the paths of the page's sliders (their start values come from the environment)
SLIDER_PATHS = ("head_restraint.backset", "head_restraint.height", "seat.bodies.seat_back.stiffness",
                "seat.bodies.seat_back.yield_moment", "seat.surfaces.seat_back_face.normal_angle",
                "seat.surfaces.cushion.normal_angle", "seat.foams.back_foam.loading_linear",
                "seat.planes.seat_back.normal_angle")
#: the occupants the page offers (one warm case per (occupant, pulse))
MODEL_CHOICES = ("bmh05f", "bmh50f", "bmh50m", "bmh95m", "bmh50m_active")
#: curves drawn (channel, label, factor from SI to the unit shown, unit)
CURVES = (
    ("head_rel_t1_rot_deg", "head-T1 angle", 1.0, "deg"),
    ("head_accel_x_m_s2", "head CG accel x", 1 / 9.80665, "g"),
    ("t1_accel_x_m_s2", "T1 accel x", 1 / 9.80665, "g"),
    ("upper_neck_fx_n", "upper neck Fx", 1.0, "N"),
    ("upper_neck_fz_n", "upper neck Fz", 1.0, "N"),
    ("upper_neck_my_nm", "upper neck My", 1.0, "N*m"),
    ("lower_neck_fx_n", "lower neck Fx", 1.0, "N"),
    ("lower_neck_fz_n", "lower neck Fz", 1.0, "N"),
    ("lower_neck_my_nm", "lower neck My", 1.0, "N*m"),
    ("head_restraint_force_n", "head-restraint force", 1.0, "N"),
)
#: samples of a curve sent to the page (every k-th sample of the record)
CURVE_POINTS = 300
#: animation frames sent to the page
FRAMES = 60


def is_loopback(host: str) -> bool:
    """True for a loopback address or ``localhost`` (the only hosts served without a token)."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _finite(x: Any) -> float | None:
    return float(x) if isinstance(x, (int, float)) and math.isfinite(x) else None


class Workbench:
    """The warm cases of one (model, environment) and the newest request of each client."""

    def __init__(self, model: str = "bmh50m", environment: str = "generic_seat",
                 out_dir: str | Path | None = None) -> None:
        self.model, self.environment = model, environment
        self.out_dir = Path(out_dir) if out_dir is not None else None
        self._cases: OrderedDict[str, Case] = OrderedDict()
        self._uploads: OrderedDict[str, tuple[str, np.ndarray, np.ndarray]] = OrderedDict()
        self._lock = threading.Lock()
        self._latest: dict[str, int] = {}
        self._seq_lock = threading.Lock()
        #: called as ``phase_hook(client, seq, phase)`` at each phase boundary of a run, just
        #: before the run asks whether it is stale (tests; None in use)
        self.phase_hook: Callable[[str, int, str], None] | None = None

    # ------------------------------------------------------------------ pulses and cases
    def add_upload(self, data: bytes, name: str) -> dict[str, Any]:
        """Parse an uploaded pulse CSV in memory (the checks of ``bmh run --pulse``); returns
        its pulse key ``upload:<digest>`` for :meth:`run`."""
        from bmh.env.pulse import parse_pulse_csv_bytes

        if len(data) > MAX_UPLOAD_BYTES:
            raise InputError(f"pulse file {name!r}: {len(data)} bytes, expected at most {MAX_UPLOAD_BYTES}")
        t, a = parse_pulse_csv_bytes(data, name)
        key = "upload:" + hashlib.blake2b(data, digest_size=8).hexdigest()
        with self._lock:  # the runs read this table
            self._uploads[key] = (name, t, a)
            self._uploads.move_to_end(key)
            while len(self._uploads) > MAX_UPLOADS:
                self._uploads.popitem(last=False)
        dv = float(np.trapezoid(a, t)) if t.size > 1 else 0.0
        return {"pulse": key, "name": name, "samples": int(t.size), "delta_v_kmh": dv * 3.6}

    def _pulse_arg(self, pulse: str) -> Any:
        if pulse == "env":
            return None
        if pulse.startswith("upload:"):
            if pulse not in self._uploads:
                raise InputError(f"pulse: {pulse!r}, expected an uploaded pulse of this session (upload it again)")
            _, t, a = self._uploads[pulse]
            return (t, a)
        if pulse in PULSE_CHOICES:
            from bmh.protocols.pulses import load_pulse

            return str(load_pulse(pulse).csv_path)
        raise InputError(f"pulse: {pulse!r}, expected one of {', '.join(PULSE_CHOICES)} or an uploaded pulse")

    def _model_arg(self, model: str | None) -> str:
        if model is None or model == self.model:
            return self.model
        if model not in MODEL_CHOICES:
            raise InputError(f"model: {model!r}, expected one of {', '.join(MODEL_CHOICES)}")
        return model

    def case(self, pulse: str, model: str | None = None) -> Case:
        """The warm case of (``model``, ``pulse``) (built, checked and equilibrated once);
        ``model`` None is the workbench's own occupant."""
        m = self._model_arg(model)
        key = f"{m}|{pulse}"
        hit = self._cases.get(key)
        if hit is None:
            hit = Case(CaseSpec(m, self.environment, pulse=self._pulse_arg(pulse)))
            self._cases[key] = hit
            while len(self._cases) > MAX_CASES:
                self._cases.popitem(last=False)
        self._cases.move_to_end(key)
        return hit

    def slider_values(self) -> dict[str, Any]:
        """The environment's values (file units) of the paths the page has sliders for."""
        params = self.case("env").params
        return {p: params[p][1].value for p in SLIDER_PATHS if p in params}

    # ------------------------------------------------------------------ runs
    def note_seq(self, client: str, seq: int) -> None:
        with self._seq_lock:
            if seq > self._latest.get(client, -1):
                self._latest[client] = seq

    def superseded(self, client: str, seq: int) -> bool:
        with self._seq_lock:
            return seq < self._latest.get(client, -1)

    def run(self, overrides: dict[str, float], pulse: str, seq: int = 0, client: str = "",
            model: str | None = None) -> dict[str, Any]:
        """One variant: criteria (coloured by the limits of the pulse's protocol), curves,
        outline frames, seating measures and timing; or ``{"superseded": true}`` when the
        client has sent a newer request, before this one started (``stopped_after`` None) or
        while it ran (``stopped_after``: the last phase it finished)."""
        self.note_seq(client, seq)
        t_wait = time.perf_counter()

        def stop(phase: str) -> bool:
            if self.phase_hook is not None:
                self.phase_hook(client, seq, phase)
            return self.superseded(client, seq)

        with self._lock:
            if self.superseded(client, seq):
                return {"seq": seq, "superseded": True, "stopped_after": None}
            t0 = time.perf_counter()
            case = self.case(pulse, model)
            try:
                # the summary's own criteria are not computed (~7 ms): the table shows the
                # protocol's measures, which read only the responses and the summary's contact events
                result = case.result(overrides, criteria=False, stop=stop)
                t1 = time.perf_counter()
                out = _payload(result, pulse, stop)
            except Stopped as exc:
                return {"seq": seq, "superseded": True, "stopped_after": exc.after}
            t2 = time.perf_counter()
        out["seq"] = seq
        out["superseded"] = False
        out["model"] = case.spec.model
        out["timing_ms"] = {"wait": 1e3 * (t0 - t_wait), "simulate": 1e3 * (t1 - t0), "payload": 1e3 * (t2 - t1),
                            "server": 1e3 * (t2 - t0),
                            **{f"case_{k}": 1e3 * v for k, v in result.timings_s.items()}}
        return out

    def save(self, overrides: dict[str, float], pulse: str, name: str, model: str | None = None) -> dict[str, Any]:
        """Write the variant's run folder (as ``bmh run`` writes it) and its environment file
        with the overrides set into ``--out``/``name``; nothing is written elsewhere."""
        from bmh.run import run_case

        if self.out_dir is None:
            raise InputError("save: the workbench was started without --out, expected --out DIR to save into")
        if not name or not all(c.isalnum() or c in "-_" for c in name) or len(name) > 64:
            raise InputError(f"save name: {name!r}, expected 1-64 letters, digits, '-' or '_'")
        target = self.out_dir / name
        _check_env_file_is_ours(target / "environment.toml")  # before anything is written
        m = self._model_arg(model)
        with self._lock:
            run_case(target / "run", m, self.environment, overrides=dict(overrides),
                     pulse=self._pulse_arg(pulse), plots=False, animation=False, viewer=True)
        env_file = _write_env_file(self.environment, overrides, target / "environment.toml")
        return {"run_dir": str(target / "run"), "environment_file": str(env_file) if env_file else None}


#: first line of an environment file the workbench saves: a file without it is not replaced
ENV_FILE_MARK = "# written by bmh workbench (Save): the environment with the page's values set"


def _check_env_file_is_ours(path: Path) -> None:
    """Refuse to replace ``path`` if it exists and bmh workbench did not write it."""
    if path.exists():
        try:
            first = path.read_text(encoding="utf-8").split("\n", 1)[0]
        except (OSError, UnicodeDecodeError):
            first = ""
        if first != ENV_FILE_MARK:
            raise InputError(f"save: {path} exists and was not written by bmh workbench; "
                             "expected a new name (bmh never replaces a file it did not write)")


def _write_env_file(environment: str, overrides: dict[str, float], path: Path) -> Path | None:
    """The environment file with the overrides' values set (the other entries, comments and
    layout kept; :func:`bmh.tomledit.set_entries`); None when an override is not in it."""
    from importlib import resources

    from bmh.model import load as loader
    from bmh.tomledit import literal, set_entries

    epath, builtin = loader._resolve(environment, loader.BUILTIN_ENVIRONMENTS)
    if builtin is not None:
        text = resources.files("bmh.data").joinpath(builtin).read_text(encoding="utf-8")
    else:
        assert epath is not None
        text = Path(epath).read_text(encoding="utf-8-sig")
    edits = {k: {"value": literal(repr(float(v))),
                 "source": lambda was: f"user: set in bmh workbench (the value before had the source: {was})"}
             for k, v in overrides.items()}
    new, missing = set_entries(text, edits)
    if missing:
        return None
    _check_env_file_is_ours(path)
    tmp = path.with_name(path.name + ".tmp")  # complete or absent: written aside, then moved in
    tmp.write_text(ENV_FILE_MARK + "\n" + new, encoding="utf-8")
    tmp.replace(path)
    return path


def _protocol_pulse(pulse: str) -> str | None:
    """The built-in pulse name of a page's pulse that is a protocol's own, else None ("env",
    an upload)."""
    return pulse if pulse in PULSE_CHOICES and pulse != "env" else None


def _score(result: Any, pulse: str) -> dict[str, Any]:
    """The run assessed by the protocol whose pulse was chosen (:func:`bmh.protocols.assess_run`:
    Euro NCAP Rear-Mid / Rear-High, IIHS/IIWPG, FMVSS 202a); the environment's own pulse and
    an uploaded one by the Euro NCAP Rear-Mid limits, as a guide."""
    from bmh.protocols import assess_run

    return assess_run(result.responses, result.summary, _protocol_pulse(pulse))


def _limit_text(c: dict[str, Any]) -> str:
    """The limits of one criterion of a score entry, as the protocol gives them (units of the
    protocol); "" when the criterion has none."""
    unit = "" if c.get("unit") in (None, "1") else " " + str(c.get("unit"))
    if c.get("hpl") is not None and c.get("lpl") is not None:  # Euro NCAP: bands from HPL to LPL
        return f"HPL {c['hpl']:g} / LPL {c['lpl']:g}{unit}"
    if c.get("capping_limit") is not None:
        return f"capping {c['capping_limit']:g}{unit}"
    if c.get("limit") is not None:  # FMVSS 202a: one limit
        return f"<= {c['limit']:g}{unit}"
    if c.get("thresholds"):  # IIWPG: thresholds bmh could not verify
        tu = c.get("threshold_unit") or ""
        return " / ".join(f"{t:g}" for t in c["thresholds"]) + f" {tu} (unverified)"
    return ""


#: the colour of a criterion with a verdict (FMVSS 202a: within or beyond its limit)
_VERDICT_COLOUR = {"within the limit": "green", "exceeds the limit": "red"}


def _criteria_rows(result: Any, score: dict[str, Any]) -> list[dict[str, Any]]:
    rows = []
    for k, c in score.get("criteria", {}).items():
        colour = c.get("colour") or _VERDICT_COLOUR.get(c.get("verdict") or "")
        rows.append({"name": k, "value": _finite(c.get("value")), "unit": c.get("unit", ""),
                     "colour": colour, "score_pct": _finite(c.get("score_pct")),
                     "higher_limit": _finite(c.get("hpl")), "lower_limit": _finite(c.get("lpl")),
                     "limits": _limit_text(c), "verdict": c.get("verdict")})
    crit = result.summary.get("criteria", {})
    for k in ("NIC", "Nkm", "NDC"):
        if k in crit and _finite(crit[k].get("value")) is not None and not any(r["name"] == k for r in rows):
            rows.append({"name": k, "value": _finite(crit[k].get("value")), "unit": crit[k].get("unit", ""),
                         "colour": None, "score_pct": None, "higher_limit": None, "lower_limit": None,
                         "limits": "", "verdict": None})
    return rows


def _protocol_entry(a: dict[str, Any]) -> dict[str, Any]:
    """What the page says about the limits: which protocol and pulse, own pulse or a guide,
    points (a scored protocol) or values against limits, and the protocol's own caveats."""
    from bmh.protocols import get_protocol

    sc = a["score"]
    multi = len(get_protocol(a["protocol"]).pulses) > 1
    label = a["title"] + (f", {a['pulse_title']}" if multi else "")
    status = sorted({str(c["threshold_status"]) for c in sc.get("criteria", {}).values() if c.get("threshold_status")})
    return {"name": a["protocol"], "title": a["title"], "pulse_key": a["pulse_key"], "limits_of": label,
            "own_pulse": a["own_pulse"], "scored": a["scored"], "status": status, "notes": a["notes"],
            "points": _finite(sc.get("points")), "max_points": _finite(sc.get("max_points")),
            "no_head_restraint_contact": sc.get("no_head_restraint_contact"),
            "geometry": _geometry_entry(a.get("geometry"))}


def _geometry_entry(g: dict[str, Any] | None) -> dict[str, Any] | None:
    """The protocol's static geometry score of the seat (Euro NCAP: both front seats taken
    identical), or None for a protocol without one."""
    if g is None:
        return None
    return {"assessed": bool(g.get("assessed")), "points": _finite(g.get("points")),
            "max_points": _finite(g.get("max_points")), "reason": g.get("reason"),
            "backset_mm": _finite(g.get("backset_mm")), "effective_height_mm": _finite(g.get("effective_height_mm"))}


def _xz(v: Any, i: int) -> float | None:
    return _finite(v[i]) if isinstance(v, (list, tuple)) and len(v) == 2 else None


def _seating(seat: dict[str, Any]) -> dict[str, Any]:
    """The static geometry of the seated occupant at t = 0 (the run summary's ``seat``; mm,
    deg): H-point, backset, head-restraint height, seat-back, cushion and torso angles and the
    Euro NCAP effective height (:func:`bmh.protocols.scoring.effective_height_mm`)."""
    from bmh.protocols.scoring import effective_height_mm

    hp = seat.get("h_point_xz_mm")
    return {"h_point_x_mm": _xz(hp, 0), "h_point_z_mm": _xz(hp, 1),
            "backset_mm": _finite(seat.get("backset_mm")), "head_restraint_height_mm": _finite(seat.get("height_mm")),
            "effective_height_mm": _finite(effective_height_mm(seat)),
            "back_angle_deg": _finite(seat.get("back_angle_deg")),
            "cushion_angle_deg": _finite(seat.get("cushion_angle_deg")),
            "torso_angle_deg": _finite(seat.get("torso_angle_deg")),
            "head_angle_deg": _finite(seat.get("head_angle_deg")),
            "head_restraint": bool(seat.get("head_restraint"))}


def _payload(result: Any, pulse: str, stop: Callable[[str], bool] | None = None) -> dict[str, Any]:
    from bmh.viz.scene import scene, scene_json

    score = _score(result, pulse)
    if stop is not None and stop("scoring"):
        raise Stopped("scoring")
    ds = result.responses
    t = np.asarray(ds["time_s"].values, dtype=float)
    k = max(1, math.ceil(t.size / CURVE_POINTS))
    idx = np.arange(0, t.size, k)
    curves = {"t_ms": np.round(t[idx] * 1e3, 3).tolist(), "series": []}
    for ch, label, factor, unit in CURVES:
        if ch in ds.variables:
            y = np.asarray(ds[ch].values, dtype=float)[idx] * factor
            curves["series"].append({"channel": ch, "label": label, "unit": unit,
                                     "y": np.round(np.nan_to_num(y), 4).tolist()})
    sc = scene(ds, "the workbench")
    fk = max(1, math.ceil(sc.t_s.size / FRAMES))
    fidx = np.arange(0, sc.t_s.size, fk)
    import json

    sj = json.loads(scene_json(sc))
    anim = {"nodes": sj["nodes"], "edges": sj["edges"], "seats": sj["seats"], "pivot": sj["pivot"],
            "limits": sj["limits"], "t_ms": np.round(sc.t_s[fidx] * 1e3, 2).tolist(),
            "x": np.round(sc.x_mm[fidx], 1).tolist(), "z": np.round(sc.z_mm[fidx], 1).tolist(),
            "seat_rot": None if sc.seat_rot_rad is None else np.round(sc.seat_rot_rad[fidx], 5).tolist()}
    seat = result.summary.get("seat", {})
    return {"criteria": _criteria_rows(result, score["score"]), "curves": curves, "animation": anim,
            "protocol": _protocol_entry(score),
            "seating": _seating(seat),
            "seat": {k: (_finite(v) if isinstance(v, (int, float)) else v) for k, v in seat.items()
                     if isinstance(v, (int, float, str)) or v is None},
            "warnings": list(result.summary.get("warnings", []))}


# ---------------------------------------------------------------------- the web app
#: a parameter value of a request: a finite JSON number (no string, no boolean, no NaN/Infinity)
Number = Annotated[float, Field(strict=True, allow_inf_nan=False)]


class RunRequest(BaseModel):
    """POST /api/run: the variant (overrides in the file units, by --set path), its pulse, the
    client's sequence number (a newer one supersedes it) and the client's id."""

    model_config = ConfigDict(extra="forbid")
    overrides: dict[str, Number] = Field(default_factory=dict)
    pulse: str = "env"
    model: str | None = Field(default=None, max_length=64)
    seq: int = 0
    client: str = Field(default="", max_length=64)

class SaveRequest(BaseModel):
    """POST /api/save: the variant and the name of its folder in --out."""

    model_config = ConfigDict(extra="forbid")
    overrides: dict[str, Number] = Field(default_factory=dict)
    pulse: str = "env"
    model: str | None = Field(default=None, max_length=64)
    name: str = Field(max_length=64)


def create_app(bench: Workbench, token: str | None = None) -> Any:
    """The FastAPI app of ``bench``; with ``token`` every request must carry it (header
    ``X-Bmh-Token``, query ``token=`` or the cookie the page gets from ``/?token=``)."""
    static = Path(__file__).with_name("static")

    def check_token(request: Request) -> None:
        host = request.headers.get("host", "")
        origin = request.headers.get("origin")
        if origin is not None and origin.split("://", 1)[-1] != host:
            # a page of another site posting to the workbench from the user's browser
            raise HTTPException(status_code=403, detail=f"origin {origin!r}: expected this server's own page")
        if token is None:
            name = host.rsplit(":", 1)[0] if not host.endswith("]") else host
            if not is_loopback(name.strip("[]")):
                # loopback served under another name: a DNS-rebinding page, not the user's tab
                raise HTTPException(status_code=403, detail=f"host {host!r}: expected a loopback address")
            return
        given = (request.headers.get("x-bmh-token") or request.query_params.get("token")
                 or request.cookies.get("bmh_token") or "")
        if not secrets.compare_digest(given.encode(), token.encode()):
            raise HTTPException(status_code=401, detail="token missing or wrong (start the page from the URL "
                                                        "bmh workbench printed)")

    app = FastAPI(title="bmh workbench", docs_url=None, redoc_url=None, openapi_url=None,
                  dependencies=[Depends(check_token)])

    @app.exception_handler(BmhError)
    async def _bmh_error(request: Request, exc: BmhError) -> JSONResponse:
        return JSONResponse({"error": str(exc)}, status_code=422)

    @app.exception_handler(RequestValidationError)
    async def _bad_body(request: Request, exc: RequestValidationError) -> JSONResponse:
        # the type, place and message of each problem; not the input echoed back (a NaN
        # input could not even be written as JSON)
        return JSONResponse({"detail": [{"type": e.get("type"), "loc": list(e.get("loc", ())), "msg": e.get("msg")}
                                        for e in exc.errors()]}, status_code=422)

    @app.get("/", response_class=HTMLResponse)
    def index(request: Request) -> Any:
        resp = HTMLResponse((static / "index.html").read_text(encoding="utf-8"))
        if token is not None:
            resp.set_cookie("bmh_token", token, httponly=True, samesite="strict")
        return resp

    @app.get("/static/{name}")
    def static_file(name: str) -> Any:
        allowed = {p.name for p in static.iterdir() if p.is_file()}
        if name not in allowed:
            raise HTTPException(status_code=404, detail="no such file")
        return FileResponse(static / name)

    @app.get("/api/info")
    def info() -> dict[str, Any]:
        return {"model": bench.model, "environment": bench.environment, "pulses": list(PULSE_CHOICES),
                "models": list(dict.fromkeys((bench.model, *MODEL_CHOICES))),
                "values": bench.slider_values(),
                "can_save": bench.out_dir is not None, "max_upload_bytes": MAX_UPLOAD_BYTES}

    @app.post("/api/run")
    def run(req: RunRequest) -> JSONResponse:
        # encoded by json.dumps directly: FastAPI's generic encoder of the returned dict costs
        # ~6 ms more for the ~80 kB answer (measured), a twentieth of a run
        return JSONResponse(bench.run(dict(req.overrides), req.pulse, req.seq, req.client, req.model))

    @app.post("/api/pulse")
    async def upload(request: Request) -> dict[str, Any]:
        name = request.query_params.get("name", "upload.csv")[:128]
        size = int(request.headers.get("content-length") or 0)
        if size > MAX_UPLOAD_BYTES:
            raise InputError(f"pulse file {name!r}: {size} bytes, expected at most {MAX_UPLOAD_BYTES}")
        data = b""
        async for chunk in request.stream():
            data += chunk
            if len(data) > MAX_UPLOAD_BYTES:
                raise InputError(f"pulse file {name!r}: more than {MAX_UPLOAD_BYTES} bytes, expected at most "
                                 f"{MAX_UPLOAD_BYTES}")
        return bench.add_upload(data, name)

    @app.post("/api/save")
    def save(req: SaveRequest) -> dict[str, Any]:
        return bench.save(dict(req.overrides), req.pulse, req.name, req.model)

    return app


def serve(bench: Workbench, host: str = "127.0.0.1", port: int = 0, token: str | None = None,
          ready: Any = None) -> None:
    """Serve ``bench`` with uvicorn until interrupted; ``ready(url)`` is called once listening."""
    import socket

    import uvicorn

    if not is_loopback(host) and not token:
        raise InputError(f"--host {host}: not a loopback address, expected --token TOKEN to serve on a network")
    sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    sock.bind((host, port))
    real_port = sock.getsockname()[1]
    app = create_app(bench, token)
    # ws="none": the page uses plain HTTP; uvicorn would otherwise import a websockets module
    config = uvicorn.Config(app, log_level="warning", access_log=False, ws="none")
    server = uvicorn.Server(config)
    shown = f"[{host}]" if ":" in host else host
    url = f"http://{shown}:{real_port}/" + (f"?token={token}" if token else "")
    if ready is not None:
        ready(url)
    server.run(sockets=[sock])


class Running:
    """A workbench served from a background thread (tests, the latency benchmark)."""

    def __init__(self, bench: Workbench, host: str = "127.0.0.1", token: str | None = None) -> None:
        import socket

        import uvicorn

        self._sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        self._sock.bind((host, 0))
        port = self._sock.getsockname()[1]
        self.url = f"http://{host}:{port}/"
        self._server = uvicorn.Server(uvicorn.Config(create_app(bench, token), log_level="warning", access_log=False,
                                                   ws="none"))
        self._thread = threading.Thread(target=self._server.run, kwargs={"sockets": [self._sock]}, daemon=True)
        self._thread.start()
        t_end = time.monotonic() + 30.0
        while not self._server.started:
            if time.monotonic() > t_end or not self._thread.is_alive():
                raise RuntimeError("the workbench server did not start within 30 s")
            time.sleep(0.02)

    def stop(self) -> None:
        self._server.should_exit = True
        self._thread.join(timeout=10.0)
        self._sock.close()
