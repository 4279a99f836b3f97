"""The tire: wheel body, tire geometry and (the contact tire, ``[multibody.tire] model =
"contact"``) its contact with the pad under it.

``wheel_c`` turns on the hinge ``spin_c`` (about +y; positive = rolling forward); the tire is the
ellipsoid geom ``tire_c`` (semi-axes R, width/2, R) in an explicit contact pair with the pad
``pad_c`` (``cosim.vehicle.rig``); the touch sensor's zone ``tire_zone_c`` encloses it.

The contact is a linear spring-damper: ``solimp`` at its minimum impedance and a direct
``solref = (-k', -b')`` with ``k' = k_tire * invweight0(wheel)`` and ``b' = c_tire *
invweight0(wheel)`` (one contact; the pad is mocap, invweight 0), so the contact force per unit
penetration is k_tire and per unit penetration rate c_tire; ``condim = 3`` with MuJoCo's
Coulomb friction gives the horizontal forces. The Magic Formula tire has no contact: its force
element (``cosim.vehicle.tire_force``) gives the vertical force too, relative to the road.
"""

from __future__ import annotations

from cosim.vehicle.geometry import inertial

TIRE_SOLIMP = "0.0001 0.0001 0.001 0.5 2"  # minimum impedance: a linear contact spring


def wheel_xml(c: str, tire: dict) -> str:
    """The wheel body of corner ``c`` (in the template's ``hub_c``) from ``[multibody.tire]``."""
    r, w = tire["radius"], tire["width"]
    return f"""
          <body name="wheel_{c}">
            {inertial([0, 0, 0], tire["wheel_mass"], tire["wheel_inertia"])}
            <joint name="spin_{c}" type="hinge" axis="0 1 0"/>
            <geom name="tire_{c}" type="ellipsoid" size="{r:.9g} {w / 2:.9g} {r:.9g}"
                  rgba=".1 .1 .1 1"/>
            <geom type="box" size="{r * 0.7:.9g} {w / 2 + 0.002:.9g} 0.02" rgba=".8 .8 .8 1"/>
            <site name="tire_zone_{c}" type="sphere" size="{1.1 * r:.9g}" rgba="0 0 0 0"/>
          </body>"""


def contact_xml(c: str, solref: tuple[float, float], friction: float) -> str:
    """The contact pair of tire ``c`` and its pad, direct ``solref`` (k', b') (docstring),
    Coulomb ``friction``."""
    k, b = solref
    mu = friction
    return (
        f'\n    <pair geom1="tire_{c}" geom2="pad_{c}" condim="3" '
        f'friction="{mu} {mu} 0.005 0.0001 0.0001" solref="{-k:.9g} {-b:.9g}" '
        f'solimp="{TIRE_SOLIMP}"/>'
    )


def contact_solref(rate: float, damping: float, invweight: float) -> tuple[float, float]:
    """The direct solref (k', b') giving contact ``rate`` (N/m) and ``damping`` (N s/m) on a
    wheel of inverse weight ``invweight`` (``body_invweight0``)."""
    return rate * invweight, damping * invweight
