"""Frozen, typed specifications of the occupant model and of the environment.

All values are SI (m, kg, s, rad, N, Pa). Coordinates are 2-vectors ``(x, h)`` in the
reference posture: x forward, h = -z up (the internal form of the SAE J211 axes; see
docs/conventions.md). The loader (:mod:`bmh.model.load`) is the only producer of specs.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    import numpy as np
    from numpy.typing import NDArray

Vec2 = tuple[float, float]


@dataclass(frozen=True, slots=True)
class Parameter:
    """One parameter as written in a file, for tables and reports."""

    path: str  # e.g. "joints.t3.stiffness"
    value: object  # as written (float or list)
    unit: str
    source: str
    bounds: tuple[float, float] | None = None  # as written (file unit), for calibration
    bounds_source: str = ""

    @property
    def source_class(self) -> str:
        return self.source.split(":", 1)[0].strip().lower()


@dataclass(frozen=True, slots=True)
class BodySpec:
    name: str
    mass: float  # [kg] total in the sagittal model (both sides for limbs)
    cg: Vec2  # [m] reference posture
    inertia: float  # [kg m^2] about the CG, about y (both sides)
    sides: int
    role: str = ""  # one of BODY_ROLES, or "" (the responses find the torso segments by role)


@dataclass(frozen=True, slots=True)
class JointSpec:
    name: str
    parent: str
    child: str
    centre: Vec2  # [m]
    stiffness: float  # [N m/rad]
    rom: Vec2  # [rad] (lower < 0 < upper) range of the joint angle from the initial posture
    end_stiffness: float  # [N m/rad]
    end_hardening: float  # [N m/rad^2]
    damping: tuple[float, float, float]  # A, B, C [N m s/rad]
    damping_times: tuple[float, float, float, float]  # t1..t4 [s]
    neck: bool
    law: str = "bmh_joint"  # name in bmh.laws.JOINT_LAWS
    #: a registered law's own parameters (key, SI value) (bmh.laws.register_joint_law)
    params: tuple[tuple[str, float], ...] = ()


#: landmark roles of model points (responses and criteria find landmarks by role)
LANDMARK_ROLES = ("t1", "ic", "oc", "head_cg", "head_top", "wrist", "hand_end", "ankle",
                  "heel", "toe", "buttock", "sacrum", "belt_lap", "belt_shoulder", "belt_chest")
#: roles a landmark gets when its point has no ``role`` key (the shipped point names)
DEFAULT_LANDMARK_ROLE = {"t1sp": "t1", "ic": "ic", "oc": "oc", "head_cg": "head_cg",
                         "head_top": "head_top", "wrist": "wrist", "hand_end": "hand_end",
                         "ankle": "ankle", "heel": "heel", "toe": "toe", "buttock": "buttock",
                         "sacrum": "sacrum", "belt_lap": "belt_lap", "belt_shoulder": "belt_shoulder",
                         "belt_chest": "belt_chest"}
#: landmark roles a belt segment may run over (the occupant's side of [belt.segments.*])
BELT_LANDMARK_ROLES = ("belt_lap", "belt_shoulder", "belt_chest")
#: landmark roles the responses need
REQUIRED_LANDMARK_ROLES = ("t1", "ic", "oc", "head_cg")
#: roles of occupant bodies: the paper's five torso segments TS1 (upper thoracic) .. TS5
#: (pelvis), whose rotations are its Table 4 and the responses' ``ts1_rot_deg`` ..
BODY_ROLES = ("ts1", "ts2", "ts3", "ts4", "ts5")
#: roles a body gets when its table has no ``role`` key (the shipped body names)
DEFAULT_BODY_ROLE = {r: r for r in BODY_ROLES}
#: roles of environment parts (planes, surfaces, bodies)
#: an environment's contact pair names a plane of the occupant model as ``occupant.NAME``
OCCUPANT_PLANE_PREFIX = "occupant."
PART_ROLES = ("seat_back", "seat_pan", "head_restraint", "floor", "cushion_front")


@dataclass(frozen=True, slots=True)
class PointSpec:
    name: str
    body: str
    at: Vec2  # [m]
    role: str = ""


@dataclass(frozen=True, slots=True)
class SurfaceSpec:
    name: str
    body: str
    top: Vec2  # [m]
    bottom: Vec2  # [m]
    breadth: float  # [m]
    law: str


@dataclass(frozen=True, slots=True)
class ContourSpec:
    """A circular contact contour of a body (the back of the head), approximated for the
    contact by ``segments`` chords of the arc from ``arc[0]`` to ``arc[1]`` [rad, from +x,
    counter-clockwise in (x, up)]; the chords are the surfaces ``<name>_1..N``."""

    name: str
    body: str
    centre: Vec2  # [m]
    radius: float  # [m]
    arc: Vec2  # [rad]
    segments: int
    breadth: float  # [m]
    law: str
    role: str = ""


@dataclass(frozen=True, slots=True)
class MeasuredCurve:
    """A measured loading/unloading curve pair, SI: abscissa (deflection [m] or rotation
    [rad]) and ordinate (force [N] or moment [N m]) of each branch, both in increasing
    abscissa; ``file`` the CSV it was read from, ``source`` its source entry."""

    loading: tuple[tuple[float, ...], tuple[float, ...]]
    unloading: tuple[tuple[float, ...], tuple[float, ...]]
    file: str = ""
    source: str = ""


@dataclass(frozen=True, slots=True)
class ContactLawSpec:
    """A contact law table. The Fig. 7 law's keys are fields (0 for another law); the
    common keys (damping, friction) every law has; a registered law's own parameters in
    ``params`` (key, SI value; bmh.laws.register_contact_law); a measured-curve law's
    curve in ``curve`` and its indenter area in ``params``."""

    name: str
    loading_linear: float = 0.0  # [Pa/m]
    loading_quadratic: float = 0.0  # [Pa/m^2]
    unloading_ratio: float = 0.0  # [1]
    unloading_offset: float = 0.0  # [m]
    hysteresis_slope: float = 0.0  # [Pa/m]
    damping: float = 0.0  # [Pa s/m]
    friction: float = 0.0  # [1]
    friction_velocity: float = 0.0  # [m/s]
    friction_stick_length: float = 0.0  # [m]
    law: str = "bmh_hysteresis"  # name in bmh.laws.CONTACT_LAWS
    params: tuple[tuple[str, float], ...] = ()
    curve: MeasuredCurve | None = None


@dataclass(frozen=True, slots=True)
class MuscleGroupSpec:
    """One active muscle group ([muscles.<name>], bmh.laws "active muscles"): its moment acts
    between the bodies ``upper`` and ``lower`` (an ancestor of upper), it senses the upper
    body's angle relative to the lower one or in space (``sense``), its law's parameters (SI,
    the law's schema order)."""

    name: str
    upper: str
    lower: str
    sense: str
    law: str
    params: tuple[tuple[str, float], ...]


@dataclass(frozen=True, slots=True)
class BeltSegmentSpec:
    """One straight belt segment ([belt.segments.<name>], bmh.laws "seat belt"): from the
    anchor [m] (in the sled frame, or at the design position of the seat body
    ``anchor_body``) to the occupant's landmark of role ``landmark`` and on to the ``buckle``
    (a second anchor, or None: the segment ends at the landmark); stiffness [N/m] = strands x
    webbing EA / webbing length, damping [N s/m], slack [m], retractor."""

    name: str
    landmark: str
    anchor: Vec2
    anchor_body: str | None
    stiffness: float
    damping: float
    slack: float
    retractor: bool
    buckle: Vec2 | None = None
    buckle_body: str | None = None
    #: a second landmark role the webbing runs over after ``landmark`` (None: none)
    landmark2: str | None = None


@dataclass(frozen=True, slots=True)
class ModelSpec:
    name: str
    root: str
    bodies: tuple[BodySpec, ...]  # topological order, root first
    joints: tuple[JointSpec, ...]  # joints[i] connects bodies[i+1] to its parent
    points: tuple[PointSpec, ...]
    surfaces: tuple[SurfaceSpec, ...]
    laws: tuple[ContactLawSpec, ...]
    parameters: tuple[Parameter, ...]
    source_path: str
    contours: tuple[ContourSpec, ...] = ()
    muscles: tuple[MuscleGroupSpec, ...] = ()
    #: contact planes on the occupant's own bodies ([contact_planes]: e.g. the top of the thighs
    #: the hands rest on), used by an environment that pairs a surface with one
    #: (``[contacts] pairs = [["hand", "occupant.thigh_top"]]``: :data:`OCCUPANT_PLANE_PREFIX`)
    planes: tuple[PlaneSpec, ...] = ()

    @property
    def total_mass(self) -> float:
        return sum(b.mass for b in self.bodies)

    def body_index(self, name: str) -> int:
        for i, b in enumerate(self.bodies):
            if b.name == name:
                return i
        raise KeyError(name)

    def joint(self, name: str) -> JointSpec:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)

    def point(self, name: str) -> PointSpec:
        for p in self.points:
            if p.name == name:
                return p
        raise KeyError(name)

    def body_with_role(self, role: str) -> str:
        """The name of the body with the role ``role`` (``ts1`` .. ``ts5``; KeyError if none)."""
        for b in self.bodies:
            if b.role == role:
                return b.name
        raise KeyError(role)

    def landmark(self, role: str) -> PointSpec:
        """The point with the landmark role ``role`` (t1, oc, head_cg, ic, ...)."""
        for p in self.points:
            if p.role == role:
                return p
        raise KeyError(role)

    def surface(self, name: str) -> SurfaceSpec:
        for s in self.surfaces:
            if s.name == name:
                return s
        raise KeyError(name)


