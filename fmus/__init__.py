"""FMU exchange: export blocks and diagrams as FMUs, import FMUs as blocks.

* :func:`coordsim.fmus.export.export_block` / :func:`~coordsim.fmus.export.export_fmu`:
  a symbolic block (discrete, continuous, stateless, or noise-free stochastic) -> a native
  FMI 2.0 (or 3.0) co-simulation ``.fmu`` with its C sources;
* :func:`coordsim.fmus.export.export_subsystem` / :func:`~coordsim.fmus.export.export_diagram`
  (:mod:`coordsim.fmus.subsystem`): a sub-diagram or a whole diagram -> one such FMU, the
  engine's tick (RK4 with substeps) inside;
* :func:`coordsim.fmus.me_export.export_model_exchange`: a diagram or block -> an FMI 2.0
  model-exchange FMU with exact directional derivatives;
* :mod:`coordsim.fmus.model_description`: the modelDescription.xml of all of them;
* :mod:`coordsim.fmus.archive`: checks and extracts untrusted FMU archives;
* :mod:`coordsim.fmus.importer`: runs an FMU through fmpy, co-simulation or model exchange
  (integrated with its events), for the ``fmu`` block.
"""
from .errors import FmuArchiveError, FmuError

__all__ = ["FmuError", "FmuArchiveError"]
