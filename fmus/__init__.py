"""FMU exchange: export blocks as FMI co-simulation FMUs, import FMUs as blocks.

* :func:`coordsim.fmus.export.export_block` / :func:`~coordsim.fmus.export.export_fmu`:
  a discrete symbolic block -> a native FMI 2.0 (or 3.0) co-simulation ``.fmu``;
* :func:`coordsim.fmus.export.export_subsystem` (:mod:`coordsim.fmus.subsystem`): a discrete
  sub-diagram -> one such FMU, its exposed ports the FMU's ports;
* :mod:`coordsim.fmus.archive`: checks and extracts untrusted FMU archives;
* :mod:`coordsim.fmus.importer`: runs an FMU through fmpy, co-simulation or model exchange
  (integrated with its events), for the ``fmu`` block.
"""
from .errors import FmuArchiveError, FmuError

__all__ = ["FmuError", "FmuArchiveError"]
