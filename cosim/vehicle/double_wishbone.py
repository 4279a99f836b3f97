"""Double wishbone (short/long arm) suspension template.

Bodies of corner ``c``: ``lca_c`` and ``uca_c`` on hinges along their inner pivot axes;
``upright_c`` on a ball joint ``lbj_c`` at the lower ball joint; ``connect`` ``ubj_c`` closes the
upper arm's outer point to the upright. The tie rod is the spatial tendon ``tie_rod_c`` held at
its design length by ``equality tendon``. Its inner point is the site ``tie_rod_inner_c``: on the
chassis (steering locked), or with ``rack=True`` the steering rack's (``cosim.vehicle.steering``,
which builds that site). The strut's lower end is on the lower arm. With ``bushings`` each arm's
inner pivots are compliant (``cosim.vehicle.bushing.pivot_xml``), with ``top_mount`` the strut's
top mount. Hardpoints: chassis frame at design, left side (``cosim.vehicle.geometry``).
"""

from __future__ import annotations

from cosim.vehicle import bushing, strut
from cosim.vehicle.geometry import inertial, mirror, unit, vec
from cosim.vehicle.suspension import CornerXml

TABLE = {
    "wheel_centre": (3,),
    "lca_inner_front": (3,),
    "lca_inner_rear": (3,),
    "lca_outer": (3,),
    "uca_inner_front": (3,),
    "uca_inner_rear": (3,),
    "uca_outer": (3,),
    "tie_rod_inner": (3,),
    "tie_rod_outer": (3,),
    "lca_mass": (),
    "lca_inertia": (3,),
    "uca_mass": (),
    "uca_inertia": (3,),
    "upright_mass": (),
    "upright_inertia": (3,),
}


def corner_xml(
    c: str,
    geo: dict,
    wheel: str,
    setting: strut.StrutSetting,
    *,
    rack: bool = False,
    bushings: bushing.Bushing | None = None,
    top_mount: bushing.TopMount | None = None,
) -> CornerXml:
    pt = {k: mirror(v, c) for k, v in geo.items() if isinstance(v, list) and len(v) == 3}
    lif, lir, lo = pt["lca_inner_front"], pt["lca_inner_rear"], pt["lca_outer"]
    uif, uir, uo = pt["uca_inner_front"], pt["uca_inner_rear"], pt["uca_outer"]
    wc = pt["wheel_centre"]
    top, bottom = pt["strut_top"], pt["strut_bottom"]
    inner = pt["tie_rod_inner"]
    lca_bushings = uca_bushings = ""
    if bushings is not None:  # the arms' inner pivots on bushings
        lca_bushings = bushing.pivot_xml("lca", c, lif, lir, lif, bushings)
        uca_bushings = bushing.pivot_xml("uca", c, uif, uir, uif, bushings)
    chassis_site = (
        "" if rack else f'<site name="tie_rod_inner_{c}" pos="{vec(inner)}" size="0.01"/>'
    )
    body = f"""
      {chassis_site}
      <site name="body_{c}" pos="{vec(wc)}" size="0.01"/>
      <body name="lca_{c}" pos="{vec(lif)}">
        {inertial((lir + lo - 2 * lif) / 3, geo["lca_mass"], geo["lca_inertia"])}{lca_bushings}
        <joint name="lca_{c}" type="hinge" axis="{vec(unit(lir - lif))}"/>
        <geom type="capsule" fromto="0 0 0 {vec(lo - lif)}" size="0.015"/>
        <geom type="capsule" fromto="{vec(lir - lif)} {vec(lo - lif)}" size="0.015"/>
        <body name="upright_{c}" pos="{vec(lo - lif)}">
          {inertial(wc - lo, geo["upright_mass"], geo["upright_inertia"])}
          <joint name="lbj_{c}" type="ball"/>
          <geom type="capsule" fromto="0 0 0 {vec(uo - lo)}" size="0.02" rgba=".5 .5 .6 1"/>
          <site name="tie_rod_outer_{c}" pos="{vec(pt["tie_rod_outer"] - lo)}" size="0.01"/>
          <site name="wheel_centre_{c}" pos="{vec(wc - lo)}" size="0.01"/>
          <body name="hub_{c}" pos="{vec(wc - lo)}">{wheel}
          </body>
        </body>
      </body>
      <body name="uca_{c}" pos="{vec(uif)}">
        {inertial((uir + uo - 2 * uif) / 3, geo["uca_mass"], geo["uca_inertia"])}{uca_bushings}
        <joint name="uca_{c}" type="hinge" axis="{vec(unit(uir - uif))}"/>
        <geom type="capsule" fromto="0 0 0 {vec(uo - uif)}" size="0.012"/>
        <geom type="capsule" fromto="{vec(uir - uif)} {vec(uo - uif)}" size="0.012"/>
      </body>{strut.body_xml(c, top, bottom, geo, setting, top_mount)}"""
    ubj = f'<connect name="ubj_{c}" body1="uca_{c}" body2="upright_{c}" anchor="{vec(uo - uif)}"/>'
    strut_end = strut.end_xml(c, top, bottom, f"lca_{c}")
    equality = f"""
    {ubj}{strut_end}
    <tendon name="tie_rod_{c}" tendon1="tie_rod_{c}"/>"""
    tendons = (
        f'\n    <spatial name="tie_rod_{c}" width="0.008"><site site="tie_rod_inner_{c}"/>'
        f'<site site="tie_rod_outer_{c}"/></spatial>'
    )
    return CornerXml(body, equality, tendons)
