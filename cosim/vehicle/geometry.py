"""Corner names, the body frame's left/right mirror and the MJCF number formatting every part
of the multibody car uses.

Frames: the chassis body frame has its origin at the CG, x forward, y left, z up, and is level at
design ride height, where every hardpoint is given. Parameter files store the left side only; a
right corner (``fr``, ``rr``) mirrors it (y -> -y).
"""

from __future__ import annotations

import numpy as np

CORNERS = ("fl", "fr", "rl", "rr")
AXLES = ("front", "rear")


def axle(corner: str) -> str:
    """The axle of ``corner``, "front" or "rear": its ``[multibody.<axle>]`` table."""
    return "rear" if corner.startswith("r") else "front"


def side(corner: str) -> float:
    """+1 on the left, -1 on the right."""
    return 1.0 if corner.endswith("l") else -1.0


def mirror(point, corner: str) -> np.ndarray:
    """A left-side point of the parameter file at ``corner`` (y mirrored on the right)."""
    x, y, z = point
    return np.array([x, side(corner) * y, z], dtype=float)


def vec(p) -> str:
    """Numbers as MJCF text (9 significant digits)."""
    return " ".join(f"{x:.9g}" for x in np.ravel(p))


def unit(p) -> np.ndarray:
    p = np.asarray(p, dtype=float)
    return p / np.linalg.norm(p)


def inertial(pos, mass: float, inertia) -> str:
    """An ``<inertial>`` element: centre of mass ``pos``, principal inertias along body axes."""
    return f'<inertial pos="{vec(pos)}" mass="{mass:.9g}" diaginertia="{vec(inertia)}"/>'


def camber_toe(spin_axis, corner: str) -> tuple[float, float]:
    """Camber and toe (rad) of ``corner``'s wheel from its spin axis (a unit vector in the
    chassis frame, the wheel body's y axis): camber positive with the top of the wheel outboard,
    toe positive toe-in."""
    outboard = side(corner) * np.asarray(spin_axis, dtype=float)
    camber = float(np.arcsin(-outboard[2]))
    toe = float(np.arctan2(outboard[0], np.hypot(outboard[1], outboard[2])))
    return camber, toe


def contact_centre(wheel_centre, spin_axis, ground_z: float) -> np.ndarray:
    """Where the wheel's mid-plane meets the ground plane ``z = ground_z`` straight below the
    wheel centre: along the wheel-plane direction closest to straight down."""
    down = np.array([0.0, 0.0, -1.0])
    radial = down - (down @ spin_axis) * spin_axis
    radial /= np.linalg.norm(radial)
    return wheel_centre + radial * (wheel_centre[2] - ground_z) / -radial[2]
