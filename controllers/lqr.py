"""LQR state feedback designed with python-control on the linear twin of the plant (Refs B, D:
``docs/references.md#ref-b-lqr``, ``#ref-d``).

The state is the twin's ``x = (q, q')`` read from named measurements (full-state feedback):
``heave``, ``pitch``, ``roll``, ``wheel_<c>``, ``seat`` and their rates. The control is the
actuator force per corner (and the seat), ``u = -K x``, sent as ``act_demand_<c>``.

Weights, either
- on states (Ref B): ``state_weight = q`` on the displacement states (``Q = q*diag(1..1, 0..0)``),
  ``control_weight = r`` (``R = r*I``); or
- on outputs (the usual practice): ``output_weights = {name = w, ...}`` over twin outputs such as
  ``heave_acc``, ``pitch_acc``, ``susp_travel_<c>``, ``tire_load_<c>``; the cost
  ``y'Wy + u'Ru`` with ``y = Cx + Du`` becomes ``Q = C'WC``, ``N = C'WD``, ``R + D'WD``.

Default: output weights by Bryson's rule (1/max^2) with maxima 1 m/s^2 heave acceleration,
1 rad/s^2 pitch and roll acceleration, 50 mm suspension travel, 1 kN dynamic tire load and 2 kN
actuator force.

Design on the MuJoCo plant itself instead of the hand-derived twin: ``model_file = "FILE.npz"``
(a ``cosim linearize`` export) or ``linearize = "SCENARIO"``. ``cosim`` designs that gain
before the controller is built (``cosim.analysis.lqr_design``: a lumped export as it is, a
multibody export reduced to the measured twin states and refined to static output feedback)
and hands it over as ``gain``: the gain ``K`` itself (n_forces x n_states, on the measured twin
state), which this controller applies as it is.

The factory reads the twin's names (``ctx.twin``: its ``dofs`` and ``corners``) and its named
continuous state space ``ctx.twin_state_space`` (``x = (q, q')``, python-control); it imports
nothing from ``cosim``.

Gain scheduling (Ref D, ``docs/references.md#ref-d-scheduling``): ``schedule_spring_rates =
[k1, k2]`` designs ``K1`` and ``K2`` on twins whose spring rates are ``k1`` and ``k2``
(``cosim`` builds their state spaces and hands them over as ``schedule_state_spaces``) and
blends ``K = (Z/P)*K2 + (1 - Z/P)*K1`` with ``Z`` the mean absolute suspension travel and
``P = schedule_travel`` (clipped to [0, 1]).
"""

from __future__ import annotations

from typing import Any

import control
import numpy as np

from controllers.base import ControllerContext, corner_signal

_RATE_NAMES = {"heave": "heave_vel", "pitch": "pitch_rate", "roll": "roll_rate", "seat": "seat_vel"}


def state_measurements(twin: Any) -> tuple[str, ...]:
    """Measurement names that make up the state ``(q, q')`` of ``twin`` (anything with the twin's
    ``dofs`` and ``corners``: ``ctx.twin``), in state order."""
    rates = [_RATE_NAMES.get(d, d.replace("wheel", "wheel_vel", 1)) for d in twin.dofs]
    return (*twin.dofs, *rates)


def force_inputs(twin: Any) -> list[str]:
    """The twin's actuator-force input names: per corner, then the seat's."""
    names = [corner_signal("act_force", c) for c in twin.corners]
    return names + (["act_force_seat"] if "seat" in twin.dofs else [])