@dataclass(frozen=True, slots=True)
class PlaneSpec:
    """A flat contact face of the environment. ``point``/``normal_angle`` in the sled
    frame at t = 0 (design position). ``body``: the environment body it is fixed to (None
    = the sled). ``bounded``: contact only within ``extent`` (the ``[seat.surfaces]`` of
    an environment); else the plane is unbounded and ``extent`` is what plots draw
    (``[seat.planes]``). ``foam``: name of the environment's foam law (None = rigid)."""

    name: str
    point: Vec2  # [m]
    normal_angle: float  # [rad] outward normal, from +x, positive = SAE rotation (toward up)
    extent: tuple[float, float] | None = None  # [m] along the tangent from point
    role: str = ""
    body: str | None = None
    bounded: bool = False
    foam: str | None = None


@dataclass(frozen=True, slots=True)
class EnvBodySpec:
    """A rigid environment body on its own hinge: fixed to the sled (the seat back about
    its recliner) or to another seat body (``parent``: a head restraint on its own hinge
    and spring on the seat back). hinge, cg in the sled frame at t = 0 [m]; law: name in
    bmh.laws.HINGE_LAWS with its SI parameters."""

    name: str
    role: str
    hinge: Vec2  # [m]
    mass: float  # [kg]
    cg: Vec2  # [m]
    inertia: float  # [kg m^2]
    law: str
    law_params: tuple[tuple[str, float], ...]
    top: Vec2 | None = None  # [m] top of the seat-back frame (head-restraint reach)
    parent: str | None = None  # seat body it is hinged to (None = the sled)
    curve: MeasuredCurve | None = None  # a measured moment-rotation curve (law recliner_curve)


