"""The LQR designed on the MuJoCo plant (``[controller] type = "lqr"`` with ``model_file`` or
``linearize``), and what the LQR controller takes from ``cosim`` (``prepare``).

``controllers.lqr`` designs on matrices it is given; this module loads and computes them before
the controller is built: the twin's state space (``ControllerContext.twin_state_space``), the
twins of a gain schedule (``schedule_state_spaces``), and the gain designed on a MuJoCo
linearisation (``gain``), from

- ``model_file = "FILE.npz"``: a ``cosim linearize`` export;
- ``linearize = "SCENARIO"``: the linearisation of that scenario (a built-in name or a path),
  computed when the controller is built exactly as ``cosim linearize SCENARIO`` computes it (the
  design step runs MuJoCo once, about a second plus a few seconds of refinement for the
  multibody car; the controller never does). Its parameter set's ``[vehicle]`` table must be
  the one the controller runs on (checked); other ``--set`` overrides of the running scenario
  (e.g. ``sim.timestep``) do not reach the linearised one. A scenario may name itself.

A lumped model's export has the twin's states (``x = (q, q')``): the gain is designed on it as it
is. A multibody export (88 states: 44 DOFs, the loop-closure coordinates of the linkages
included, most of them held by stiff equality constraints) is first reduced to the 14 states the
controller measures (``reduce_to_twin_states``), by modal truncation in measured coordinates:

1. the eigenvalues of the full ``A`` are classed as ``cosim.analysis.modes`` classes them: the
   underdamped modes below ``MODE_MAX_HZ``, each assigned to the DOF group holding most of its
   kinetic energy ``Re(phi_g^H M_gg phi_g)`` (chassis heave ``z``, pitch ``ry``, roll ``rx``,
   horizontal ``x, y, rz``, one group of all joints of each corner); per class (heave, pitch,
   roll, front wheels, rear wheels) the modes of highest energy fraction are kept, as many as the
   twin has DOFs in the class: the 7 body and wheel-hop modes (and conjugates, 14 eigenvalues).
   The other underdamped modes below that frequency (on the rig: chassis sway and yaw, about
   0.5 Hz, held only by tire friction, 2 % damped) are kept apart as *unmeasured* modes; the
   surge drift (rolling wheels, real eigenvalues near 0) and the linkage/constraint modes (far
   above 60 Hz) are dropped;
2. with right eigenvectors ``V`` and left ``W`` (scaled to ``W^H V = I``) of the kept modes, the
   modal coordinates ``z = W^H x`` obey ``z' = L z + W^H B u`` exactly;
3. the measured twin state ``x_r = C_m x = C_m V z = T z`` (``C_m``: the plant's own output rows of
   ``heave, pitch, roll, wheel_<c>`` and their rates; ``T`` 14 x 14, invertible when each kept mode
   shows in the measurements) gives the reduced model ``A_r = T L T^-1``, ``B_r = T W^H B``,
   ``C_r = C V T^-1``, ``D_r = D``, real to rounding (``ReducedModel.system``). Its eigenvalues
   are exactly the 7 kept modes of the full linearisation, in the coordinates the controller
   reads. ``ReducedModel.augmented`` adds the unmeasured modes as real modal coordinates
   (``T`` extended by ``(Re z, Im z)`` of each), through which they also show in ``x_r``.

The gain (``design_on_linearisation``): the full-state LQR of the 7-mode model, refined to the
LQR-optimal *static output feedback* ``u = -K x_r`` on the augmented model
(``output_feedback_gain``: same weights, cost averaged over unit initial states, L-BFGS on the
Levine-Athans gradient, then Newton steps to the stationary point). The refinement is needed:
the sway and yaw modes show in the roll measurements (the CG sits above the contact patches),
and on Ref A's multibody car the 7-mode full-state gain drives the yaw mode unstable on the full
linearisation (about +0.045 1/s) while the refined gain, about 6 % from it, keeps every mode
stable (the surge drift aside).
The closed loop of the applied gain on the full 88-state linearisation (``closed_loop``) is the
check, which ``cosim compare`` reports next to the twin-designed gain's.

This was chosen over an observer (a Kalman filter, ``control.lqe``, on all 88 states): the full
model has the surge drift and stiff, weakly observable loop-closure modes that make its Riccati
equations ill-conditioned, its states are redundant coordinates nobody measures, and a dynamic
observer would change what the controller is (a static gain on the 14 measured states, as the
twin-designed LQR). On a lumped export every mode is kept, ``C_m = I`` and ``T = V``: the
reduction returns ``A`` itself and the twin's gain (tests); no unmeasured modes, no refinement.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import control
import numpy as np
from scipy import linalg

from controllers.base import ControllerContext
from controllers.lqr import (
    cost_matrices,
    design_gain,
    design_weights,
    force_inputs,
    state_measurements,
)
from cosim.analysis.linearization import load_linearization
from cosim.analysis.modes import MODE_MAX_HZ, dof_groups, dominant_groups, mode_class
from cosim.params import ParameterSet, classify, load_params
from cosim.twin import LumpedModel, build_lumped, state_space


@dataclass(frozen=True)
class ReducedModel:
    """``reduce_to_twin_states``' result. ``system``: the 7 body and wheel-hop modes in the
    measured twin state (twin state names, the full model's input and output names);
    ``augmented``: the same plus the other underdamped modes below ``MODE_MAX_HZ`` (the
    chassis sway and yaw on the tire contacts) as real modal coordinates ``<group>_mode<k>_re``,
    ``_im`` after the 14 measured states (``None`` when there are none); ``kept``/``extra``: per
    mode, class, group, energy fraction and eigenvalue; ``cond_t``: conditioning of ``T``."""

    system: control.StateSpace
    augmented: control.StateSpace | None
    kept: list[dict]
    extra: list[dict]
    n_full_states: int
    cond_t: float


def _conjugate_pairs(lam: np.ndarray, modes: list[dict]) -> list[int]:
    idx = []
    for m in modes:  # each eigenvalue and its conjugate partner
        i = m["index"]
        partner = int(np.argmin(np.abs(lam - np.conj(lam[i])) + (np.arange(len(lam)) == i)))
        idx += [i, partner]
    return idx


def reduce_to_twin_states(lin, lumped: LumpedModel) -> ReducedModel:
    """Modal truncation of the linearisation ``lin`` (a ``Linearization``)
    to the measured twin state of ``lumped`` (module docstring)."""
    a, mass = np.asarray(lin.a), np.asarray(lin.mass)
    nv = mass.shape[0]
    groups = dof_groups(lin.states[:nv], lumped)
    lam, left, right = linalg.eig(a, left=True, right=True)
    candidates = [
        m | {"class": mode_class(m["group"]), "eigenvalue": complex(m["eigenvalue"])}
        for m in dominant_groups(lam, right[:nv], mass, groups)
    ]
    needed = Counter(mode_class(d) for d in lumped.dofs)
    kept = []
    for cls, count in needed.items():
        ours = [m for m in candidates if m["class"] == cls]
        if len(ours) < count:
            raise ValueError(
                f"reduction: {len(ours)} underdamped {cls} mode(s) below {MODE_MAX_HZ:g} Hz "
                f"in the linearisation, the twin has {count}"
            )
        kept += sorted(ours, key=lambda m: -m["energy_fraction"])[:count]
    kept.sort(key=lambda m: abs(m["eigenvalue"]))
    extra = sorted((m for m in candidates if m not in kept), key=lambda m: abs(m["eigenvalue"]))
    idx, idx_extra = _conjugate_pairs(lam, kept), _conjugate_pairs(lam, extra)
    v = right[:, idx + idx_extra]
    w_h = np.conj(left[:, idx + idx_extra]).T
    w_h = w_h / np.diag(w_h @ v)[:, None]  # scaled so that W^H V = I on these modes
    outputs, inputs = list(lin.outputs), list(lin.inputs)
    measured = state_measurements(lumped)
    missing = [n for n in measured if n not in outputs]
    if missing:
        raise ValueError(f"reduction: the linearisation has no outputs {missing}")
    c_m = np.asarray(lin.c)[[outputs.index(n) for n in measured]]
    n_r, n_e = len(idx), len(idx_extra)
    # measured coordinates x_r = C_m V z; extra modes as (Re z, Im z) of each pair
    to_real = np.kron(np.eye(n_e // 2), np.array([[0.5, 0.5], [-0.5j, 0.5j]]))
    t = np.block([[c_m @ v], [np.zeros((n_e, n_r)), to_real]])
    b = np.asarray(lin.b)
    states = list(state_space(lumped).state_labels)
    names = [f"{m['group']}_mode{k}_{part}" for k, m in enumerate(extra) for part in ("re", "im")]

    def real_system(sel: slice, labels: list[str]) -> control.StateSpace:
        """The modal model of the modes ``sel`` (of ``idx + idx_extra``) in coordinates ``T``."""
        tt = t[sel, sel] if sel.stop == n_r else t
        vv, ww = v[:, sel], w_h[sel]
        ti = np.linalg.inv(tt)
        parts = (tt @ np.diag(lam[(idx + idx_extra)[sel]]) @ ti, tt @ ww @ b, lin.c @ vv @ ti)
        scale = max(np.abs(x).max() for x in parts)
        if max(np.abs(x.imag).max() for x in parts) > 1e-6 * scale:
            raise ValueError("reduction: the reduced model is not real (unpaired modes)")
        real = [x.real for x in parts]
        return control.ss(*real, lin.d, states=labels, inputs=inputs, outputs=outputs)

    system = real_system(slice(0, n_r), states)
    augmented = real_system(slice(0, n_r + n_e), states + names) if n_e else None
    for m in kept + extra:
        del m["index"]
    return ReducedModel(
        system, augmented, kept, extra, a.shape[0], float(np.linalg.cond(t[:n_r, :n_r]))
    )


#: Newton steps of ``output_feedback_gain`` after L-BFGS, at most; it stops once a step changes
#: no gain entry by more than ``NEWTON_STEP_RTOL`` of the largest
NEWTON_STEPS = 8
NEWTON_STEP_RTOL = 1e-10
#: central-difference step of the Hessian, relative to the largest gain entry
HESSIAN_STEP = 1e-6


def output_feedback_gain(
    sys: control.StateSpace,
    n_measured: int,
    start: list[np.ndarray],
    state_weight: float | None = None,
    control_weight: float = 1.0,
    output_weights: dict[str, float] | None = None,
) -> tuple[np.ndarray, dict]:
    """The LQR-optimal *static output feedback* ``u = -K x[:n_measured]`` on ``sys`` (the
    remaining states cannot be read): minimises ``J(K) = trace(P)``, the LQR cost averaged over
    unit initial states (``X0 = I``), with ``(A - B K C_y)' P + P (A - B K C_y) + Q_K = 0``, by
    L-BFGS on the exact gradient ``2 (R K C_y - B' P - N') L C_y'`` (Levine and Athans, 1970;
    ``L`` the closed-loop state covariance from ``X0``), then Newton's method on that gradient
    (``_newton_polish``). Starts from the first of ``start`` that stabilises ``sys``; returns
    the gain and a summary (cost at start and end, L-BFGS iterations, Newton steps, the largest
    gradient entry at the end).

    The cost is flat along some gains (its Hessian's smallest eigenvalue is about 1e-6 of its
    largest on the multibody car): L-BFGS stops on the cost's relative decrease about a percent
    of the gain short of the optimum, where its last iterates depend on the last bits of the
    arithmetic (another CPU's BLAS). The Newton steps converge quadratically to the stationary
    point, which the linearisation alone fixes."""
    from scipy.optimize import minimize

    a, b, q, r, n = cost_matrices(
        sys, state_weight, control_weight, output_weights, n_displacements=n_measured // 2
    )
    c_y = np.eye(n_measured, a.shape[0])
    x0 = np.eye(a.shape[0])
    shape = (b.shape[1], n_measured)

    def cost(k_flat: np.ndarray) -> tuple[float, np.ndarray]:
        f = k_flat.reshape(shape) @ c_y
        a_cl = a - b @ f
        if np.linalg.eigvals(a_cl).real.max() >= 0.0:
            return np.inf, np.zeros_like(k_flat)
        q_k = q - n @ f - f.T @ n.T + f.T @ r @ f
        p = linalg.solve_continuous_lyapunov(a_cl.T, -q_k)
        cov = linalg.solve_continuous_lyapunov(a_cl, -x0)
        grad = 2.0 * (r @ f - b.T @ p - n.T) @ cov @ c_y.T
        return float(np.trace(p)), grad.ravel()

    for k0 in start:
        j0, _ = cost(np.asarray(k0, dtype=float).ravel())
        if np.isfinite(j0):
            break
    else:
        raise ValueError("output feedback: no starting gain stabilises the reduced model")
    res = minimize(cost, np.ravel(k0), jac=True, method="L-BFGS-B", options={"maxiter": 5000})
    k_flat, steps = _newton_polish(cost, res.x)
    j, grad = cost(k_flat)
    return k_flat.reshape(shape), {
        "cost_start": j0,
        "cost": j,
        "iterations": res.nit,
        "newton_steps": steps,
        "gradient_max": float(np.abs(grad).max()),
    }


def _newton_polish(cost, k_flat: np.ndarray) -> tuple[np.ndarray, int]:
    """Newton's method from ``k_flat`` on the gradient of ``cost`` (``(J, dJ/dK)``), its Hessian
    by central differences of the gradient (step ``HESSIAN_STEP``), at most ``NEWTON_STEPS``;
    a step is taken only where the Hessian is positive definite and the cost stays finite (a
    stabilising gain). Returns the gain and the number of steps taken."""
    k = np.array(k_flat, dtype=float)
    for step in range(NEWTON_STEPS):
        _, grad = cost(k)
        h = HESSIAN_STEP * max(1.0, float(np.abs(k).max()))
        hessian = np.empty((k.size, k.size))
        for j in range(k.size):
            e = np.zeros_like(k)
            e[j] = h
            hessian[:, j] = (cost(k + e)[1] - cost(k - e)[1]) / (2.0 * h)
        hessian = 0.5 * (hessian + hessian.T)
        try:
            factor = linalg.cho_factor(hessian)
        except linalg.LinAlgError:  # not positive definite: not near a minimum
            return k, step
        delta = -linalg.cho_solve(factor, grad)
        if not np.isfinite(cost(k + delta)[0]):
            return k, step
        k += delta
        if np.abs(delta).max() <= NEWTON_STEP_RTOL * np.abs(k).max():
            return k, step + 1
    return k, NEWTON_STEPS


@dataclass(frozen=True)
class PlantDesign:
    """An LQR designed on a MuJoCo linearisation: ``gain`` is what the controller applies;
    ``reduced`` (multibody) the reduction, ``full_state_gain`` the LQR of its 7-mode model and
    ``output_feedback`` the refinement's summary (``None`` without extra modes)."""

    gain: np.ndarray
    reduced: ReducedModel | None = None
    full_state_gain: np.ndarray | None = None
    output_feedback: dict | None = None


def design_on_linearisation(lin, lumped: LumpedModel, **weights) -> PlantDesign:
    """The LQR of ``lin`` (module docstring): on the model itself when its states are the
    twin's; else the full-state LQR of the reduced 7-mode model, refined to the optimal static
    feedback of the measured states on the model that keeps the sway and yaw modes too."""
    if tuple(lin.states) == tuple(state_space(lumped).state_labels):
        sys = control.ss(
            lin.a, lin.b, lin.c, lin.d, inputs=list(lin.inputs), outputs=list(lin.outputs)
        )
        return PlantDesign(design_gain(sys, **weights))
    reduced = reduce_to_twin_states(lin, lumped)
    full_state = design_gain(reduced.system, **weights)
    if reduced.augmented is None:
        return PlantDesign(full_state, reduced, full_state)
    # the plain gains first; the reduced model's scaled down to none at all (the open loop,
    # stable on the rig) where the sway and yaw modes they excite make them unstable
    twin_gain = design_gain(state_space(lumped), **weights)
    starts = [full_state, twin_gain, 0.5 * full_state, 0.25 * full_state, 0.0 * full_state]
    gain, summary = output_feedback_gain(reduced.augmented, 2 * len(lumped.dofs), starts, **weights)
    return PlantDesign(gain, reduced, full_state, summary)


def scenario_linearisation(name_or_path: str, ctx: ControllerContext):
    """``cosim linearize`` of scenario ``name_or_path`` (the ``linearize`` option), checked to be
    of the parameter values the controller runs on. Imports MuJoCo (design time only)."""
    from cosim.analysis.linearize import linearize_scenario
    from cosim.scenario import load

    scenario, source = load(name_or_path, ["sim.engine=mujoco"])
    params = load_params(scenario.vehicle.params, relative_to=Path(source).parent)
    if dict(params.values) != dict(ctx.vehicle):
        raise ValueError(
            f"lqr linearize = {name_or_path!r}: its parameter set {params.name} is not the "
            "[vehicle] table this controller runs on"
        )
    return linearize_scenario(scenario, source)


def closed_loop(lin, gain: np.ndarray, lumped: LumpedModel) -> np.ndarray:
    """``A`` of ``lin`` (full linearisation, or any named model with the plant's outputs) under
    ``u = -K y_m``, ``y_m`` the measured twin state read through its own ``C`` and ``D``."""
    inputs, outputs = list(lin.inputs), list(lin.outputs)
    cols = [inputs.index(n) for n in force_inputs(lumped)]
    rows = [outputs.index(n) for n in state_measurements(lumped)]
    b = np.asarray(lin.b)[:, cols]
    c_m = np.asarray(lin.c)[rows]
    d_m = np.asarray(lin.d)[rows][:, cols]
    feedback = np.linalg.solve(np.eye(len(cols)) + gain @ d_m, gain @ c_m)
    return np.asarray(lin.a) - b @ feedback


def with_spring_rate(lumped: LumpedModel, params: dict[str, float], rate: float) -> LumpedModel:
    """``lumped`` with every suspension spring set to ``rate`` (N/m) instead of its own."""
    values = {k: (rate if k.startswith("spring_rate") else v) for k, v in params.items()}
    return build_lumped(ParameterSet("scheduled", None, classify(values), values), lumped.model)


def prepare(
    kind: str, options: dict[str, Any], ctx: ControllerContext
) -> tuple[dict[str, Any], ControllerContext]:
    """The options and context the ``kind`` controller's factory takes: for the LQR, ``ctx``
    with the twin's ``twin_state_space``, ``model_file``/``linearize`` replaced by the ``gain``
    designed on that linearisation (``design_on_linearisation``) and ``schedule_spring_rates``
    by the ``schedule_state_spaces`` of the twins with those rates; any other kind as given."""
    if kind != "lqr":
        return options, ctx
    options = dict(options)
    ctx = replace(ctx, twin_state_space=state_space(ctx.twin))
    model_file = options.pop("model_file", None)
    scenario = options.pop("linearize", None)
    rates = options.pop("schedule_spring_rates", None)
    if model_file is not None and scenario is not None:
        raise ValueError("lqr: give model_file or linearize, not both")
    if (model_file is not None or scenario is not None) and rates is not None:
        raise ValueError("lqr: gain scheduling is designed on the twin (no model_file/linearize)")
    if model_file is not None or scenario is not None:
        lin = (
            load_linearization(model_file)
            if model_file is not None
            else scenario_linearisation(scenario, ctx)
        )
        weights = design_weights(dict(options), ctx)
        options["gain"] = design_on_linearisation(lin, ctx.twin, **weights).gain
    if rates is not None:
        options["schedule_state_spaces"] = [
            state_space(with_spring_rate(ctx.twin, ctx.vehicle, k)) for k in rates
        ]
    return options, ctx
