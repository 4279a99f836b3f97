"""The recording's display rate: the exchanges that carry the 3D scene (``[output]
display_rate_hz``), and the MuJoCo plant's pose capture sized to them. Apart from
``cosim.run_recording`` (which imports rerun) so that a run imports nothing slow before its
loop."""

from __future__ import annotations

import math


def display_stride(scenario) -> int:
    """Exchanges per scene row: the largest n with n exchange intervals at most one period of
    ``[output] display_rate_hz``, at least 1."""
    period = 1.0 / scenario.output.display_rate_hz
    return max(1, math.floor(period / scenario.sim.interval + 1e-9))


def capture_scene(sim) -> None:
    """Have a MuJoCo plant capture its body poses at the recording's scene rows (every
    ``display_stride`` exchanges over the scenario's duration); a lumped plant has none."""
    if hasattr(sim.plant, "capture_poses"):
        stride = display_stride(sim.scenario)
        rows = round(sim.scenario.sim.duration / sim.scenario.sim.interval) + 1
        sim.plant.capture_poses(-(-rows // stride), stride)
