"""Parameter sweeps and Monte Carlo runs: a base scenario, a grid of overrides, one run per point.

:mod:`.spec` reads a sweep file into a :class:`~.spec.SweepPlan` (every point validated),
:mod:`.engine` runs the points not yet done (resumable, local processes or Dask) and writes
the outputs, :mod:`.tables` makes the tidy table and the statistics, :mod:`.figures` the figure.
"""
