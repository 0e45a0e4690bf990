"""Import an FMU (FMI 2.0 / 3.0, co-simulation or model exchange) as a block."""
from __future__ import annotations

import math
from typing import Any, Mapping

import numpy as np

from ..engine.block import Block, Param, Port, register
from ..engine.errors import ParameterError, RunEnded
from ..engine.isolation import IsolatedBlock
from ..fmus.archive import MIB, ArchiveLimits
from ..fmus.errors import FmuError
from ..fmus.importer import INTERFACES, SOLVERS, FmuRunner, FmuTerminated, inspect_fmu


@register
class FmuBlock(Block):
    """An FMU (FMI 2.0 or 3.0, co-simulation or model exchange) run through fmpy as a sampled block.

    Ports: from the model description, named by the FMU's own variables. Numeric and Boolean
    inputs/outputs become ports (String, Binary and Clock variables do not; such inputs keep
    their start values); scalar variables ``y[1]`` ... ``y[n]`` form one port ``y`` of size n
    (index i in a diagram is ``y[i+1]``), an FMI 3 array variable one port of its total size;
    any other name is a port of its own, so a port may be called ``consumerFeed.p`` or ``f[0]``:
    a diagram quotes such names, ``fmu."consumerFeed.p"`` (connections, logs, metrics; result
    columns are named the same way). ``ports`` (port name -> variable name, or a list of names
    for one vector port) renames variables, and also makes an output port of any variable the
    FMU computes (a local, a parameter, a state), read after every step like an output; a list
    of variable names (``ports: [mass.v, spring.f]``) makes such ports under the FMU's names.
    Units are the variables' units. Feedthrough pairs come from ``ModelStructure/Outputs`` (no
    ``dependencies`` attribute, or a variable that is not an output: depends on every input).

    Unwired inputs take their start values (``start_values`` overrides them): the engine feeds
    them as constants and lists them in the run summary (run.json ``unwired_inputs``).

    Sample time Ts: the block's ``sample_time``, else ``step``, else the FMU's ``DefaultExperiment
    stepSize`` (an error when none is given). Communication step h: ``step``, else the FMU's
    stepSize when it divides Ts, else Ts; h must divide Ts.

    Initialisation: ``start`` instantiates the FMU, sets ``start_values`` and enters
    initialisation mode at t0; the first ``outputs`` at t0 sets the inputs of t0 *in
    initialisation mode* and leaves it once all of them are known, so an FMU that reads its
    inputs at initialisation starts from the connected values (as ``fmpy.simulate_fmu`` does
    with its ``input``); outputs read before that (a loop through an output without
    dependencies) are the FMU's initial values.

    Semantics at each sample instant t_k (ZOH, like a native discrete block): ``outputs`` sets
    all inputs of t_k (one call per variable type; inputs missing from ``ctx.u`` keep their
    values) and reads all outputs the same way, so y_k is the FMU's output at t_k for the
    inputs at t_k; ``update`` sets the inputs given to it and advances the FMU from t_k to
    t_k + Ts by ``doStep`` calls of length h, inputs held. The engine keeps no state for the block
    (``n_dstate`` = 0): the FMU holds it. If ``update`` is not called at an instant, the next
    ``outputs`` first advances the FMU with the inputs of that instant (the same hold) — or
    raises :class:`FmuError` when those inputs were incomplete. An output declared without
    dependencies does not wait for the inputs of its instant, so a loop through it needs no
    added delay; one with dependencies is ordered after its sources. The engine evaluates a
    Python block's outputs once per instant, when the first of them is needed: if that happens
    before all inputs are known (a loop through an output without dependencies), the outputs
    with dependencies are read with the inputs not yet set, i.e. those of the previous sample.
    ``outputs`` may safely be called again at the same instant with more inputs
    (``OUTPUTS_REEVALUABLE``), for an engine that re-evaluates such blocks.

    Compiled path (``native``, default true): a co-simulation FMU is called from the compiled
    tick itself (:mod:`coordsim.fmus.native_fmu`: the FMU's own setters and getters, one per
    variable type, and ``doStep``, by value reference, from C), so the diagram
    keeps the native (or CasADi VM) path, with the same samples; the block then has one
    discrete state (its next sample time) and is symbolic for the engine. Any other FMU, and
    any diagram that is interpreted anyway, runs through fmpy (``native_reason`` says why).

    Termination: an FMU that requests the end of the simulation (FMI 2 ``fmi2Discard`` with
    ``fmi2Terminated``, FMI 3 ``terminateSimulation``, model exchange's terminate flags) ends
    the run normally (:class:`~coordsim.engine.errors.RunEnded`, status ``terminated by FMU``,
    with its time): the samples up to the last instant before it are kept, the FMU is
    terminated and freed.

    Model exchange (``interface: model-exchange``, or ``auto`` for an FMU without a
    co-simulation interface): the block integrates the FMU itself, with the same sampled
    semantics. ``update`` at t_k integrates from t_k to t_k + Ts in intervals of h, the inputs
    held at their values of t_k (ZOH); inside, time events (the FMU's next event time), state
    events (sign changes of the event indicators, located by CVode's root finding or by
    bisection for RK4) and step events (``completedIntegratorStep``) stop the integration
    there, run the FMI event iteration (event mode, new discrete states until none are
    needed, continuous-time mode) and restart the integrator. An input whose value changes at
    a sample instant is an input event: it is set in event mode at t_k, followed by the event
    iteration. ``outputs`` at t_k reads the outputs at t_k after the events that fall on t_k
    and after the inputs of t_k are set, so y_k = y(t_k+) for u_k (an event at a sample shows
    its post-event values, as fmpy's ``simulate_fmu`` records them). ``solver``: ``cvode``
    (fmpy's CVode, BDF, relative tolerance ``rel_tol``, absolute tolerances ``rel_tol`` times
    the states' nominal values, internal steps at most ``max_step``, 0 = unbounded) or ``rk4``
    (classical Runge-Kutta, each interval up to the next stop split into equal steps of at most
    ``max_step``, 0 = one step; a sign change of an event indicator is located by bisection to
    1e-12 relative). These three parameters do nothing for co-simulation.

    Parameters: ``path`` (the .fmu, relative to the diagram), ``instance_name`` (default: the
    block name), ``start_values`` (variable name -> value set before initialisation: parameters,
    inputs, variables with initial exact/approx, and for model exchange the continuous states;
    a vector for ``y`` sets ``y[1]`` ... ``y[n]``), ``ports``,
    ``step`` [s] (0: the default above), ``max_member_mb`` (largest uncompressed archive member),
    ``interface`` (auto: co-simulation when offered), ``solver``, ``rel_tol``, ``max_step``.

    The archive is checked when the block is built and extracted, at ``start``, into a private
    temporary folder that ``stop`` removes. A source-only FMU (C sources, no binary for this
    platform) is compiled when the block is built, into a cached copy (the user's file is not
    changed; see :func:`coordsim.fmus.importer.compiled_archive`).

    Isolation (``isolate``, default false): with ``isolate: true`` the FMU is loaded and called
    in a child process (:mod:`coordsim.engine.isolation`), through fmpy, so the diagram runs
    on the interpreted path. A segmentation fault, ``abort()`` or ``exit()`` inside the FMU, or
    a call that does not return within ``timeout`` seconds of wall time (0: no limit), is then
    this block's failure at its simulated time (exit 2, the samples before it written) instead
    of the end of coordsim; Ctrl-C interrupts a call that hangs; the child's extraction folder
    is removed even when the FMU crashed. The default is false because an FMU is native code
    that runs with the user's rights in either mode (a child process of the same user is no
    sandbox: isolation contains crashes and hangs, not malice), while isolation costs the
    compiled path and a round trip between processes per call; use it for an FMU that may
    crash or hang (untested, from a third party, under development).
    """

    TYPE = "fmu"
    TIME_DOMAIN = "any"  # sampled; without a sample_time the FMU's DefaultExperiment stepSize is used
    SYMBOLIC = False
    OUTPUTS_REEVALUABLE = True  # outputs() only sets inputs and reads outputs: repeatable at an instant
    HOLDS_RUN_STATE = True  # the FMU instance holds the state: one run at a time, never batched
    PARAMS = (
        Param("path", "path", doc="FMU file (.fmu); relative to the diagram file"),
        Param("instance_name", "str", "", doc="instance name passed to the FMU (default: block name)"),
        Param("start_values", "any", None, doc="mapping variable name -> start value"),
        Param("ports", "any", None, doc="mapping port name -> FMU variable name (or a list of names: one vector "
              "port), or a list of variable names kept as port names; renames a variable, or reads any "
              "computed variable (a local, a state) as an output"),
        Param("step", "float", 0.0, doc="communication step size (0: the FMU's stepSize if it divides the "
              "sample time, else the sample time)", unit="s", minimum=0.0),
        Param("max_member_mb", "float", 256.0, doc="largest uncompressed archive member accepted",
              unit="MiB", minimum=0.0),
        Param("interface", "str", "auto", choices=INTERFACES,
              doc="FMI interface used (auto: co-simulation when the FMU offers it, else model exchange)"),
        Param("solver", "str", "cvode", choices=SOLVERS,
              doc="model exchange: cvode (fmpy's CVode, BDF, root finding) or rk4 (fixed step, bisection)"),
        Param("rel_tol", "float", 1e-6, doc="model exchange, cvode: relative tolerance", minimum=0.0),
        Param("max_step", "float", 0.0, doc="model exchange: cvode's largest internal step / rk4's largest step "
              "(0: unbounded / one step per interval)", unit="s", minimum=0.0),
        Param("native", "bool", True, doc="co-simulation FMUs: call the FMU from the compiled tick, so the "
              "diagram keeps its native path (false: the interpreted path, through fmpy)"),
        Param("isolate", "bool", False, doc="load and call the FMU in a child process: a crash or hang of the "
              "FMU becomes this block's failure instead of the end of the run (the interpreted path)"),
        Param("timeout", "float", 60.0, doc="with isolate: longest wall time of one sample's FMI calls "
              "(0: no limit)", unit="s", minimum=0.0),
    )

    def setup(self):
        self.limits = ArchiveLimits(max_member_bytes=int(self.p["max_member_mb"] * MIB))
        self.info = inspect_fmu(self.p["path"], self.limits, self.p["interface"], self.p["ports"])
        if self.p["rel_tol"] <= 0:
            raise ParameterError(f"parameter 'rel_tol' must be > 0, got {self.p['rel_tol']}", "rel_tol")
        step = self.p["step"] or None
        ts = self.sample_time or step or self.info.default_step
        if not ts or not math.isfinite(ts) or ts <= 0:
            raise ParameterError(
                f"no sample time for FMU '{self.p['path']}': give the block a sample_time (s) or a 'step' "
                "(the FMU has no DefaultExperiment stepSize to fall back to)")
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
        values = _expand_vectors(values, self.info.settable)
        unknown = sorted(set(values) - set(self.info.settable))
        if unknown:
            raise ParameterError(
                f"parameter 'start_values': FMU '{self.p['path']}' has no settable variable "
                f"'{unknown[0]}' (settable: {', '.join(sorted(self.info.settable)) or 'none'})", "start_values")
        for name, value in values.items():
            problem = _start_value_problem(value, *self.info.settable[name][::2])
            if problem:
                raise ParameterError(f"parameter 'start_values': '{name}' {problem}", "start_values")
        self.start_values = dict(values)
        self._in_ports = tuple(Port(s.name, s.size, s.unit, default=self._input_default(s)) for s in self.info.inputs)
        self._out_ports = tuple(Port(s.name, s.size, s.unit) for s in self.info.outputs)
        self.n_dstate = 0
        self.runner: FmuRunner | None = None
        self._partial_at: float | None = None
        self.native = None  # the compiled bridge (coordsim.fmus.native_fmu) when the FMU runs in the tick
        self._child: IsolatedBlock | None = None
        self.native_reason = "parameter native is false"
        if self.p["isolate"]:
            self.native_reason = "isolate: true (the FMU runs in a child process)"
        elif self.p["native"]:
            from ..fmus import native_fmu

            self.native_reason = native_fmu.eligible(self.info)
            if self.native_reason is None:
                self.native = native_fmu.NativeFmu(self.name, self.info, self.sample_time, self.step, self.n_sub)
                self.SYMBOLIC = True  # this instance: symbolic equations that call the FMU from C
                self.NUMERIC_METHODS = True  # the interpreted path calls outputs/update with numbers (fmpy)
                self.n_dstate = 1  # the next sample time: orders the FMU's doStep after its reads

    def _input_default(self, sig) -> tuple[float, ...]:
        """An input port's value when unwired: its variables' start values, or ``start_values``."""
        out: list[float] = []
        pos = 0
        for var, (_, _, n) in zip(sig.variables, sig.segments):
            given = self.start_values.get(var)
            out += (sig.start[pos:pos + n] if given is None
                    else [float(v) for v in np.atleast_1d(np.asarray(given, dtype=float)).ravel()])
            pos += n
        return tuple(out)

    def input_ports(self):
        return self._in_ports

    def output_ports(self):
        return self._out_ports

    def feedthrough(self):
        return set(self.info.feedthrough)

    def initial_dstate(self):
        return np.zeros(self.n_dstate)

    # -- inside the compiled tick (native) --------------------------------------------------
    def _symbolic_call(self, ctx):
        """The bridge's read at t: the inputs given in ``ctx.u`` (the engine gives an
        ``OUTPUTS_REEVALUABLE`` block only those known so far) set, then all outputs read."""
        import casadi as ca

        parts, known = [], []
        for sig, p in zip(self.info.inputs, self._in_ports):
            have = p.name in ctx.u
            parts.append(ctx.u[p.name] if have else ca.DM.zeros(p.size))
            known += [1.0 if have else 0.0] * len(sig.segments)
        u = ca.vertcat(*parts) if parts else ca.SX(0, 1)
        return u, self.native.f_out(ctx.t, u, ca.DM(known) if known else ca.DM(0, 1))

    def _symbolic_outputs(self, ctx):
        _, y = self._symbolic_call(ctx)
        out, pos = {}, 0
        for p in self._out_ports:
            out[p.name] = y[pos:pos + p.size]
            pos += p.size
        return out

    def _symbolic_update(self, ctx):
        u, y = self._symbolic_call(ctx)
        return self.native.f_upd(ctx.t, u, y)

    def native_outcome(self):
        """After a compiled run (or chunk): None, or (t_k, exception) when the FMU requested
        termination in the step from t_k (:class:`RunEnded`: keep the samples through t_k) or an
        FMI call failed at t_k (:class:`FmuError`: keep the samples before t_k)."""
        if self.native is None or self.native.runner is None:
            return None
        got = self.native.outcome()
        if got is None:
            return None
        if got[0] == "terminated":
            _, t_at, t_end, reason = got
            return t_at, RunEnded(t_end, self.name, f"FMU {self.info.file}: {reason}", status="terminated by FMU")
        return got[1], FmuError(f"block '{self.name}': {got[2]}", file=self.info.file)

    # -- run lifecycle --------------------------------------------------------------------
    def start(self, t0: float) -> None:
        self.stop()
        if self.p["isolate"]:
            self._child = IsolatedBlock(type(self), self.name, {**self.p, "isolate": False, "native": False},
                                        self.sample_time, self.p["timeout"])
            self._child.start(float(t0))
            return
        runner = FmuRunner(self.info, self.p["instance_name"] or self.name, self.limits,
                           solver=self.p["solver"], rel_tol=self.p["rel_tol"], max_step=self.p["max_step"] or None)
        runner.start(float(t0), self.start_values, initialize=False)  # left at the first outputs(), inputs set
        self.runner = runner
        if self.native is not None:
            self.native.bind(runner, float(t0))
        self._partial_at = None  # instant whose outputs() lacked inputs, until update() runs

    def _running(self) -> FmuRunner:
        if self.runner is None and self._child is None:
            raise FmuError(f"block '{self.name}': FMU '{self.p['path']}' is not started (call start(t0) first)",
                           file=self.info.file)
        return self.runner

    def _named(self, exc: FmuError) -> FmuError:
        if str(exc).startswith(f"block '{self.name}'"):
            return exc
        return FmuError(f"block '{self.name}': {exc}", file=exc.file, function=exc.function, status=exc.status)

    def _ended(self, term: FmuTerminated) -> RunEnded:
        return RunEnded(term.time, self.name, f"FMU {self.info.file}: {term.reason}", status="terminated by FMU")

    def _catch_up(self, runner: FmuRunner, t: float) -> None:
        """Advance the FMU to ``t`` (inputs held) when no update reached it there."""
        tol = 1e-9 * self.step
        while runner.time < t - tol:
            h = min(self.step, t - runner.time)
            if t - (runner.time + h) < tol:
                h = t - runner.time
            runner.do_step(runner.time, h)

    def outputs(self, ctx) -> dict[str, Any]:
        if self.native is not None and not isinstance(ctx.t, (int, float, np.floating, np.integer)):
            return self._symbolic_outputs(ctx)
        if self._child is not None:
            return self._child.outputs(ctx)
        runner = self._running()
        t = float(ctx.t)
        if self._partial_at is not None and runner.time < t - 1e-9 * self.step:
            raise FmuError(
                f"block '{self.name}': update() was not called at t = {self._partial_at:.9g} s although "
                "outputs() got only some inputs there; the FMU cannot advance without the inputs of that "
                "instant (the engine must call update() of Python blocks at their sample hits)",
                file=self.info.file)
        complete = all(p.name in ctx.u for p in self._in_ports)
        try:
            self._catch_up(runner, t)
            self._partial_at = None if complete else t
            runner.set_inputs(ctx.u)
            if complete:
                runner.exit_initialization()  # the first instant: the FMU initialises with these inputs
            return runner.get_outputs()
        except FmuTerminated as term:
            raise self._ended(term) from None
        except FmuError as exc:
            raise self._named(exc) from None

    def update(self, ctx):
        if self.native is not None and not isinstance(ctx.t, (int, float, np.floating, np.integer)):
            return self._symbolic_update(ctx)
        if self._child is not None:
            return self._child.update(ctx)
        runner = self._running()
        t = float(ctx.t)
        self._partial_at = None
        try:
            self._catch_up(runner, t)
            runner.set_inputs(ctx.u)  # no FMI call when unchanged since outputs()
            if abs(runner.time - t) <= 1e-9 * self.step:
                t = runner.time  # the FMU's own accumulated time
            for _ in range(self.n_sub):
                runner.do_step(t, self.step)
                t += self.step
        except FmuTerminated as term:
            raise self._ended(term) from None
        except FmuError as exc:
            raise self._named(exc) from None
        return np.array([t]) if self.n_dstate else np.zeros(0)  # native: the state is the next sample time

    def stop(self) -> None:
        child, self._child = getattr(self, "_child", None), None
        if child is not None:
            child.close()
        runner, self.runner = getattr(self, "runner", None), None
        if getattr(self, "native", None) is not None and self.native.runner is not None:
            self.native.unbind()
        if runner is not None:
            runner.stop()


