"""K&C-style parallel wheel travel on the multibody car (chassis fixed, tires off).

For the front-left and rear-left corners (the right side is the mirror image) over +-80 mm of
wheel-centre rise (bump positive), the loops are closed exactly at each pose (Newton on the
generated MJCF, ``cosim.vehicle.linkage.solve_travel``) and the script records:

- ``camber_deg``: positive = top of the wheel outboard; ``toe_deg``: positive = toe-in;
- ``track_change_mm``: wheel-centre lateral motion, outboard positive;
- ``motion_ratio``: -d(strut extension)/d(wheel rise);
- ``wheel_rate_Npm``: d(vertical force holding the wheel centre)/d(rise), from the strut
  spring force, the motion ratio and the effective unsprung weight (virtual work);
- ``roll_centre_mm``: height above the ground of the front-view roll centre (contact centre ->
  instant centre of the wheel carrier, crossed with the car's centre line);
- ``caster_deg`` (positive with the top of the steering axis rearward), ``kingpin_deg`` (top
  inboard) and ``scrub_radius_mm`` (positive when the axis meets the ground inboard of the
  contact centre) of the steering axis (``steering_axis``);
- ``anti_dive_pct`` (front, ``anti_dive_pct``) or ``anti_squat_pct`` (rear, ``anti_squat_pct``)
  from the side-view instant centre of the wheel carrier, with ``cg_height``, the wheelbase and
  ``[multibody.road_mode] brake_front_share``.

The contact centre is where the wheel's mid-plane meets the ground (which rises with the wheel:
parallel travel), the design wheel-centre height below the wheel centre. Instant centres come
from the pose's velocities along the travel mode (steering locked). Gains are slopes at design
height: ``camber_gain`` and ``bump_steer`` in deg per m of rise. ``targets`` checks the sweeps
against the passenger-car K&C ranges (``Target`` rows). The summary also has each axle's roll
stiffness at design with its anti-roll bar (``roll_stiffness``) and, where the parameter set has
bushings, the compliance steer and camber under 1 kN at the contact centres (``cosim.compliance``).
With a steering rack (``[multibody.steering]``, ``cosim.vehicle.steering``) the rack is held at
centre for the wheel travel, and a steering sweep follows (``steering_sweep``): both front wheel
centres at design height, the rack over its travel (m, positive left), and per pose

- ``steering_wheel_deg``: the steering-wheel angle giving that travel through ``rack_ratio``;
- ``steer_fl_deg``, ``steer_fr_deg``: each front wheel's steer angle (heading of its rolling
  direction in the chassis frame, positive left; toe-in of the right wheel, toe-out of the left);
- ``ackermann_pct``: 100 (inner - outer) / (ideal inner - outer), the ideal inner angle from the
  outer one by ``cot(outer) - cot(inner) = track / wheelbase`` (wheel-centre track of the front
  axle, wheelbase between the axles' wheel centres; 100 = Ackermann, 0 = parallel steer).

Its summary: ``steer_per_rack_fl_rad_per_m`` (slope at centre), the overall steering ratio
(steering-wheel angle / mean front steer angle at centre) and ``ackermann_pct`` where the outer
wheel steers ``ACKERMANN_OUTER_DEG`` (NaN if the rack travel does not reach it).
"""

from __future__ import annotations

import csv
import json
from dataclasses import asdict, dataclass
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import mujoco  # noqa: E402
import numpy as np  # noqa: E402

from cosim import compliance  # noqa: E402
from cosim.errors import InputError  # noqa: E402
from cosim.params import load_params  # noqa: E402
from cosim.vehicle import steering, strut_elements  # noqa: E402
from cosim.vehicle.assembly import MultibodyMjcf, multibody_mjcf  # noqa: E402
from cosim.vehicle.geometry import AXLES, axle, camber_toe, contact_centre  # noqa: E402
from cosim.vehicle.linkage import (  # noqa: E402
    LinkageError,
    corner_dofs,
    equality_rows,
    solve_corners,
    solve_travel,
    travel_mode,
)

