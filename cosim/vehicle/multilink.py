"""Five-link (multilink) suspension template.

Corner ``c``: ``knuckle_c`` on three slides and a ball joint (6 DOF) held by five spatial tendons
``link1_c`` .. ``link5_c`` at their design lengths (``equality tendon``), from the chassis points
``link_chassis`` to the knuckle points ``link_knuckle`` (same order). Tendons rather than rod
bodies: the same kinematics without the rods' spurious spin DOFs, and cheaper; the links' masses
are lumped into the knuckle. The strut's lower end is on the knuckle. With ``bushings`` each link's
length is held by a spring instead (``cosim.vehicle.bushing.link_attributes``), with ``top_mount``
the strut's top mount is compliant. Hardpoints: chassis frame at design, left side
(``cosim.vehicle.geometry``).
"""

from __future__ import annotations

from cosim.vehicle import bushing, strut
from cosim.vehicle.geometry import inertial, mirror, vec
from cosim.vehicle.suspension import CornerXml

N_LINKS = 5
TABLE = {
    "wheel_centre": (3,),
    "link_chassis": (N_LINKS, 3),
    "link_knuckle": (N_LINKS, 3),
    "knuckle_mass": (),
    "knuckle_inertia": (3,),
}


def corner_xml(
    c: str,
    geo: dict,
    wheel: str,
    setting: strut.StrutSetting,
    *,
    bushings: bushing.Bushing | None = None,
    top_mount: bushing.TopMount | None = None,
) -> CornerXml:
    wc = mirror(geo["wheel_centre"], c)
    inner = [mirror(p, c) for p in geo["link_chassis"]]
    outer = [mirror(p, c) for p in geo["link_knuckle"]]
    sites_in = "".join(
        f'\n      <site name="link{i}_in_{c}" pos="{vec(p)}" size="0.01"/>'
        for i, p in enumerate(inner, 1)
    )
    sites_out = "".join(
        f'\n        <site name="link{i}_out_{c}" pos="{vec(p - wc)}" size="0.01"/>'
        for i, p in enumerate(outer, 1)
    )
    top, bottom = mirror(geo["strut_top"], c), mirror(geo["strut_bottom"], c)
    body = f"""
      <site name="body_{c}" pos="{vec(wc)}" size="0.01"/>{sites_in}
      <body name="knuckle_{c}" pos="{vec(wc)}">
        {inertial([0, 0, 0], geo["knuckle_mass"], geo["knuckle_inertia"])}
        <joint name="knuckle_x_{c}" type="slide" axis="1 0 0"/>
        <joint name="knuckle_y_{c}" type="slide" axis="0 1 0"/>
        <joint name="knuckle_z_{c}" type="slide" axis="0 0 1"/>
        <joint name="knuckle_rot_{c}" type="ball"/>
        <geom type="box" size="0.06 0.03 0.12" rgba=".5 .5 .6 1"/>{sites_out}
        <site name="wheel_centre_{c}" size="0.01"/>
        <body name="hub_{c}">{wheel}
        </body>
      </body>{strut.body_xml(c, top, bottom, geo, setting, top_mount)}"""
    equality = strut.end_xml(c, top, bottom, f"knuckle_{c}")
    spring = ""
    if bushings is None:  # ideal links: each at its design length
        equality += "".join(
            f'\n    <tendon name="link{i}_{c}" tendon1="link{i}_{c}"/>'
            for i in range(1, N_LINKS + 1)
        )
    else:  # a bushing at each end: the link's length on a spring
        spring = bushing.link_attributes(bushings)
    tendons = "".join(
        f'\n    <spatial name="link{i}_{c}" width="0.01"{spring}><site site="link{i}_in_{c}"/>'
        f'<site site="link{i}_out_{c}"/></spatial>'
        for i in range(1, N_LINKS + 1)
    )
    return CornerXml(body, equality, tendons)
