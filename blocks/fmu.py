"""Import an FMU (FMI 2.0 / 3.0 co-simulation) as a block."""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from ..engine.block import Block, Param, Port, register
from ..engine.errors import ParameterError
from ..fmus.archive import MIB, ArchiveLimits
from ..fmus.errors import FmuError
from ..fmus.importer import FmuRunner, inspect_fmu


@register
class FmuBlock(Block):
    """A co-simulation FMU run through fmpy, sampled every ``sample_time`` seconds.

    Ports: from the model description. Inputs and outputs of numeric/Boolean type become
    ports; scalar variables ``y[1]`` ... ``y[n]`` form one port ``y`` of size n (an FMI 3 array
    variable one port of its total size); units are the variables' units. Feedthrough
    (input -> output pairs) comes from ``ModelStructure/Outputs``.

    Sample time: the block's ``sample_time`` if given, else ``step``, else the FMU's
    ``DefaultExperiment stepSize``. Communication step: ``step`` if given, else the FMU's
    ``stepSize`` when it divides the sample time, else the sample time. At each sample instant t_k the engine calls
    ``outputs`` (all inputs set with one call per variable type, then all outputs read the
    same way: y_k is the FMU's output at t_k for the inputs at t_k) and then ``update``, which
    sets the inputs of t_k again if they changed since ``outputs`` and advances the FMU from
    t_k to t_k + Ts by ``doStep`` calls of length ``step`` (inputs held).
    ``step`` must divide the sample time. No state is kept by the engine (``n_dstate`` = 0):
    the FMU holds its own state. Loops: an output the FMU declares independent of the inputs
    (``dependencies=""``) is read before the inputs of the same instant are known, so a loop
    through it needs no extra delay; an output with declared dependencies is ordered after
    the blocks feeding those inputs (a loop through it is an algebraic loop). The state
    update always uses the inputs given to ``update``.

    Parameters: ``path`` (the .fmu), ``instance_name`` (default: the block name),
    ``start_values`` (variable name -> value, set before initialisation; parameters, inputs
    and variables with initial exact/approx), ``step`` (communication step in s; 0 = the
    default), ``max_member_mb`` (largest uncompressed archive member accepted).

    The archive is checked when the block is built and extracted, at ``start``, into a
    private temporary folder that ``stop`` removes. Model-exchange FMUs are not supported yet.
    """

    TYPE = "fmu"
    TIME_DOMAIN = "discrete"
    SYMBOLIC = False
    PARAMS = (
        Param("path", "str", doc="FMU file (.fmu)"),
        Param("instance_name", "str", "", doc="instance name passed to the FMU (default: block name)"),
        Param("start_values", "any", None, doc="mapping variable name -> start value"),
        Param("step", "float", 0.0, doc="communication step size (0: the FMU's stepSize if it divides the "
              "sample time, else the sample time)", unit="s", minimum=0.0),
        Param("max_member_mb", "float", 256.0, doc="largest uncompressed archive member accepted",
              unit="MiB", minimum=0.0),
    )

    def setup(self):
        self.limits = ArchiveLimits(max_member_bytes=int(self.p["max_member_mb"] * MIB))
        self.info = inspect_fmu(self.p["path"], self.limits)
        step = self.p["step"] or None
        ts = self.sample_time or step or self.info.default_step
        if not ts or not math.isfinite(ts) or ts <= 0:
            raise ParameterError(
                f"no sample time for FMU '{self.p['path']}': give the block a sample_time or 'step' "
                "(the FMU has no DefaultExperiment stepSize)", "step")
        if self.sample_time is None:
            self.sample_time = float(ts)
        default = self.info.default_step
        if step is None and default and default <= self.sample_time and _divides(default, self.sample_time):
            step = default
        step = step or self.sample_time
        n_sub = self.sample_time / step
        if not _divides(step, self.sample_time):
            raise ParameterError(
                f"parameter 'step' = {step} s must divide the sample time {self.sample_time} s", "step")
        self.step = float(step)
        self.n_sub = int(round(n_sub))
        values = self.p["start_values"] or {}
        if not isinstance(values, Mapping):
            raise ParameterError("parameter 'start_values' expects a mapping variable name -> value", "start_values")
        unknown = sorted(set(values) - set(self.info.settable))
        if unknown:
            raise ParameterError(
                f"parameter 'start_values': FMU '{self.p['path']}' has no settable variable "
                f"'{unknown[0]}' (settable: {', '.join(sorted(self.info.settable)) or 'none'})", "start_values")
        self.start_values = dict(values)
        self.n_dstate = 0
        self.runner: FmuRunner | None = None

    def input_ports(self):
        return tuple(Port(s.name, s.size, s.unit) for s in self.info.inputs)

    def output_ports(self):
        return tuple(Port(s.name, s.size, s.unit) for s in self.info.outputs)

    def feedthrough(self):
        return set(self.info.feedthrough)

    def initial_dstate(self):
        return np.zeros(0)

    # -- run lifecycle --------------------------------------------------------------------
    def start(self, t0: float) -> None:
        self.stop()
        runner = FmuRunner(self.info, self.p["instance_name"] or self.name, self.limits)
        runner.start(float(t0), self.start_values)
        self.runner = runner

    def _running(self) -> FmuRunner:
        if self.runner is None:
            raise FmuError(f"block '{self.name}': FMU '{self.p['path']}' is not started (call start(t0) first)",
                           file=self.info.file)
        return self.runner

    def outputs(self, ctx) -> dict[str, Any]:
        runner = self._running()
        runner.set_inputs(ctx.u)
        return runner.get_outputs()

    def update(self, ctx):
        runner = self._running()
        runner.set_inputs(ctx.u)  # no FMI call when unchanged since outputs()
        t = float(ctx.t)
        for _ in range(self.n_sub):
            runner.do_step(t, self.step)
            t += self.step
        return np.zeros(0)

    def stop(self) -> None:
        runner, self.runner = getattr(self, "runner", None), None
        if runner is not None:
            runner.stop()


def _divides(step: float, period: float) -> bool:
    n = period / step
    return round(n) >= 1 and abs(n - round(n)) <= 1e-9 * max(1.0, n)