TRAVEL_M = 0.08
N_POSES = 33
#: columns of both axles' sweeps; each axle adds its ``ANTI_COLUMN``
COLUMNS = (
    "rise_mm",
    "camber_deg",
    "toe_deg",
    "track_change_mm",
    "motion_ratio",
    "wheel_rate_Npm",
    "roll_centre_mm",
    "caster_deg",
    "kingpin_deg",
    "scrub_radius_mm",
)
ANTI_COLUMN = {"front": "anti_dive_pct", "rear": "anti_squat_pct"}
#: the equality (tendon) of the link that steers a template's wheel carrier: the tie rod of the
#: double wishbone; on the multilink the fifth link, the toe link in the parameter files' order
STEERING_LINK = {"double_wishbone": "tie_rod", "multilink": "link5"}
RACK_POSES = 33
ACKERMANN_OUTER_DEG = 20.0
STEERING_COLUMNS = (
    "rack_mm",
    "steering_wheel_deg",
    "steer_fl_deg",
    "steer_fr_deg",
    "ackermann_pct",
)


def _point_motion(model, data, body: int, point, qvel) -> tuple[np.ndarray, np.ndarray]:
    """Angular velocity of ``body`` and velocity of the world point ``point`` fixed to it, for the
    joint velocities ``qvel`` (world frame)."""
    jacp, jacr = np.zeros((3, model.nv)), np.zeros((3, model.nv))
    mujoco.mj_jac(model, data, jacp, jacr, np.asarray(point, dtype=float), body)
    return jacr @ qvel, jacp @ qvel


def steering_axis(model, data, corner: str, link: str) -> tuple[np.ndarray, np.ndarray]:
    """The steering axis of ``corner``'s wheel carrier at the current pose (position stage done):
    a point on it and its unit direction (upward). It is the instantaneous screw axis of the
    carrier when the steering link (the tendon equality ``<link>_<corner>``) changes length with
    the strut at its length and every other loop closed: on a double wishbone the line through
    the ball joints, on a multilink the virtual kingpin."""
    dofs = corner_dofs(model, corner)
    rows = equality_rows(model, data)
    link_eq = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_EQUALITY, f"{link}_{corner}")
    rows = rows[data.efc_id[rows] != link_eq]
    closures = np.asarray(data.efc_J).reshape(-1, model.nv)[rows][:, dofs]
    strut = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"strut_{corner}")
    strut_held = (dofs == model.jnt_dofadr[strut]).astype(float)
    _, _, vt = np.linalg.svd(np.vstack([closures, strut_held]))
    qvel = np.zeros(model.nv)
    qvel[dofs] = vt[-1]  # the one motion left
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"wheel_centre_{corner}")
    wc = data.site_xpos[site]
    omega, v_wc = _point_motion(model, data, _carrier(model, corner), wc, qvel)
    direction = omega / np.linalg.norm(omega)
    return wc + np.cross(omega, v_wc) / (omega @ omega), direction * np.sign(direction[2])


def _carrier(model, corner: str) -> int:
    name = f"{'knuckle' if corner.startswith('r') else 'upright'}_{corner}"
    return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)


