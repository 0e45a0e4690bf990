"""The engine. Kernel modules sit at this level; applications built on it are subpackages.

Kernel (imports nothing from the subpackages but :mod:`.diagram`, the model it compiles):
``errors``, ``block`` (Block/Param/Port, registry), ``expressions``, ``build`` (Diagram -> System),
``compiler`` (System -> one symbolic tick), ``native`` (the tick as C), ``simulate``, ``batch``,
``timebase``, ``metrics``, ``results``, ``plain``, ``stdio``, ``blocktest``.

Subpackages: :mod:`.diagram` (model, reader, writer, schema), :mod:`.analysis` (linear analysis,
delay margins), :mod:`.report` (stability-margin reports, diagram pictures), :mod:`.reproduce`
(the seed's experiments), :mod:`.sweep` (parameter sweeps, Monte Carlo, Dask).
"""
