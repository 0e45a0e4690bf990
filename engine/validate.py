"""One checking pass: every check that ``run``, ``report``, ``reproduce``, ``sweep`` and
``export-fmu`` make on a diagram before doing any work, in one call, every problem at once.

The checks themselves live where the work is done and are reused here, in the order a run
meets them:

1. reading (:func:`~.diagram.reader.read_diagram`): the file's structure, the keys of every
   section (by the grammar, :mod:`.diagram.grammar`, registered sections included), signals,
   overrides, diagram parameters, sub-diagrams;
2. the blocks (:func:`~.build.instantiate`): types, parameters, sample times -- reported together
   with the reading problems (a bad value does not hide behind a wiring problem);
3. the build (:func:`~.build.build_system`): ports, wiring, sizes and units, logged and metric
   signals, the base tick, algebraic loops, the memory the logs need;
4. the layout (:func:`~.compiler.make_layout`): sample-time multiples, noise, initial states;
5. the tick's construction (:class:`~.compiler.TickBuilder`): solver constraints (a computing
   delay needs ``solver: rk4``), the RK4 substep limit of ``max_step``; the symbolic tick is
   set up but nothing is compiled to C and nothing runs;
6. the registered sections (:func:`~.diagram.grammar.sections`): ``analysis:`` (the report's
   reader) and ``reproduce:`` (every case built with its overrides), each by the function
   its application registered; their independent parts (a reproduction's cases) are checked
   in parallel by forked worker processes, one per core (:mod:`.forkpool`).

:func:`validate` returns the problems (an empty list: valid); :func:`check` also returns what was
built (for ``coordsim validate``'s summary); :func:`load` reads a diagram for a run, raising
with the reading and the block problems together.
"""
from __future__ import annotations

import functools
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .diagram.grammar import sections
from .diagram.reader import Diagram, read_diagram
from .errors import CoordsimError, DiagramError, Problem, SourceLocation


@dataclass
class Validation:
    """What :func:`check` found: ``problems`` (empty when valid), the diagram read (None when
    the file could not be read), the built system (None when the build failed) and whether the
    file is a sub-diagram part checked on its own (no ``simulation:``, exposed ports)."""

    path: str
    problems: list = field(default_factory=list)
    diagram: Diagram | None = None
    system: Any = None
    part: bool = False

    @property
    def ok(self) -> bool:
        return not self.problems


def _block_problems(diagram: Diagram, problems: list) -> None:
    """Add the parameter problems of every block not already named by a problem."""
    from .build import instantiate

    named = {p.block for p in problems}
    for spec in diagram.blocks:
        if spec.name not in named:
            instantiate(spec, problems)


def load(path: str | Path, overrides: dict | None = None, source: str = "--set") -> Diagram:
    """Read the diagram at ``path`` for a run; raise :class:`DiagramError` with the reader's
    problems and, when there are any, the blocks' parameter problems too. Arguments as
    :func:`~.diagram.reader.load_diagram`."""
    diagram, problems = read_diagram(path, overrides, source)
    if problems:
        if diagram is not None:
            _block_problems(diagram, problems)
        raise DiagramError(problems)
    return diagram


def _tick_checks(system) -> None:
    """Make the layout and set up the tick as :func:`~.simulate.compile_system` does (its
    constructor checks the solver constraints and the substep limit); no C is generated."""
    from .compiler import TickBuilder, SymbolicAlgebra, NumericAlgebra, make_layout

    lay = make_layout(system)
    sim = system.diagram.sim
    alg = SymbolicAlgebra() if system.symbolic else NumericAlgebra(system)
    TickBuilder(system, lay, alg, sim.solver, sim.max_step)


def _section_problems(path: Path, diagram) -> list[Problem]:
    """The problems of every registered section the diagram has, checked as their
    ``check(path)`` does; the sections' tasks are shared among worker processes
    (:func:`~.forkpool.run_tasks`)."""
    from .forkpool import run_tasks

    jobs, problems = [], []
    for name, section in sections().items():
        if name not in diagram.extras or section.check is None:
            continue
        if section.parts is None:  # one task; what the check returns is not needed (nor sent back)
            jobs.append(([functools.partial(_check_only, section.check, path)], lambda results: None))
            continue
        try:
            jobs.append(section.parts(path))
        except DiagramError as exc:
            problems.extend(exc.problems)
    tasks = [functools.partial(_problems_of, task) for tasks, _ in jobs for task in tasks]
    results = iter(run_tasks(tasks))
    for tasks, combine in jobs:
        mine = [next(results) for _ in tasks]
        failed = [p for kind, value in mine if kind == "problems" for p in value]
        if failed:
            problems.extend(failed)
            continue
        try:
            combine([value for _, value in mine])
        except DiagramError as exc:
            problems.extend(exc.problems)
    return problems


def _check_only(check, path) -> None:
    check(path)


def _problems_of(task):
    """("value", task()) or ("problems", the problems of the DiagramError it raised)."""
    try:
        return "value", task()
    except DiagramError as exc:
        return "problems", exc.problems


def check(path: str | Path, overrides: dict | None = None, *, source: str = "--set",
          with_sections: bool = True) -> Validation:
    """Run every check on the diagram file at ``path`` (with ``overrides`` as ``--set`` gives
    them, named ``source`` in messages) and return a :class:`Validation`. ``with_sections``
    checks the registered sections (``analysis:``, ``reproduce:``) the file has; they are checked
    on the file as written (each applies its own overrides)."""
    from .build import build_system

    out = Validation(str(path))
    diagram, problems = read_diagram(path, overrides, source)
    out.diagram = diagram
    if problems:
        if diagram is not None:
            _block_problems(diagram, problems)
        out.problems = problems
        return out
    out.part = diagram.sim is None and bool(diagram.exposed_inputs or diagram.exposed_outputs)
    try:
        out.system = build_system(diagram, part=out.part)
        if not out.part:
            _tick_checks(out.system)
    except DiagramError as exc:
        out.problems = list(exc.problems)
        return out
    except CoordsimError as exc:  # e.g. a block whose equations fail to build: a run fails there too
        out.problems = [Problem(SourceLocation(str(path)), f"the step function cannot be set up: {exc}")]
        return out
    if with_sections:
        out.problems.extend(p for p in _section_problems(Path(path), diagram) if p not in out.problems)
    return out


def validate(path: str | Path, overrides: dict | None = None, *, source: str = "--set",
             with_sections: bool = True) -> list[Problem]:
    """Every problem of the diagram file at ``path`` that a run, report, reproduction, sweep or
    FMU export of it would meet before doing any work: an empty list when there is none. See
    :func:`check` for the arguments; if this returns ``[]``, running the diagram with the same
    ``overrides`` raises no :class:`DiagramError`."""
    return check(path, overrides, source=source, with_sections=with_sections).problems