def _pose_values(model, data, corner: str, spec: MultibodyMjcf, link: str) -> dict[str, float]:
    side = 1.0 if corner.endswith("l") else -1.0
    body = _carrier(model, corner)
    wheel = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"wheel_{corner}")
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"wheel_centre_{corner}")
    strut = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"strut_{corner}")
    spin_axis = data.xmat[wheel].reshape(3, 3)[:, 1].copy()
    camber, toe = camber_toe(spin_axis, corner)
    wc = data.site_xpos[site].copy()
    ground_z = wc[2] - spec.design_wheel_height
    contact = contact_centre(wc, spin_axis, ground_z)
    axis_point, axis = steering_axis(model, data, corner, link)
    axis_ground = axis_point + axis * (ground_z - axis_point[2]) / axis[2]
    mode, _ = travel_mode(model, data, corner)
    _, v_wc = _point_motion(model, data, body, wc, mode)
    _, v_contact = _point_motion(model, data, body, contact, mode)
    setting = spec.struts[corner]
    extension = data.qpos[model.jnt_qposadr[strut]]
    strut_force = setting.preload - setting.rate * extension
    data.qvel[:] = 0.0
    mujoco.mj_fwdVelocity(model, data)
    unsprung_weight = float(mode @ data.qfrc_bias)
    motion_ratio = -mode[model.jnt_dofadr[strut]]
    return {
        "camber_deg": np.degrees(camber),
        "toe_deg": np.degrees(toe),
        "track_y": side * wc[1],
        "motion_ratio": motion_ratio,
        "hold_force": strut_force * motion_ratio + unsprung_weight,
        # the line from the contact centre to the front-view instant centre (slope -v_y/v_z of
        # the contact point) crossed with the centre line y = 0
        "roll_centre_mm": 1e3 * contact[1] * v_contact[1] / v_contact[2],
        "caster_deg": np.degrees(np.arctan2(-axis[0], axis[2])),
        "kingpin_deg": np.degrees(np.arctan2(-side * axis[1], axis[2])),
        "scrub_radius_mm": 1e3 * side * (contact[1] - axis_ground[1]),
        # tan of the side-view line to the instant centre: from the contact centre (rising to
        # the rear) and from the wheel centre (rising to the front)
        "tan_contact_line": v_contact[0] / v_contact[2],
        "tan_centre_line": -v_wc[0] / v_wc[2],
    }


def anti_dive_pct(tan_theta, wheelbase: float, cg_height: float, front_brake_share: float):
    """Front anti-dive (%) with outboard brakes: the brake force at the contact patch, reacted
    by the wheel carrier about its side-view instant centre, lifts the body by tan(theta) per
    unit force; theta is the angle of the line from the contact centre to that centre (positive
    when it rises towards a centre behind the wheel). 100 % cancels the braking load transfer
    ``h / L`` of the front's share: ``100 tan(theta) / (h / (L * front_brake_share))``."""
    return 100.0 * np.asarray(tan_theta) / (cg_height / (wheelbase * front_brake_share))


def anti_squat_pct(tan_theta, wheelbase: float, cg_height: float):
    """Rear anti-squat (%) of an independent rear with inboard drive (the drive torque reacted
    at the chassis): the tractive force acts on the carrier at the wheel centre; theta is the
    angle of the line from the wheel centre to the carrier's side-view instant centre (positive
    when it rises towards a centre ahead of the wheel), all of the drive on the rear axle:
    ``100 tan(theta) / (h / L)``."""
    return 100.0 * np.asarray(tan_theta) / (cg_height / wheelbase)


def _pitch_geometry(params) -> tuple[float, float, float]:
    """Wheelbase (between the axles' wheel centres), CG height and front brake share."""
    mb = params.tables["multibody"]
    share = mb.get("road_mode", {}).get("brake_front_share")
    if share is None:
        raise InputError(params.path, "multibody.road_mode.brake_front_share", "missing")
    wheelbase = mb["front"]["wheel_centre"][0] - mb["rear"]["wheel_centre"][0]
    return wheelbase, params["cg_height"], share


