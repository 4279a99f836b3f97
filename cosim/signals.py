"""The unit of every recorded signal: the plants' measurements and commands (names and signs in
``cosim.plants.base``) and the built-in controllers' monitors, by base name (a corner signal is
``<base>_<corner>``). One table for the recording's panels and the exported FMU's model
description; units are written as FMI unit names (``m/s2``: metres per second squared,
``N.m``: newton metres, ``1``: dimensionless)."""

from __future__ import annotations

UNITS = {
    **dict.fromkeys(
        ("heave", "road", "seat", "seat_travel", "susp_travel", "wheel", "x", "y"), "m"
    ),
    **dict.fromkeys(
        ("heave_vel", "body_vel", "seat_susp_vel", "seat_vel", "strut_vel", "susp_vel"), "m/s"
    ),
    "wheel_vel": "m/s",
    **dict.fromkeys(("heave_acc", "seat_acc"), "m/s2"),
    **dict.fromkeys(("pitch", "roll", "steer_angle", "yaw"), "rad"),
    **dict.fromkeys(("pitch_rate", "roll_rate"), "rad/s"),
    **dict.fromkeys(("pitch_acc", "roll_acc"), "rad/s2"),
    **dict.fromkeys(("act_force", "act_demand", "tire_load"), "N"),
    "valve": "V",
    # the built-in controllers' monitors
    "fuzzy_heave_force": "N",
    "fuzzy_pitch_moment": "N.m",
    "lqr_schedule": "1",
    # the super-twisting controller's sliding surfaces s = q' + lambda q of its states q
    **dict.fromkeys(("smc_s_heave", "smc_s_seat", "smc_s_wheel"), "m/s"),
    **dict.fromkeys(("smc_s_pitch", "smc_s_roll"), "rad/s"),
}
#: the suffixes of per-corner signals (``seat``: the seat actuator's ``act_demand_seat``)
CORNERS = ("f", "r", "fl", "fr", "rl", "rr", "seat")


def signal_unit(name: str) -> str | None:
    """The unit of the signal ``name`` (``UNITS``, its corner suffix taken off), None if none
    is known."""
    if name in UNITS:
        return UNITS[name]
    head, _, tail = name.rpartition("_")
    return UNITS.get(head) if tail in CORNERS else None