@dataclass(frozen=True, slots=True)
class SeatingSpec:
    """``[seating]``: the seat adjustment the environment's ``[posture]`` is set up for
    (:mod:`bmh.core.seating` seats the occupant into any other one)."""

    back_angle: float | None  # [rad] seat-back face from vertical (+ reclined)
    cushion_angle: float | None  # [rad] cushion from horizontal (+ front up)


@dataclass(frozen=True, slots=True)
class ActiveHeadRestraintSpec:
    """``[head_restraint.active]``: the head restraint is a body of its own (``body``, made by the
    loader) on a hinge of the seat back (``parent``), a linkage stated as one pivot: at full
    travel the top of its front face has moved ``travel_forward`` [m] forward and ``travel_up``
    [m] up and the pad has tilted ``forward_tilt`` [rad] forward; the pivot that gives these is
    found when the pad is placed (bmh.core.assemble.place_head_restraint). The travel follows
    a smooth ramp over ``deployment_time`` [s] from the trigger and then locks (no return).
    Trigger: ``mode`` "reactive" -- the occupant's normal force on the seat back reaches
    ``trigger_load`` [N] -- or "pyrotechnic" -- at ``trigger_time`` [s] (a pre-crash or crash
    sensor firing an actuator). ``mass`` [kg], ``inertia`` [kg m^2] about its CG (the pad
    centre)."""

    body: str
    parent: str
    mode: str
    trigger_load: float | None
    trigger_time: float | None
    travel_forward: float
    travel_up: float
    forward_tilt: float
    deployment_time: float
    mass: float
    inertia: float