def corner_sweep(params, corner: str) -> dict[str, np.ndarray]:
    """Parallel wheel travel of one corner: the ``COLUMNS`` and the axle's ``ANTI_COLUMN`` as
    arrays over the rise."""
    spec = multibody_mjcf(params, timestep=1e-3, integrator="implicitfast", test_mode="kinematics")
    model = mujoco.MjModel.from_xml_string(spec.xml)
    data = mujoco.MjData(model)
    link = STEERING_LINK[params.tables["multibody"][axle(corner)]["template"]]
    rises = np.linspace(-TRAVEL_M, TRAVEL_M, N_POSES)
    rows = {}
    for start in (N_POSES // 2, N_POSES // 2 - 1):  # continue from design up, then down
        data.qpos[:] = model.qpos0
        step = 1 if start == N_POSES // 2 else -1
        stop = N_POSES if step == 1 else -1
        for i in range(start, stop, step):
            try:
                solve_travel(model, data, corner, rises[i])
            except LinkageError as exc:
                raise exc.input_error(params) from None
            rows[i] = _pose_values(model, data, corner, spec, link)
    values = {k: np.array([rows[i][k] for i in range(N_POSES)]) for k in rows[0]}
    mid = N_POSES // 2
    wheelbase, cg_height, front_brake_share = _pitch_geometry(params)
    if axle(corner) == "front":
        anti = anti_dive_pct(values["tan_contact_line"], wheelbase, cg_height, front_brake_share)
    else:
        anti = anti_squat_pct(values["tan_centre_line"], wheelbase, cg_height)
    return {
        "rise_mm": 1e3 * rises,
        "camber_deg": values["camber_deg"],
        "toe_deg": values["toe_deg"],
        "track_change_mm": 1e3 * (values["track_y"] - values["track_y"][mid]),
        "motion_ratio": values["motion_ratio"],
        "wheel_rate_Npm": np.gradient(values["hold_force"], rises),
        "roll_centre_mm": values["roll_centre_mm"],
        "caster_deg": values["caster_deg"],
        "kingpin_deg": values["kingpin_deg"],
        "scrub_radius_mm": values["scrub_radius_mm"],
        ANTI_COLUMN[axle(corner)]: anti,
    }


def steer_angle(model, data, corner: str) -> float:
    """Steer angle (rad, positive left) of ``corner``'s wheel: the heading of its rolling
    direction (the wheel's x axis at spin zero, from its spin axis y) in the chassis frame."""
    wheel = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"wheel_{corner}")
    spin_axis = data.xmat[wheel].reshape(3, 3)[:, 1]
    return float(np.arctan2(-spin_axis[0], spin_axis[1]))


def solve_steer(model, data, rack_travel: float, *, tol: float = 1e-11) -> None:
    """Put the rack at ``rack_travel`` (m, positive left) and close every loop with both front
    wheel centres at their design height (chassis fixed, ``linkage.solve_corners``). Leaves
    ``data`` there with the position stage computed; ``LinkageError`` when it does not converge."""
    rack = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "rack")
    data.qpos[model.jnt_qposadr[rack]] = rack_travel
    corners = list(steering.STEERED_CORNERS)
    solve_corners(
        model, data, corners, [0.0] * len(corners), tol=tol, pose="the steering",
        at=f"rack travel {rack_travel} m",
    )  # fmt: skip


def _ackermann_pct(inner: np.ndarray, outer: np.ndarray, track: float, wheelbase: float):
    """Ackermann percentage from the inner and outer steer angles (rad, magnitudes)."""
    with np.errstate(invalid="ignore", divide="ignore"):  # NaN at centre (0 / 0)
        ideal_inner = np.arctan2(1.0, 1.0 / np.tan(outer) - track / wheelbase)
        return 100.0 * (inner - outer) / (ideal_inner - outer)


