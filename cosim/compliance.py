"""Compliance steer and camber: the "C" of K&C, on the multibody car as its parameter set builds
it (bushings and top mounts where it has them, ``cosim.vehicle.bushing``).

Method (a K&C rig's compliance test, chassis clamped): the rig-mode car (with its strut elements,
``cosim.vehicle.strut_elements``) with the chassis clamped
at its design pose (its mass and inertia ``CLAMP_MASS_FACTOR`` times larger and gravity-compensated,
and its free joint put back at rest after each physics step), the pads moved away, each
wheel chocked (its spin locked: a longitudinal force reacts through the brake, at the wheel
carrier) and loaded at its contact centre (``geometry.contact_centre`` below the wheel centre,
at the design wheel-centre height) with its static tire load, the gravity of every part on;
stepped to rest (the car's own dampers and ``REST_DAMPING``, ``REST_S``), then the test force
added at every contact centre and stepped to rest again. Per kN: the change of toe and camber
(``geometry.camber_toe``, deg/kN) and of the wheel centre's position (mm/kN).

Test forces (world = chassis frame): ``lateral``, ``TEST_FORCE_N`` along +y on every wheel (the
tire forces of a left turn: outboard on the left wheels, inboard on the right, the turn's outer
wheels); ``braking``, ``TEST_FORCE_N`` along -x. With ideal joints the changes are the
kinematics' own (the loads move the wheels along their travel through the roll centre's jacking,
and bump steer turns that into toe); the bushings' compliance adds to that.
"""

from __future__ import annotations

import mujoco
import numpy as np

from cosim.vehicle import strut_elements
from cosim.vehicle.assembly import multibody_mjcf
from cosim.vehicle.geometry import CORNERS, camber_toe, contact_centre

TEST_FORCE_N = 1000.0
REST_S = 2.0
TIMESTEP_S = 0.0005
CLAMP_MASS_FACTOR = 1e3  # the clamped chassis' mass and inertia, times the car's (higher: the
#: solver converges worse, the arms never come to rest)
REST_TOLERANCE = 1e-4  # m/s, rad/s: the largest joint speed that counts as at rest (the
#: clamp's reset leaves the loop closures a noise of about 1e-5)
#: damping added to every joint but the chassis' (N s/m, N m s/rad): it brings the car to rest
#: sooner (the rear knuckles on link springs have a slow mode) and changes no static result
REST_DAMPING = 100.0
#: the test forces: name -> direction (chassis frame)
CASES = {"lateral": (0.0, 1.0, 0.0), "braking": (-1.0, 0.0, 0.0)}


class ClampedCar:
    """The car with its chassis clamped and its wheels loaded (module docstring)."""

    def __init__(self, params):
        self.spec = multibody_mjcf(
            params, timestep=TIMESTEP_S, integrator="implicitfast", test_mode="rig"
        )
        self.model = m = mujoco.MjModel.from_xml_string(self.spec.xml)
        chassis = m.body("chassis").id
        m.body_mass[chassis] *= CLAMP_MASS_FACTOR  # the clamp: the chassis' own motion in a
        m.body_inertia[chassis] *= CLAMP_MASS_FACTOR  # step is negligible, and gravity on it is
        m.body_gravcomp[chassis] = 1.0  # compensated
        m.dof_damping[6:] += REST_DAMPING
        self.data = d = mujoco.MjData(m)
        mujoco.mj_setConst(m, d)
        #: the struts' stops, damper tables and bars, as in the plant
        self.strut_elements = strut_elements.for_car(
            params, m, d, {c: self.spec.struts[c].motion_ratio for c in CORNERS}
        )
        d.mocap_pos[:, 2] = -10.0  # the pads out of reach
        self._chassis_q = m.qpos0[:7].copy()
        self._wheels = [m.body(f"wheel_{c}").id for c in CORNERS]
        self._height = self.spec.design_wheel_height

    def settle(self, extra: dict[str, np.ndarray]) -> None:
        """Step to rest with each corner's static tire load plus ``extra`` (N, per corner)."""
        m, d = self.model, self.data
        for _ in range(round(REST_S / TIMESTEP_S)):
            d.qfrc_applied[:] = 0.0
            for c, body in zip(CORNERS, self._wheels, strict=True):
                force = np.array([0.0, 0.0, self.spec.static_tire_load[c]]) + extra.get(c, 0.0)
                centre = d.xpos[body]
                point = contact_centre(centre, d.xmat[body].reshape(3, 3)[:, 1],
                                       centre[2] - self._height)  # fmt: skip
                mujoco.mj_applyFT(m, d, force, np.zeros(3), point, body, d.qfrc_applied)
            mujoco.mj_step(m, d)
            d.qpos[:7] = self._chassis_q
            d.qvel[:6] = 0.0
        mujoco.mj_kinematics(m, d)
        speed = float(np.abs(d.qvel).max())
        if not speed <= REST_TOLERANCE:
            raise RuntimeError(f"the clamped car is not at rest after {REST_S} s ({speed:.2g})")

    def wheel_state(self, c: str) -> tuple[float, float, np.ndarray]:
        """Camber, toe (rad) and wheel-centre position (m) of corner ``c`` now."""
        body = self.model.body(f"wheel_{c}").id
        camber, toe = camber_toe(self.data.xmat[body].reshape(3, 3)[:, 1], c)
        return camber, toe, self.data.xpos[body].copy()


def compliance(params) -> dict[str, dict[str, float]]:
    """Per corner and test case (``CASES``): ``<case>_steer_deg_per_kN`` (toe-in positive),
    ``<case>_camber_deg_per_kN`` and ``<case>_lateral_mm_per_kN`` /
    ``<case>_longitudinal_mm_per_kN`` (wheel-centre motion, world y and x)."""
    car = ClampedCar(params)
    car.settle({})
    reference = {c: car.wheel_state(c) for c in CORNERS}
    out: dict[str, dict[str, float]] = {c: {} for c in CORNERS}
    per_kn = 1e3 / TEST_FORCE_N
    for case, direction in CASES.items():
        car.settle({c: TEST_FORCE_N * np.asarray(direction) for c in CORNERS})
        for c in CORNERS:
            camber, toe, centre = car.wheel_state(c)
            camber0, toe0, centre0 = reference[c]
            out[c][f"{case}_steer_deg_per_kN"] = float(np.degrees(toe - toe0)) * per_kn
            out[c][f"{case}_camber_deg_per_kN"] = float(np.degrees(camber - camber0)) * per_kn
            out[c][f"{case}_lateral_mm_per_kN"] = 1e3 * float(centre[1] - centre0[1]) * per_kn
            out[c][f"{case}_longitudinal_mm_per_kN"] = 1e3 * float(centre[0] - centre0[0]) * per_kn
        car.settle({})
    return out
