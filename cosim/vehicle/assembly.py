"""The whole multibody car (``vehicle.model = "multibody"``): the chassis with the parts the
parameter file's ``[multibody]`` tables choose and fill (models/params/multibody_ref_a.toml),
as MJCF, with its sensors and the calibration of struts and tire contacts.

Frames and signs: world z up, x forward, y left; the chassis body frame has its origin at the CG
and is level at design ride height, where every hardpoint is given. World ground is z = 0.

Topology (corner suffix ``c`` in fl, fr, rl, rr): ``chassis`` on a free joint (fixed to the world
in ``test_mode="kinematics"``) with the body mass, CG and principal inertias (roll, pitch, yaw);
per axle the suspension template ``[multibody.<axle>] template`` (``registry.SUSPENSIONS``) with
its strut (``strut``) and wheel (``tire``); in ``rig`` and ``road`` mode a pad under each tire
(``rig``), chocked wheels on the rig, and in ``road`` mode the brakes, ``damper`` actuators
``brake_c`` on the spin joints (ctrl: the coefficient, torque -ctrl * spin rate; reacted by the
upright/knuckle; set by ``driver``; the drive torque is applied by ``driveline``, reacted at the
chassis). The tire-pad contacts (``tire``) are generated for the
contact tire only: with ``[multibody.tire] model = "magic_formula"`` the force element
``tire_force`` gives every tire force, on the rig and the road.
With ``[multibody.steering]`` the front tie rods end on the ``rack`` body (slide joint ``rack``,
servo ``steer``: ``steering``).

Calibration (``_calibrate``): the strut rate, damping and preload from the motion ratio at design
height on the kinematics model (``strut.calibrate``), the tire contact's solref from the wheel's
inverse weight on the rig model (``tire.contact_solref``).

Sensors: ``cg_pos`` (framepos, world), ``cg_quat`` (framequat of ``chassis``), ``cg_linvel``,
``cg_angvel``, ``cg_linacc`` (proper acceleration: includes -gravity), ``cg_angacc`` (frame
sensors at site ``cg``, world frame), ``cg_acc`` / ``cg_gyro`` (accelerometer / gyro at the CG,
body frame), ``seat_acc`` / ``seat_gyro`` (at site ``seat``); per corner ``strut_pos_c`` /
``strut_vel_c`` (jointpos/jointvel of ``strut_c``: extension m, m/s), ``act_force_c``
(actuatorfrc, N), ``tire_force_c`` (touch: normal contact force, N; 0 under the Magic Formula
tire, which has no contact), ``wheel_pos_c`` / ``wheel_vel_c`` (framepos/framelinvel of the
wheel centre site, world), ``body_pos_c`` / ``body_vel_c`` (the chassis point at the design
wheel centre, world); with pads, ``road_c``
(framepos of the site ``pad_top_c`` at the centre of the pad's top face, world: its z is the
road height under the tire).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from cosim.errors import InputError
from cosim.params import ParameterSet, load_params
from cosim.twin import GRAVITY, build_lumped
from cosim.vehicle import (
    bushing,
    enveloping,
    registry,
    rig,
    steering,
    strut,
    strut_elements,
    tire,
    tire_force,
)
from cosim.vehicle.geometry import AXLES, CORNERS, axle, inertial, mirror, vec
from cosim.vehicle.linkage import LinkageError, travel_mode
from cosim.vehicle.magic_formula import TireCoefficients
from cosim.vehicle.strut import StrutSetting

TEST_MODES = ("rig", "road", "kinematics")
INTEGRATORS = {"euler": "Euler", "implicitfast": "implicitfast", "rk4": "RK4"}


@dataclass(frozen=True)
class MultibodyMjcf:
    xml: str
    test_mode: str
    struts: dict[str, StrutSetting]
    static_tire_load: dict[str, float]  # design static tire loads (N), from the [vehicle] set
    tire_radius: float
    design_wheel_height: float  # m, wheel-centre height above the ground at design
    pad_half_size: tuple[float, float, float]
    total_mass: float
    tire_solref: dict[str, tuple[float, float]]  # direct (stiffness, damping) per corner
    #: the Magic Formula set of the force element (``tire_force``); None: the contact
    tire_coefficients: TireCoefficients | None = None


def _sensors_xml(with_pads: bool) -> str:
    lines = [
        '<framepos name="cg_pos" objtype="site" objname="cg"/>',
        '<framequat name="cg_quat" objtype="body" objname="chassis"/>',
        '<framelinvel name="cg_linvel" objtype="site" objname="cg"/>',
        '<frameangvel name="cg_angvel" objtype="site" objname="cg"/>',
        '<framelinacc name="cg_linacc" objtype="site" objname="cg"/>',
        '<frameangacc name="cg_angacc" objtype="site" objname="cg"/>',
        '<accelerometer name="cg_acc" site="cg"/>',
        '<gyro name="cg_gyro" site="cg"/>',
        '<accelerometer name="seat_acc" site="seat"/>',
        '<gyro name="seat_gyro" site="seat"/>',
    ]
    for c in CORNERS:
        lines += [
            f'<jointpos name="strut_pos_{c}" joint="strut_{c}"/>',
            f'<jointvel name="strut_vel_{c}" joint="strut_{c}"/>',
            f'<actuatorfrc name="act_force_{c}" actuator="act_{c}"/>',
            f'<touch name="tire_force_{c}" site="tire_zone_{c}"/>',
            f'<framepos name="wheel_pos_{c}" objtype="site" objname="wheel_centre_{c}"/>',
            f'<framelinvel name="wheel_vel_{c}" objtype="site" objname="wheel_centre_{c}"/>',
            f'<framepos name="body_pos_{c}" objtype="site" objname="body_{c}"/>',
            f'<framelinvel name="body_vel_{c}" objtype="site" objname="body_{c}"/>',
        ]
        if with_pads:
            lines.append(f'<framepos name="road_{c}" objtype="site" objname="pad_top_{c}"/>')
    return "\n    ".join(lines)


def chassis_inertial(params: ParameterSet) -> tuple[float, np.ndarray]:
    """The chassis body's mass (kg) and centre of mass (body frame, m): the ``[vehicle]``
    table's ``sprung_mass`` at the CG, less what each corner's parts (every ``*_mass`` of its
    axle table, and the wheel) weigh beyond the table's ``unsprung_mass_<axle>``, taken from the
    chassis at that corner's wheel centre: the car then weighs the table's total with its CG at
    the table's CG. Parts moving less than the wheel count only partly in the effective
    unsprung mass, so a parameter set whose corners are heavier than ``unsprung_mass_<axle>`` to
    give that effective mass (the Ref A car) has the difference taken from the chassis."""
    tables, wheel = params.tables["multibody"], params.tables["multibody"]["tire"]["wheel_mass"]
    mass, moment = params["sprung_mass"], np.zeros(3)
    for c in CORNERS:
        a = axle(c)
        extra = sum(v for k, v in tables[a].items() if k.endswith("_mass")) + wheel
        extra -= params[f"unsprung_mass_{a}"]
        mass -= extra
        moment -= extra * mirror(tables[a]["wheel_centre"], c)
    return mass, moment / mass


def _xml(
    params: ParameterSet,
    struts: dict[str, StrutSetting],
    tire_solref: dict[str, tuple[float, float]],
    *,
    timestep: float,
    integrator: str,
    test_mode: str,
) -> str:
    p, mb = params.values, params.tables["multibody"]
    tire_table, solver = mb["tire"], mb["solver"]
    inertia = [p["roll_inertia"], p["pitch_inertia"], mb["chassis"]["yaw_inertia"]]
    chassis_mass, chassis_com = chassis_inertial(params)
    templates = {a: registry.suspension(params, a) for a in AXLES}
    rack = steering.rack(params)  # None without [multibody.steering]
    on_rack = {"rack": True} if rack else {}
    compliant = {  # bushings and top mounts, where the axle has them; none for the kinematics
        a: {
            "bushings": bushing.bushing(mb[a], a, params.path),
            "top_mount": bushing.top_mount(mb[a], a, params.path),
        }
        if test_mode != "kinematics"
        else {}
        for a in AXLES
    }
    corners = [
        templates[axle(c)].corner_xml(
            c,
            mb[axle(c)],
            tire.wheel_xml(c, tire_table),
            struts[c],
            **(on_rack if axle(c) == steering.STEERED_AXLE else {}),
            **compliant[axle(c)],
        )
        for c in CORNERS
    ]
    rack_body = steering.body_xml(rack) if rack else ""
    steer = steering.actuator_xml(rack) if rack else ""
    joint = '<freejoint name="chassis"/>' if test_mode != "kinematics" else ""
    pads, pairs, chocks, brakes = [], [], [], []
    contact_tire = tire_force.tire_model(params) == "contact"  # else the element: no contact
    half = solver["rig_pad_half_size"]
    if test_mode != "kinematics":
        for c in CORNERS:
            pads.append(rig.pad_xml(c, mirror(mb[axle(c)]["wheel_centre"], c), half))
            if contact_tire:
                pairs.append(tire.contact_xml(c, tire_solref[c], tire_table["friction"]))
    if test_mode == "rig":
        chocks = [rig.chock_xml(c) for c in CORNERS]
    if test_mode == "road":
        brakes = [
            f'\n    <damper name="brake_{c}" joint="spin_{c}" kv="1" ctrlrange="0 inf"/>'
            for c in CORNERS
        ]
    eq_ref, eq_imp = vec(solver["equality_solref"]), vec(solver["equality_solimp"])
    motors = "".join(strut.actuator_xml(c) for c in CORNERS)
    seat = mb["chassis"]["seat"]
    return f"""<mujoco model="multibody_{params.name}_{test_mode}">
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{timestep:.9g}" integrator="{INTEGRATORS[integrator]}" jacobian="dense"
          gravity="0 0 {-GRAVITY:.9g}"/>
  <default>
    <geom contype="0" conaffinity="0" rgba=".6 .6 .6 1"/>
    <equality solref="{eq_ref}" solimp="{eq_imp}"/>
  </default>
  <worldbody>
    <light pos="0 0 6" dir="0 0 -1" directional="true"/>
    <body name="chassis" pos="0 0 {p["cg_height"]:.9g}">
      {joint}
      {inertial(chassis_com, chassis_mass, inertia)}
      <!-- a nominal body shape for MuJoCo's viewer (geom group 3); recordings draw the sprung
           body over the wheels instead -->
      <geom type="box" size="2.2 0.8 0.25" pos="0 0 0.25" rgba=".3 .4 .6 .3" group="3"/>
      <site name="cg" size="0.03"/>
      <site name="seat" pos="{vec(seat)}" size="0.03"/>{"".join(k.body for k in corners)}{rack_body}
    </body>{"".join(pads)}
  </worldbody>
  <tendon>{"".join(k.tendons for k in corners)}
  </tendon>
  <equality>{"".join(k.equality for k in corners)}{"".join(chocks)}
  </equality>
  <contact>{"".join(pairs)}
  </contact>
  <actuator>{motors}{"".join(brakes)}{steer}
  </actuator>
  <sensor>
    {_sensors_xml(with_pads=test_mode != "kinematics")}
  </sensor>
