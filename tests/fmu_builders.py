"""FMUs the FMU-controller tests build (``controllers.skyhook_fmu_source.build_script``): a
sky-hook spring on an integrated velocity, with a monitored local state and a log message, and
a model-exchange-only FMU (no co-simulation)."""

from pathlib import Path

from controllers.skyhook_fmu_source import build_script

#: FMI 2.0: x = sum of v * dt over the steps so far, force = -k * x (N, m/s, N/m); logs at init
INTEGRATOR = """
from pythonfmu import Fmi2Causality as Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real


class Integrator(Fmi2Slave):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.k = 1.0
        self.v = 0.0
        self.x = 0.0
        self.force = 0.0
        tunable = Fmi2Variability.tunable
        self.register_variable(Real("k", causality=Causality.parameter, variability=tunable))
        self.register_variable(Real("v", causality=Causality.input))
        exact = Fmi2Initial.exact
        self.register_variable(Real("force", causality=Causality.output, initial=exact))
        self.register_variable(Real("x", causality=Causality.local))

    def exit_initialization_mode(self):
        self.log(f"initialised with k = {self.k}")

    def do_step(self, current_time, step_size):
        self.x += self.v * step_size
        self.force = -self.k * self.x
        return True
"""

#: FMI 3.0 model exchange only: dx/dt = -x
MODEL_EXCHANGE = """
from pythonfmu3 import Fmi3Causality as Causality, Fmi3Initial, Fmi3SlaveBase, Float64
from pythonfmu3 import Fmi3Variability, ModelExchange


class Decay(Fmi3SlaveBase, ModelExchange):
    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.time = 0.0
        self.x = 1.0
        self.derx = 0.0
        continuous = Fmi3Variability.continuous
        self.register_variable(
            Float64("time", causality=Causality.independent, variability=continuous)
        )
        self.register_variable(
            Float64(
                "x",
                causality=Causality.output,
                start=1,
                variability=continuous,
                initial=Fmi3Initial.exact,
            )
        )
        self.register_variable(
            Float64("derx", causality=Causality.local, variability=continuous, derivative=1)
        )

    def get_continuous_state_derivatives(self):
        self.derx = -self.x
        return [self.derx]
"""


def integrator_fmu(directory: Path) -> Path:
    return build_script(INTEGRATOR, "cosim_test_integrator", directory / "integrator.fmu", 2)


def model_exchange_fmu(directory: Path) -> Path:
    return build_script(MODEL_EXCHANGE, "cosim_test_decay", directory / "decay.fmu", 3)
