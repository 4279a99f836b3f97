"""Every built-in scenario computes what it computed when the fingerprints were written.

A restructuring (moving code between modules, new interfaces) must leave every record unchanged.
The tolerance, 1e-6 of each column's RMS, is above what other BLAS and libm kernels change over
1.5 s (on another x86-64 CPU the closed-loop lane change's last accelerations moved by 1.1e-7 of
their RMS) and far below any change of model, step or controller.
"""

import json

import numpy as np
import pytest

from cosim import scenario
from tests.records_fingerprint import DATA, fingerprint, record_columns

EXPECTED = json.loads(DATA.read_text())
RTOL = 1e-6


def test_every_builtin_scenario_has_a_fingerprint():
    assert sorted(EXPECTED) == sorted(scenario.builtin_scenarios())


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_record_is_unchanged(name):
    got = fingerprint(record_columns(name))
    want = EXPECTED[name]
    assert sorted(got) == sorted(want), "record columns changed"
    for column, (n, total, squares, last) in want.items():
        g_n, g_total, g_squares, g_last = got[column]
        rms = np.sqrt(squares / n) if n else 0.0
        scale = RTOL * rms + 1e-300
        assert g_n == n, column
        assert abs(g_total - total) <= scale * n, column
        assert abs(g_squares - squares) <= 2 * RTOL * squares + 1e-300, column
        assert abs(g_last - last) <= scale, column
