"""The sky-hook law as a co-simulation FMU written in Python: ``source`` is the script
(pythonfmu for FMI 2.0, pythonfmu3 for FMI 3.0), ``build`` writes it and builds the FMU
(``build_script``: any such script).

A template for a controller FMU of one's own, and the FMU the tests and ``cosim bench`` run
through ``[controller] type = "fmu"`` (``controllers.fmu``) against the built-in
``controllers.skyhook``. Per corner ``c`` of ``CORNERS`` it reads the inputs ``body_vel_<c>``
and ``susp_vel_<c>`` (m/s; no suffix on the quarter car) and writes the output

    act_demand_<c> = -c_sky * body_vel_<c> + c_passive_<c> * susp_vel_<c>     (N)

in ``do_step``, from the inputs the step is given. Parameters: ``c_sky`` (N s/m, default 3000)
and ``c_passive_<c>`` (N s/m, default 0: the sky-hook damper on top of the passive one, the
built-in's ``"ideal"`` variant; the strut's passive damping: its ``"reference"`` variant, the
passive damper replaced). Outputs are declared ``initial = "exact"`` (start 0) so that the
modelDescription passes ``fmpy.validation.validate_fmu``.

pythonfmu FMUs called in-process share this interpreter and import their script by its module
name, so each variant has a module name of its own (``module_name``).
"""

from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

FMI_VERSIONS = (2, 3)

#: the FMI 2.0 and 3.0 names of the real variable type (the other names differ by the digit)
_REAL = {2: "Real", 3: "Float64"}
_PACKAGE = {2: "pythonfmu", 3: "pythonfmu3"}
_FMI_NAMES = ("Causality", "Initial", "Slave", "Variability")

#: FMI 3.0 needs the independent variable declared; FMI 2.0 has none
_TIME = {
    2: "",
    3: """        self.time = 0.0
        continuous = Fmi3Variability.continuous
        self.register_variable(
            Float64("time", causality=Fmi3Causality.independent, variability=continuous)
        )
""",
}

_TEMPLATE = '''"""Sky-hook force demands per corner, FMI {fmi}.0 co-simulation:
act_demand_<c> = -c_sky * body_vel_<c> + c_passive_<c> * susp_vel_<c> (N, m/s, N s/m)."""

from {package} import {names}

CORNERS = {corners}


def _suffix(corner):
    return f"_{{corner}}" if corner else ""


class {class_name}(Fmi{fmi}Slave):
    description = "Sky-hook force demands (N) from body and suspension velocities (m/s)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        tunable = Fmi{fmi}Variability.tunable
{time}        self.c_sky = 3000.0
        self.register_variable(
            {real}("c_sky", causality=Fmi{fmi}Causality.parameter, variability=tunable)
        )
        self.names = []
        for s in map(_suffix, CORNERS):
            names = (f"body_vel{{s}}", f"susp_vel{{s}}", f"c_passive{{s}}", f"act_demand{{s}}")
            self.names.append(names)
            for name in names:
                setattr(self, name, 0.0)
            self.register_variable({real}(names[0], causality=Fmi{fmi}Causality.input))
            self.register_variable({real}(names[1], causality=Fmi{fmi}Causality.input))
            self.register_variable(
                {real}(names[2], causality=Fmi{fmi}Causality.parameter, variability=tunable)
            )
            self.register_variable(
                {real}(names[3], causality=Fmi{fmi}Causality.output, initial=Fmi{fmi}Initial.exact)
            )

    def do_step(self, current_time, step_size):
        for body_vel, susp_vel, c_passive, act_demand in self.names:
            v_body, v_rel = getattr(self, body_vel), getattr(self, susp_vel)
            setattr(self, act_demand, -self.c_sky * v_body + getattr(self, c_passive) * v_rel)
        return True
'''


def class_name(corners: tuple[str, ...]) -> str:
    """``Skyhook`` and the corners: ``Skyhook`` (quarter car), ``SkyhookFR``, ..."""
    return "Skyhook" + "".join(c.upper() for c in corners)


def module_name(corners: tuple[str, ...], fmi: int) -> str:
    return f"skyhook_fmi{fmi}_{'_'.join(c for c in corners if c) or 'quarter'}"


def source(corners: tuple[str, ...] = ("",), fmi: int = 2) -> str:
    """The pythonfmu (``fmi = 2``) or pythonfmu3 (``fmi = 3``) script for ``corners``
    (``controllers.base.ControllerContext.corners``)."""
    if fmi not in FMI_VERSIONS:
        raise ValueError(f"fmi must be one of {FMI_VERSIONS}, got {fmi!r}")
    return _TEMPLATE.format(
        fmi=fmi,
        package=_PACKAGE[fmi],
        names=", ".join(sorted([_REAL[fmi], *(f"Fmi{fmi}{n}" for n in _FMI_NAMES)])),
        real=_REAL[fmi],
        corners=repr(tuple(corners)).replace("'", '"'),
        class_name=class_name(tuple(corners)),
        time=_TIME[fmi],
    )


def build(fmu: str | Path, corners: tuple[str, ...] = ("",), fmi: int = 2) -> Path:
    """Build the sky-hook FMU for ``corners`` (FMI ``fmi``.0) as the file ``fmu`` (``.fmu``)."""
    return build_script(source(corners, fmi), module_name(tuple(corners), fmi), fmu, fmi)


def build_script(text: str, module: str, fmu: str | Path, fmi: int = 2) -> Path:
    """Build the FMU file ``fmu`` from the pythonfmu (``fmi = 2``) or pythonfmu3 (``fmi = 3``)
    script ``text`` under the module name ``module``."""
    if fmi == 2:
        from pythonfmu.builder import FmuBuilder
    elif fmi == 3:
        from pythonfmu3.builder import FmuBuilder
    else:
        raise ValueError(f"fmi must be one of {FMI_VERSIONS}, got {fmi!r}")
    fmu = Path(fmu)
    if fmu.suffix != ".fmu":
        raise ValueError(f"the FMU file name must end in .fmu, got {fmu}")
    search_path = list(sys.path)
    with tempfile.TemporaryDirectory(prefix="pythonfmu-build-") as scratch:
        script = Path(scratch) / "src" / f"{module}.py"
        script.parent.mkdir()
        script.write_text(text)
        try:
            built = FmuBuilder.build_FMU(script, dest=scratch)
        finally:  # the builders import the script: leave neither its folder nor its module
            sys.path[:] = search_path
            sys.modules.pop(module, None)
        fmu.parent.mkdir(parents=True, exist_ok=True)
        return Path(shutil.move(built, fmu))