def _divides(step: float, period: float) -> bool:
    n = period / step
    return round(n) >= 1 and abs(n - round(n)) <= 1e-9 * max(1.0, n)


def _expand_vectors(values: Mapping[str, Any], settable: Mapping[str, Any]) -> dict[str, Any]:
    """``{"y": [a, b]}`` -> ``{"y[1]": a, "y[2]": b}`` when the FMU has scalars y[1], y[2]."""
    out: dict[str, Any] = {}
    for name, value in values.items():
        if name not in settable and f"{name}[1]" in settable:
            vals = list(np.asarray(value, dtype=object).ravel()) if isinstance(value, (list, tuple)) else [value]
            names = [f"{name}[{i + 1}]" for i in range(len(vals))]
            if f"{name}[{len(vals) + 1}]" in settable or not all(n in settable for n in names):
                raise ParameterError(f"parameter 'start_values': '{name}' has a different number of "
                                     f"elements than the {len(vals)} given", "start_values")
            out.update(zip(names, vals))  # each element's type is checked against its variable
        else:
            out[name] = value
    return out


def _start_value_problem(value: Any, fmi_type: str, count: int) -> str | None:
    """What is wrong with ``value`` as the start value of a variable of ``fmi_type`` holding
    ``count`` scalars (None if nothing): the type is checked here, before any FMU is loaded."""
    if fmi_type == "String":
        return None if isinstance(value, str) else f"is a String variable; expected text, got {value!r}"
    vals = list(np.asarray(value, dtype=object).ravel()) if isinstance(value, (list, tuple)) else [value]
    if len(vals) != count:
        return f"needs {count} value(s), got {len(vals)}"
    for v in vals:
        if fmi_type == "Boolean":
            if not isinstance(v, (bool, np.bool_)):
                return f"is a Boolean variable; expected true or false, got {v!r}"
        elif isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
            return f"is a {fmi_type} variable; expected a number, got {v!r}"
        elif not math.isfinite(float(v)):
            return f"is a {fmi_type} variable; expected a finite number, got {v!r}"
        elif fmi_type not in ("Real", "Float64", "Float32") and float(v) != round(float(v)):
            return f"is an integer ({fmi_type}) variable; expected a whole number, got {v!r}"
    return None