def steering_sweep(params) -> dict[str, np.ndarray]:
    """The rack over its travel with the front wheels at design height: ``STEERING_COLUMNS``
    as arrays over the rack travel (``InputError`` without ``[multibody.steering]``)."""
    rack = steering.rack(params)
    if rack is None:
        raise InputError(params.path, f"multibody.{steering.TABLE_NAME}", "missing (no rack)")
    spec = multibody_mjcf(params, timestep=1e-3, integrator="implicitfast", test_mode="kinematics")
    model = mujoco.MjModel.from_xml_string(spec.xml)
    data = mujoco.MjData(model)
    travels = np.linspace(-rack.travel_limit, rack.travel_limit, RACK_POSES)
    angles = np.zeros((RACK_POSES, 2))
    mid = RACK_POSES // 2
    for start, step, stop in ((mid, 1, RACK_POSES), (mid - 1, -1, -1)):  # from centre outward
        data.qpos[:] = model.qpos0
        for i in range(start, stop, step):
            try:
                solve_steer(model, data, travels[i])
            except LinkageError as exc:
                raise exc.input_error(params) from None
            angles[i] = [steer_angle(model, data, c) for c in steering.STEERED_CORNERS]
    mb = params.tables["multibody"]
    track = 2 * mb["front"]["wheel_centre"][1]
    wheelbase = mb["front"]["wheel_centre"][0] - mb["rear"]["wheel_centre"][0]
    left_turn = angles.mean(axis=1) > 0  # inner wheel: the left one in a left turn
    inner = np.abs(np.where(left_turn, angles[:, 0], angles[:, 1]))
    outer = np.abs(np.where(left_turn, angles[:, 1], angles[:, 0]))
    return {
        "rack_mm": 1e3 * travels,
        "steering_wheel_deg": np.degrees(travels / (rack.sense * rack.ratio)),
        "steer_fl_deg": np.degrees(angles[:, 0]),
        "steer_fr_deg": np.degrees(angles[:, 1]),
        "ackermann_pct": _ackermann_pct(inner, outer, track, wheelbase),
    }


def _steering_summary(sweep: dict[str, np.ndarray]) -> dict[str, float]:
    rack_m = sweep["rack_mm"] / 1e3
    per_rack = _slope_at_design(rack_m, np.radians(sweep["steer_fl_deg"]))
    mean_deg = (sweep["steer_fl_deg"] + sweep["steer_fr_deg"]) / 2
    left = mean_deg > 0
    outer = sweep["steer_fr_deg"][left]  # left turns: the right wheel is the outer one
    order = np.argsort(outer)
    reached = outer.size > 0 and outer.min() <= ACKERMANN_OUTER_DEG <= outer.max()
    at_angle = np.interp(ACKERMANN_OUTER_DEG, outer[order], sweep["ackermann_pct"][left][order])
    return {
        "steer_per_rack_fl_rad_per_m": per_rack,
        "steering_ratio": _slope_at_design(mean_deg, sweep["steering_wheel_deg"]),
        f"ackermann_pct_at_{ACKERMANN_OUTER_DEG:g}_deg": float(at_angle if reached else np.nan),
    }


def _slope_at_design(x_m: np.ndarray, y: np.ndarray) -> float:
    mid = len(x_m) // 2
    return float((y[mid + 1] - y[mid - 1]) / (x_m[mid + 1] - x_m[mid - 1]))


@dataclass(frozen=True)
class Target:
    """One K&C target of a passenger car: what it asks, the car's value, whether it meets it."""

    quantity: str
    requirement: str
    value: float
    unit: str
    passed: bool