def cost_matrices(
    sys: control.StateSpace,
    state_weight: float | None = None,
    control_weight: float = 1.0,
    output_weights: dict[str, float] | None = None,
    n_displacements: int | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(A, B_forces, Q, R, N)`` of the LQR cost on ``sys`` (module docstring): output weights
    through ``C``, ``D``, or ``state_weight`` on the first ``n_displacements`` states (default:
    the first half, the twin's ``q``)."""
    inputs = list(sys.input_labels)
    cols = [i for i, name in enumerate(inputs) if name.startswith("act_force")]
    a, b = np.asarray(sys.A), np.asarray(sys.B)[:, cols]
    n, m = a.shape[0], len(cols)
    r = control_weight * np.eye(m)
    if output_weights:
        outputs = list(sys.output_labels)
        unknown = [k for k in output_weights if k not in outputs]
        if unknown:
            raise ValueError(f"unknown output_weights {unknown}; outputs: {', '.join(outputs)}")
        rows = [outputs.index(k) for k in output_weights]
        c = np.asarray(sys.C)[rows]
        d = np.asarray(sys.D)[rows][:, cols]
        w = np.diag(list(output_weights.values()))
        q, r, cross = c.T @ w @ c, r + d.T @ w @ d, c.T @ w @ d
    else:
        k = n // 2 if n_displacements is None else n_displacements
        q = np.zeros((n, n))
        q[:k, :k] = (1.0 if state_weight is None else state_weight) * np.eye(k)
        cross = np.zeros((n, m))
    return a, b, (q + q.T) / 2, (r + r.T) / 2, cross


def design_gain(
    sys: control.StateSpace,
    state_weight: float | None = None,
    control_weight: float = 1.0,
    output_weights: dict[str, float] | None = None,
) -> np.ndarray:
    """The LQR gain ``K`` (n_forces x n_states) of a named state space (the twin's, or a MuJoCo
    linearisation's) whose force inputs are ``act_force_<c>``."""
    a, b, q, r, n = cost_matrices(sys, state_weight, control_weight, output_weights)
    gain, _, _ = control.lqr(a, b, q, r, n)
    return np.asarray(gain)


class LQR:
    """``u = -K x`` on the measured twin state; optionally gain-scheduled on suspension travel."""

    monitor_names = ("lqr_schedule",)

    def __init__(
        self,
        twin: Any,
        gains: list[np.ndarray],
        schedule_travel: float | None = None,
    ):
        self.measurements = state_measurements(twin)
        travel = [corner_signal("susp_travel", c) for c in twin.corners]
        self._n_state = len(self.measurements)
        if len(gains) > 1:
            self.measurements = (*self.measurements, *travel)
        self.commands = tuple(
            "act_demand_seat" if f == "act_force_seat" else f.replace("act_force", "act_demand")
            for f in force_inputs(twin)
        )
        self._gains = [g.tolist() for g in gains]
        self._travel_scale = schedule_travel
        self.monitor = [0.0]

    @property
    def gain(self) -> np.ndarray:
        """``K`` (n_forces x n_states, rows in ``commands`` order, columns in the state order of
        ``measurements``); with a schedule, the first gain (at zero travel)."""
        return np.array(self._gains[0])

    def reset(self) -> None:
        self.monitor = [0.0]

    def step(self, t: float, y: list[float], dt: float) -> list[float]:
        x = y[: self._n_state]
        k1 = self._gains[0]
        if len(self._gains) == 1:
            return [-sum(kij * xj for kij, xj in zip(row, x, strict=True)) for row in k1]
        travel = y[self._n_state :]
        blend = min(sum(abs(v) for v in travel) / len(travel) / self._travel_scale, 1.0)
        self.monitor[0] = blend
        k2 = self._gains[1]
        return [
            -sum(((1 - blend) * a + blend * b) * xj for a, b, xj in zip(r1, r2, x, strict=True))
            for r1, r2 in zip(k1, k2, strict=True)
        ]


def bryson_weights(twin: Any) -> dict[str, float]:
    """Output weights 1/max^2 for the default maxima listed in the module docstring (``twin``:
    anything with the twin's ``dofs`` and ``corners``)."""
    weights = {"heave_acc": 1.0, "pitch_acc": 1.0, "roll_acc": 1.0}
    weights = {k: v for k, v in weights.items() if k.split("_")[0] in twin.dofs}
    for c in twin.corners:
        weights[corner_signal("susp_travel", c)] = 1 / 0.05**2
        weights[corner_signal("tire_load", c)] = 1 / 1000.0**2
    return weights


BRYSON_CONTROL_WEIGHT = 1 / 2000.0**2


def design_weights(options: dict, ctx: ControllerContext) -> dict:
    """``design_gain``'s weight arguments from the controller options (module docstring); pops
    the weight keys from ``options``."""
    state_weight = options.pop("state_weight", None)
    output_weights = options.pop("output_weights", None)
    default = state_weight is None and output_weights is None
    return {
        "state_weight": state_weight,
        "control_weight": float(
            options.pop("control_weight", BRYSON_CONTROL_WEIGHT if default else 1.0)
        ),
        "output_weights": bryson_weights(ctx.twin) if default else output_weights,
    }


def from_config(cfg: dict, ctx: ControllerContext) -> LQR:
    """The LQR of ``cfg`` (module docstring) on ``ctx.twin_state_space``, or applying ``gain``."""
    options = dict(cfg)
    options.pop("type", None)
    weights = design_weights(options, ctx)
    gain = options.pop("gain", None)
    schedule = options.pop("schedule_state_spaces", None)
    travel = options.pop("schedule_travel", None)
    if options:
        raise ValueError(f"unknown lqr options {sorted(options)}")
    if gain is not None and schedule is not None:
        raise ValueError("lqr: gain scheduling is designed on the twin (no gain)")
    if gain is not None:
        return LQR(ctx.twin, [np.asarray(gain, dtype=float)])
    if schedule is None:
        return LQR(ctx.twin, [design_gain(ctx.twin_state_space, **weights)])
    if len(schedule) != 2 or not travel or travel <= 0:
        raise ValueError(
            "gain scheduling needs schedule_spring_rates = [k1, k2] and schedule_travel > 0"
        )
    gains = [design_gain(sys, **weights) for sys in schedule]
    return LQR(ctx.twin, gains, schedule_travel=travel)


FACTORIES = {"lqr": from_config}