</mujoco>
"""


def _calibrate(params: ParameterSet, timestep: float, integrator: str):
    """Strut settings from the motion ratio at design height, and tire solref per corner."""
    p, tire_table = params.values, params.tables["multibody"]["tire"]
    static = build_lumped(params, "full").static_tire_load
    placeholder = dict.fromkeys(CORNERS, strut.NOMINAL)
    unit_solref = dict.fromkeys(CORNERS, (1.0, 1.0))
    kin = _compile(
        params,
        _xml(
            params,
            placeholder,
            unit_solref,
            timestep=timestep,
            integrator=integrator,
            test_mode="kinematics",
        ),
    )
    data = mujoco.MjData(kin)
    mujoco.mj_fwdPosition(kin, data)
    for c in CORNERS:
        n_travel = travel_mode(kin, data, c)[1]
        if n_travel != 1:
            raise InputError(
                params.path,
                f"multibody.{axle(c)}",
                f"the linkage at corner {c} has {n_travel} travel degrees of freedom at design "
                "(a closed suspension has exactly 1): check the hardpoints",
            )
    struts = {}
    for c in CORNERS:
        a = axle(c)
        fields = strut.calibrate(kin, data, c, p[f"spring_rate_{a}"], p[f"damping_{a}"], static[c])
        elements = strut_elements.from_axle_table(params.tables["multibody"][a], a, params.path)
        if elements.damper is not None:  # a damper table: the joint damps at its steepest slope
            fields = (fields[0], elements.implicit_damping, *fields[2:])
        mirror_of = {"fr": "fl", "rr": "rl"}.get(c)  # the right side mirrors the left
        table = (
            struts[mirror_of].motion_ratio_table
            if mirror_of
            else strut.motion_ratio_table(kin, data, c)
        )
        struts[c] = StrutSetting(*fields, table)
    rig_model = _compile(
        params,
        _xml(
            params,
            struts,
            unit_solref,
            timestep=timestep,
            integrator=integrator,
            test_mode="rig",
        ),
    )
    solref = {}
    for c in CORNERS:
        wheel = mujoco.mj_name2id(rig_model, mujoco.mjtObj.mjOBJ_BODY, f"wheel_{c}")
        invweight = rig_model.body_invweight0[wheel, 0]  # the pad is mocap: invweight 0
        solref[c] = tire.contact_solref(p[f"tire_rate_{axle(c)}"], tire_table["damping"], invweight)
    return struts, solref, static


#: keys whose values must be > 0 (every element of a vector)
_POSITIVE_KEYS = ("mass", "inertia", "radius", "width", "rate", "damping", "stiffness")


def _compile(params: ParameterSet, xml: str) -> mujoco.MjModel:
    """Compile generated MJCF; a MuJoCo error here means the hardpoints are degenerate."""
    try:
        return mujoco.MjModel.from_xml_string(xml)
    except ValueError as exc:
        reason = " ".join(str(exc).split())
        raise InputError(
            params.path, "multibody", f"hardpoints give no valid model: {reason}"
        ) from None


def check_tables(params: ParameterSet) -> None:
    """The ``[multibody]`` tables of ``params`` have the layout of the built-in
    ``multibody_ref_a.toml`` (chassis, tire, solver, road_mode) and of each axle's template
    (``template`` naming one of ``registry.SUSPENSIONS``; the template's and the strut's keys):
    the same tables and keys, numbers where it has numbers, vectors of the same shape, and
    positive masses, inertias and rates; optional per axle the strut elements
    (``strut_elements.KEYS``). Errors name the file and key."""
    if "multibody" not in params.tables:
        raise InputError(params.path, "multibody", "missing (hardpoints, parts, tire tables)")
    reference = load_params("multibody_ref_a").tables["multibody"]

    def check_numbers(field: str, key: str, value, shape: tuple[int, ...]) -> None:
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            array = None
        flat = [value] if np.ndim(value) == 0 else list(np.ravel(value, order="K"))
        if array is None or array.shape != shape or any(isinstance(v, bool) for v in flat):
            raise InputError(params.path, field, f"must be numbers of shape {shape or 'scalar'}")
        if not np.isfinite(array).all():
            raise InputError(params.path, field, "must be finite")
        if any(word in key for word in _POSITIVE_KEYS) and (array <= 0).any():
            raise InputError(params.path, field, f"must be > 0, got {value}")

    def check_keys(expected, got: dict, where: str) -> None:
        for key in sorted(set(got) - set(expected)):
            raise InputError(params.path, f"{where}.{key}", "unknown key")
        for key in expected:
            if key not in got:
                raise InputError(params.path, f"{where}.{key}", "missing")

    def walk(ref: dict, got: dict, where: str) -> None:
        if where == "multibody.tire":  # optional: the tire model's keys, enveloping (rig)
            optional = (*tire_force.MODEL_KEYS, rig.ENVELOPING_KEY)
            got = {k: v for k, v in got.items() if k not in optional}
        check_keys(ref, got, where)
        for key, ref_value in ref.items():
            field, value = f"{where}.{key}", got[key]
            if isinstance(ref_value, dict):
                if not isinstance(value, dict):
                    raise InputError(params.path, field, "must be a table")
                if key in AXLES:
                    check_axle(value, field)
                else:
                    walk(ref_value, value, field)
            elif not isinstance(ref_value, str):
                check_numbers(field, key, value, np.shape(ref_value))

    def check_axle(got: dict, where: str) -> None:
        template = registry.suspension(params, where.rsplit(".", 1)[1])
        shapes = {**template.TABLE, **strut.TABLE}
        # stops, damper table, bar; bushings, top mount
        optional = [k for k in (*strut_elements.KEYS, *bushing.KEYS) if k in got]
        check_keys(["template", *shapes, *optional], got, where)
        for key, shape in shapes.items():
            check_numbers(f"{where}.{key}", key, got[key], shape)
        for key in optional:
            if not isinstance(got[key], dict):
                raise InputError(params.path, f"{where}.{key}", "must be a table")
        axle_name = where.rsplit(".", 1)[1]
        strut_elements.from_axle_table(got, axle_name, params.path)
        strut_elements.anti_roll_bar(got, axle_name, params.path)
        bushing.bushing(got, axle_name, params.path)
        bushing.top_mount(got, axle_name, params.path)

    tables = params.tables["multibody"]
    walk(reference, {k: v for k, v in tables.items() if k != steering.TABLE_NAME}, "multibody")
    if rig.ENVELOPING_KEY in tables["tire"]:  # its keys and values, fractions of any scale
        got = tables["tire"][rig.ENVELOPING_KEY]
        if not isinstance(got, dict):
            raise InputError(params.path, enveloping.TABLE_FIELD, "must be a table")
        enveloping.Enveloping.from_table(got, 1.0, 1.0, params.path)
    if steering.TABLE_NAME in tables:  # optional: the steering rack
        where, got = f"multibody.{steering.TABLE_NAME}", tables[steering.TABLE_NAME]
        if not isinstance(got, dict):
            raise InputError(params.path, where, "must be a table")
        check_keys([*steering.TABLE, *(k for k in steering.OPTIONAL if k in got)], got, where)
        for key, shape in {**steering.TABLE, **steering.OPTIONAL}.items():
            if key in got:
                check_numbers(f"{where}.{key}", key, got[key], shape)


def multibody_mjcf(
    params: ParameterSet, *, timestep: float, integrator: str, test_mode: str = "rig"
) -> MultibodyMjcf:
    """Generate the multibody car of ``params`` for ``test_mode`` ("rig", "road", "kinematics")."""
    if test_mode not in TEST_MODES:
        raise ValueError(f"test_mode must be one of {', '.join(TEST_MODES)}, got {test_mode!r}")
    check_tables(params)
    magic_formula = tire_force.tire_model(params) == "magic_formula"
    coefficients = tire_force.property_file(params) if magic_formula else None
    try:
        struts, solref, static = _calibrate(params, timestep, integrator)
    except LinkageError as exc:
        raise exc.input_error(params) from None
    mb = params.tables["multibody"]
    xml = _xml(
        params, struts, solref, timestep=timestep, integrator=integrator, test_mode=test_mode
    )
    model = _compile(params, xml)
    return MultibodyMjcf(
        xml=xml,
        test_mode=test_mode,
        struts=struts,
        static_tire_load=dict(static),
        tire_radius=mb["tire"]["radius"],
        design_wheel_height=params["cg_height"] + mb["front"]["wheel_centre"][2],
        pad_half_size=tuple(mb["solver"]["rig_pad_half_size"]),
        total_mass=float(model.body_subtreemass[1]),
        tire_solref=solref,
        tire_coefficients=coefficients if test_mode != "kinematics" else None,
    )
