"""The multibody car's roll gradient (deg of body roll per g of lateral acceleration): predicted
from its K&C (``cosim.kinematics``) and measured on a steady circle.

Prediction, per axle at design height: the wheel rate k_w (parallel travel, the K&C sweep's
slope at design) plus the anti-roll bar's rate in roll (``[multibody.<axle>.anti_roll_bar]``,
``strut_elements``), in series with the tire's vertical rate k_t: k = (k_w + k_arb) k_t /
(k_w + k_arb + k_t); the axle's roll stiffness K_phi = k t^2 / 2 (N m/rad, t the track). The
roll axis joins the front and rear roll centres (the sweep's front-view roll centre heights at
design); at the CG, a from the front axle on the wheelbase L, it is h_ra = h_f + (h_r - h_f) a /
L high, and the sprung mass m_s (its CG at ``cg_height``) rolls about it on the arm h = cg_height
- h_ra. One g of lateral acceleration gives the roll moment m_s g h, and the rolled sprung mass's
weight adds m_s g h phi, so phi per g = m_s g h / (K_phi_f + K_phi_r - m_s g h) (rad).

Measurement: the record's ``roll`` (rad, right side down positive) over its lateral acceleration
(m/s^2, positive to the left): on a left-hand circle both are positive, on a right-hand one both
negative, so the gradient is positive either way.

The gap between them (``multibody_road``: 3.49 deg/g predicted, 4.18 measured on the 40 m
circle, +20 %), taken apart on the standing car (``tests/test_road_driving.py``):

- the sprung mass's lateral load alone, a force m_s a_y at the chassis's CG: 3.59 deg/g
  (+3 %). The force-based roll axis, the height at which a lateral force on the chassis rolls
  it not at all (the roll is linear in that height), is at 0.051 m, 1 cm below the kinematic
  axis at the CG (0.061 m): the arm is 2 % longer, the rest the rates' slopes at design;
- every body's lateral load, the car's unsprung parts (wheels, uprights, links, struts: 342
  of its 1668 kg) included, as in the turn (gravity tilted by a_y): 4.12 deg/g (+18 %). The
  prediction leaves the unsprung lateral inertia out; it is not carried to the tires without
  rolling the body: the uprights' lateral load at wheel-centre height is reacted through the
  links, whose instant centres turn it into a roll moment on the body (about 0.5 deg/g here,
  an eighth of the gradient);
- the rest, 4.12 -> 4.18 (1.5 %), is the running car's (tire forces of the rolling tires,
  gyroscopic moments of the spinning wheels). The roll centres' migration with roll is not a
  part: the circle's roll is linear in a_y (4.18-4.20 deg/g from 0.08 to 0.4 g, through 0).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from cosim.kinematics import N_POSES, corner_sweep
from cosim.params import ParameterSet
from cosim.twin import GRAVITY
from cosim.vehicle.geometry import AXLES, CORNERS, axle
from cosim.vehicle.strut_elements import anti_roll_bar

#: the corner of each axle the K&C sweep runs (the right side mirrors the left)
SWEPT = {"front": "fl", "rear": "rl"}


@dataclass(frozen=True)
class RollPrediction:
    roll_stiffness: dict[str, float]  # N m/rad per axle, tires in series
    suspension_roll_stiffness: dict[str, float]  # N m/rad per axle at the wheel centres (no tires)
    roll_centre_height: dict[str, float]  # m above the ground per axle, at design
    roll_arm: float  # m, CG height above the roll axis at the CG
    sprung_mass: float  # kg
    gradient_deg_per_g: float


def predicted(params: ParameterSet) -> RollPrediction:
    """The roll gradient of ``params``' multibody car from its K&C (module docstring)."""
    mb = params.tables["multibody"]
    stiffness, suspension, centre = {}, {}, {}
    mid = N_POSES // 2
    for a in AXLES:
        sweep = corner_sweep(params, SWEPT[a])
        bar = anti_roll_bar(mb[a], a, params.path)
        wheel = float(sweep["wheel_rate_Npm"][mid]) + (bar.roll_rate if bar else 0.0)
        tire = params[f"tire_rate_{a}"]
        track = 2.0 * abs(mb[a]["wheel_centre"][1])
        suspension[a] = wheel * track**2 / 2.0
        stiffness[a] = wheel * tire / (wheel + tire) * track**2 / 2.0
        centre[a] = float(sweep["roll_centre_mm"][mid]) / 1e3
    a_front = mb["front"]["wheel_centre"][0]
    wheelbase = a_front - mb["rear"]["wheel_centre"][0]
    axis = centre["front"] + (centre["rear"] - centre["front"]) * a_front / wheelbase
    arm = params["cg_height"] - axis
    mass = params["sprung_mass"]
    moment = mass * GRAVITY * arm
    gradient = moment / (sum(stiffness.values()) - moment)
    return RollPrediction(stiffness, suspension, centre, arm, mass, math.degrees(gradient))


def feedback_roll_stiffness(
    gain: np.ndarray, states: list[str], commands: list[str], params: ParameterSet
) -> dict[str, float]:
    """Per axle, the roll stiffness (N m/rad, positive restoring) that a state-feedback gain's
    roll column puts on the body: forces ``-K[:, roll] * phi`` at the wheel centres (a row per
    command, each named ``<force>_<corner>``, positive pushing the body up), their moment about
    the body's x axis per rad of ``phi`` (right side down positive) with every other state at
    zero: ``sum_c K[c, roll] y_c`` over the axle's corners, ``y_c`` the wheel centre's lateral
    position (left positive)."""
    roll = list(states).index("roll")
    mb = params.tables["multibody"]
    out = dict.fromkeys(AXLES, 0.0)
    for row, command in zip(gain, commands, strict=True):
        corner = command.rsplit("_", 1)[-1]
        if corner not in CORNERS:
            raise ValueError(f"{command}: not a force at a wheel corner ({', '.join(CORNERS)})")
        a = axle(corner)
        y = abs(mb[a]["wheel_centre"][1]) * (1.0 if corner.endswith("l") else -1.0)
        out[a] += float(row[roll]) * y
    return out


def measured(lateral_acceleration, roll) -> float:
    """The roll gradient (deg/g) of a steady stretch of a record: mean ``roll`` (rad) over mean
    ``lateral_acceleration`` (m/s^2) in g."""
    return math.degrees(float(np.mean(roll))) / (float(np.mean(lateral_acceleration)) / GRAVITY)