def targets(sweeps: dict[str, dict[str, np.ndarray]]) -> list[Target]:
    """The car's K&C against the ranges of production mid-size sedans (the textbook passenger
    car values): front camber gain -15 to -25 deg/m without reversal over the sweep, front bump
    steer within +-0.5 deg over +-50 mm, rear toe-in in bump, rear camber gain -15 to -30 deg/m,
    front roll centre 30-120 mm with the rear's higher, anti-dive and anti-squat 10-40 %, and
    wheel rates that do not soften in bump (least rate over the bump travel / design rate)."""
    front, rear = sweeps["front"], sweeps["rear"]
    mid = N_POSES // 2
    rise_m = front["rise_mm"] / 1e3
    bump = rise_m > 0.0
    near = np.abs(rise_m) <= 0.050 + 1e-12

    def gain(sweep, column):
        return _slope_at_design(rise_m, sweep[column])

    camber_front = gain(front, "camber_deg")
    camber_slope_max = float(np.max(np.gradient(front["camber_deg"], rise_m)))
    bump_steer = front["toe_deg"][near] - front["toe_deg"][mid]
    bump_steer_peak = float(bump_steer[np.argmax(np.abs(bump_steer))])
    rear_toe_secant = float(np.min((rear["toe_deg"][bump] - rear["toe_deg"][mid]) / rise_m[bump]))
    camber_rear = gain(rear, "camber_deg")
    rc_front, rc_rear = float(front["roll_centre_mm"][mid]), float(rear["roll_centre_mm"][mid])
    anti_dive = float(front["anti_dive_pct"][mid])
    anti_squat = float(rear["anti_squat_pct"][mid])
    rate = {
        name: float(np.min(s["wheel_rate_Npm"][bump]) / s["wheel_rate_Npm"][mid])
        for name, s in sweeps.items()
    }
    return [
        Target("front camber gain", "-25 to -15", camber_front, "deg/m",
               -25.0 <= camber_front <= -15.0),
        Target("front camber slope, highest over +-80 mm", "< 0 (no reversal)",
               camber_slope_max, "deg/m", camber_slope_max < 0.0),
        Target("front bump steer, peak over +-50 mm", "within +-0.5", bump_steer_peak, "deg",
               abs(bump_steer_peak) <= 0.5),
        Target("rear toe change / rise, least over the bump travel", "> 0 (toe-in in bump)",
               rear_toe_secant, "deg/m", rear_toe_secant > 0.0),
        Target("rear camber gain", "-30 to -15", camber_rear, "deg/m",
               -30.0 <= camber_rear <= -15.0),
        Target("front roll centre", "30 to 120", rc_front, "mm", 30.0 <= rc_front <= 120.0),
        Target("rear roll centre", f"> front ({rc_front:.1f})", rc_rear, "mm",
               rc_rear > rc_front),
        Target("front anti-dive", "10 to 40", anti_dive, "%", 10.0 <= anti_dive <= 40.0),
        Target("rear anti-squat", "10 to 40", anti_squat, "%", 10.0 <= anti_squat <= 40.0),
        *(
            Target(f"{name} wheel rate, least over the bump travel / design", ">= 1", ratio, "",
                   ratio >= 1.0)
            for name, ratio in rate.items()
        ),
    ]  # fmt: skip