@dataclass(frozen=True, slots=True)
class HeadRestraintSpec:
    """A head restraint placed as labs specify it, after the occupant's equilibrium is
    known: ``backset`` [m] horizontal distance from the back of the head (rearmost point
    of the head contour) to the front face, ``height`` [m] top of the front face above the
    top of the head (negative: below), ``normal_angle`` [rad] of the front face (sled
    frame, t = 0), pad ``pad_height`` [m] of the flat front face and ``round_radius`` [m]
    of its rounded top and bottom edges (each drawn as two chamfer faces), on ``body``
    (the seat back), which it may reach up to ``max_reach`` [m] above the seat-back
    top. Its faces meet the occupant ``surfaces`` (default: the head contour)."""

    name: str
    body: str | None  # None: fixed to the sled
    backset: float
    height: float
    normal_angle: float
    pad_height: float
    thickness: float
    round_radius: float
    max_reach: float
    foam: str | None
    surfaces: tuple[str, ...]
    #: an active head restraint (None: the pad is fixed on ``body``); when given, ``body`` is
    #: its own body (``active.body``), hinged to the seat back
    active: ActiveHeadRestraintSpec | None = None


@dataclass(frozen=True, slots=True)
class PulseSpec:
    """Sled acceleration, tabulated on a uniform grid (SI)."""

    name: str
    #: as parsed, a tuple; the case pipeline keeps them as (read-only) arrays
    time_s: tuple[float, ...] | NDArray[np.float64]
    accel_m_s2: tuple[float, ...] | NDArray[np.float64]
    description: str


@dataclass(frozen=True, slots=True)
class EnvironmentSpec:
    name: str
    planes: tuple[PlaneSpec, ...]
    pairs: tuple[tuple[str, str], ...]  # (surface, plane)
    posture: tuple[tuple[str, float], ...]  # (joint, angle [rad]) from the reference posture
    pulse: PulseSpec
    frames: tuple[tuple[str, float], ...]  # (frame, mounting angle [rad])
    duration: float  # [s]
    dt: float  # [s]
    output_interval: float  # [s]
    integrator: str
    parameters: tuple[Parameter, ...]
    source_path: str
    bodies: tuple[EnvBodySpec, ...] = ()
    foams: tuple[ContactLawSpec, ...] = ()
    head_restraint: HeadRestraintSpec | None = None
    #: the occupant's root body is welded to the sled (fixed-root case, e.g. a head-neck on
    #: a prescribed T1); no seat equilibrium is solved
    root_fixed: bool = False
    #: occupant joints left free in the initial equilibrium (no posture-holding tone): their
    #: angle is solved with the root pose, so the limbs they carry rest on the seat under
    #: gravity (e.g. ``hip``: the thighs lie on the seat pan)
    relaxed_joints: tuple[str, ...] = ()
    #: the seat adjustment the posture is set up for (None: the posture is kept at any
    #: adjustment, the occupant is not re-seated)
    seating: SeatingSpec | None = None
    #: the seat belt's segments (empty: no belt)
    belt: tuple[BeltSegmentSpec, ...] = ()

    def frame_angle(self, name: str) -> float:
        return dict(self.frames).get(name, 0.0)

    def plane(self, name: str) -> PlaneSpec:
        for p in self.planes:
            if p.name == name:
                return p
        raise KeyError(name)
