"""Export the body tree of a case as a MuJoCo MJCF model (for cross-checks and viewing).

The export carries the kinematic forest (the occupant tree on its floating root and the
environment bodies -- the seat back -- on hinges fixed to the world = the sled), masses,
inertias, gravity and the linear joint springs (stiffness about the initial posture,
``springref``; for a recliner its elastic stiffness about its unloaded angle); the nonlinear
end stops, the recliner's yield,
time-varying damping, tone and contacts of the bmh core are *not* representable as plain
MJCF and are left out (a constant damping can be given). MuJoCo's z axis is up, which is
bmh's internal h; a bmh rotation (+ = rearward, counter-clockwise seen from the left) is a
MuJoCo hinge about -y.
"""

from __future__ import annotations

from xml.sax.saxutils import quoteattr

import numpy as np

from bmh.core import dynamics as dyn
from bmh.core.assemble import CoreModel


def to_mjcf(cm: CoreModel, *, damping: float | np.ndarray = 0.0, timestep: float = 1e-4,
            integrator: str = "Euler") -> str:
    """MJCF text of the case's body tree (qpos layout = bmh q: x, h, theta, joints)."""
    nb = cm.parent.size
    damp = np.broadcast_to(np.asarray(damping, dtype=float), (nb,))
    children: dict[int, list[int]] = {}
    for b in range(1, nb):
        if cm.parent[b] >= 0:
            children.setdefault(int(cm.parent[b]), []).append(b)

    def inertial(b: int) -> str:
        i = cm.inertia[b]
        return (f'<inertial pos="{cm.cgl[b, 0]:.17g} 0 {cm.cgl[b, 1]:.17g}" mass="{cm.mass[b]:.17g}" '
                f'diaginertia="{i:.17g} {i:.17g} {i:.17g}"/>')

    def body(b: int, indent: str) -> str:
        name = quoteattr(cm.body_names[b])
        lines = [f'{indent}<body name={name} pos="{cm.jpos[b, 0]:.17g} 0 {cm.jpos[b, 1]:.17g}">',
                 f"{indent}  {inertial(b)}",
                 f'{indent}  <joint name={quoteattr("j_" + cm.body_names[b])} type="hinge" axis="0 -1 0" '
                 f'stiffness="{cm.jl[b, dyn.JL_K]:.17g}" springref="{cm.jl[b, dyn.JL_QREF]:.17g}" '
                 f'damping="{damp[b]:.17g}" limited="false"/>']
        for c in children.get(b, []):
            lines.append(body(c, indent + "  "))
        lines.append(f"{indent}</body>")
        return "\n".join(lines)

    root = [f'    <body name={quoteattr(cm.body_names[0])} pos="0 0 0">',
            f"      {inertial(0)}",
            '      <joint name="root_x" type="slide" axis="1 0 0" limited="false"/>',
            '      <joint name="root_h" type="slide" axis="0 0 1" limited="false"/>',
            '      <joint name="root_theta" type="hinge" axis="0 -1 0" limited="false"/>']
    for c in children.get(0, []):
        root.append(body(c, "      "))
    root.append("    </body>")
    # environment bodies (seat back...) on hinges fixed to the sled = MuJoCo world; their
    # DOFs follow the occupant's in qpos as in bmh's q
    for b in range(1, nb):
        if cm.parent[b] < 0:
            root.append(body(b, "    "))
    return "\n".join([
        f'<mujoco model={quoteattr(cm.model.name)}>',
        '  <compiler angle="radian"/>',
        f'  <option timestep="{timestep:.17g}" gravity="0 0 {-cm.g:.17g}" integrator="{integrator}"/>',
        "  <worldbody>",
        *root,
        "  </worldbody>",
        "</mujoco>",
    ])
