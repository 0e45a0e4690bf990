"""FMU exchange: export blocks as FMI co-simulation FMUs, import FMUs as blocks.

* :func:`coordsim.fmus.export.export_block` / :func:`~coordsim.fmus.export.export_fmu`:
  a discrete symbolic block -> a native FMI 2.0 (or 3.0) co-simulation ``.fmu``;
* :mod:`coordsim.fmus.archive`: checks and extracts untrusted FMU archives;
* :mod:`coordsim.fmus.importer`: runs an FMU through fmpy (used by the ``fmu`` block).
"""
from .errors import FmuArchiveError, FmuError

__all__ = ["FmuError", "FmuArchiveError"]