def run_kinematics(params_path_or_name, out_dir) -> dict:
    """Sweep front and rear, write ``kinematics_<axle>.csv`` and ``kinematics.png`` into
    ``out_dir`` (with a rack also the steering sweep, ``kinematics_steering.csv`` and ``.png``),
    the targets table ``kinematics_targets.csv`` and the summary ``kinematics_summary.json``;
    return the summary: the design-height values and gains, and ``targets`` (``Target`` rows
    as dicts)."""
    params = load_params(params_path_or_name)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sweeps = {"front": corner_sweep(params, "fl"), "rear": corner_sweep(params, "rl")}
    summary: dict = {}
    mid = N_POSES // 2
    for name, sweep in sweeps.items():
        _write_csv(out / f"kinematics_{name}.csv", (*COLUMNS, ANTI_COLUMN[name]), sweep)
        rise_m = sweep["rise_mm"] / 1e3
        summary[f"motion_ratio_{name}"] = float(sweep["motion_ratio"][mid])
        summary[f"wheel_rate_{name}_Npm"] = float(sweep["wheel_rate_Npm"][mid])
        summary[f"wheel_rate_{name}_target_Npm"] = params[f"spring_rate_{name}"]
        summary[f"camber_gain_{name}_deg_per_m"] = _slope_at_design(rise_m, sweep["camber_deg"])
        summary[f"bump_steer_{name}_deg_per_m"] = _slope_at_design(rise_m, sweep["toe_deg"])
        for column in ("roll_centre_mm", "caster_deg", "kingpin_deg", "scrub_radius_mm"):
            quantity, unit = column.rsplit("_", 1)
            summary[f"{quantity}_{name}_{unit}"] = float(sweep[column][mid])
        summary[ANTI_COLUMN[name]] = float(sweep[ANTI_COLUMN[name]][mid])
    summary.update(roll_stiffness(params, summary))
    summary["compliance"] = _compliance_summary(params)
    _plot_sweeps(sweeps, params.name, out / "kinematics.png")
    if steering.rack(params) is not None:
        summary.update(_run_steering(params, out))
    rows = [asdict(t) for t in targets(sweeps)]
    summary["targets"] = rows
    with open(out / "kinematics_targets.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    (out / "kinematics_summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def roll_stiffness(params, summary: dict) -> dict[str, float]:
    """Per axle the roll stiffness (N m/rad) at design: of the suspension, its wheel rate
    ``wheel_rate_<axle>_Npm`` of ``summary`` plus the anti-roll bar's roll rate
    (``strut_elements.AntiRollBar``), each times track^2 / 2, and of the axle with its tires in
    series (``tire_rate_<axle>`` times track^2 / 2); the bar's share apart."""
    track = params["track_left"] + params["track_right"]
    out = {}
    for name in AXLES:
        bar = strut_elements.anti_roll_bar(params.tables["multibody"][name], name, params.path)
        bar_rate = bar.roll_rate if bar is not None else 0.0
        springs = (summary[f"wheel_rate_{name}_Npm"] + bar_rate) * track**2 / 2
        tires = params[f"tire_rate_{name}"] * track**2 / 2
        out[f"roll_stiffness_{name}_bar_Nm_per_rad"] = bar_rate * track**2 / 2
        out[f"roll_stiffness_{name}_suspension_Nm_per_rad"] = springs
        out[f"roll_stiffness_{name}_Nm_per_rad"] = 1.0 / (1.0 / springs + 1.0 / tires)
    return out


def _compliance_summary(params) -> dict | None:
    """Every corner's compliance steer and camber (``cosim.compliance``) when the parameter
    set has bushings on an axle (None with ideal joints: the linkage gives nothing then but its
    own kinematics, which the sweeps show)."""
    table = params.tables["multibody"]
    on = {name: "bushings" in table[name] for name in AXLES}
    if not any(on.values()):
        return None
    result = compliance.compliance(params)
    return {
        "bushings": on,
        "test_force_N": compliance.TEST_FORCE_N,
        **result,
    }


def _plot_sweeps(sweeps: dict[str, dict[str, np.ndarray]], title: str, path: Path) -> None:
    fig, axes = plt.subplots(2, 5, figsize=(20, 7), constrained_layout=True)
    for ax, column in zip(axes.flat, (*COLUMNS[1:], "anti"), strict=True):
        for name, sweep in sweeps.items():
            key = ANTI_COLUMN[name] if column == "anti" else column
            ax.plot(sweep[key], sweep["rise_mm"], label=f"{name}: {key}")
        ax.set_xlabel("anti-dive (front), anti-squat (rear) %" if column == "anti" else column)
        ax.set_ylabel("wheel rise (mm, bump +)")
        ax.grid(True)
        ax.legend()
    fig.suptitle(f"Parallel wheel travel: {title}")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _run_steering(params, out: Path) -> dict[str, float]:
    """The steering sweep into ``kinematics_steering.csv`` / ``.png``; its summary."""
    sweep = steering_sweep(params)
    _write_csv(out / "kinematics_steering.csv", STEERING_COLUMNS, sweep)
    fig, (ax_rack, ax_ack) = plt.subplots(1, 2, figsize=(11, 4.5), constrained_layout=True)
    for corner in steering.STEERED_CORNERS:
        ax_rack.plot(sweep["rack_mm"], sweep[f"steer_{corner}_deg"], label=corner)
    ax_rack.set_xlabel("rack travel (mm, left +)")
    ax_rack.set_ylabel("steer angle (deg, left +)")
    ax_ack.plot(sweep["steering_wheel_deg"], sweep["ackermann_pct"])
    ax_ack.set_xlabel("steering-wheel angle (deg, left +)")
    ax_ack.set_ylabel("Ackermann (%)")
    for ax in (ax_rack, ax_ack):
        ax.grid(True)
    ax_rack.legend()
    fig.suptitle(f"Steering: {params.name}")
    fig.savefig(out / "kinematics_steering.png", dpi=110)
    plt.close(fig)
    return _steering_summary(sweep)


def _write_csv(path: Path, columns, sweep: dict[str, np.ndarray]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        writer.writerows(np.column_stack([sweep[c] for c in columns]).tolist())
