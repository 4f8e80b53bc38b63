"""Studies of many independent points: stability charts and Monte Carlo populations.

Work is cut into chunks and run serially or by dask.distributed -- by default serially or
on worker processes as the size of the job and the free cores say (``placement``), an
embedded cluster or an existing one when asked -- and every finished chunk is written to a
zarr store, so an interrupted study resumes where it stopped.

Modules, lowest first:

``spec``
    Grids ``LO:HI:M`` and matrix entries ``A1[0,0]`` / ``K[0,1]``.
``store``
    The zarr store (chunks written as they finish, resume, nothing executed on reading).
``cluster``
    The embedded LocalCluster (localhost only), connections to a scheduler (TLS), and the
    loop that runs chunks and hands each result to the store.
``placement``
    The default: serial or worker processes, by the estimated work and the free cores.
``chart``
    :func:`stability_chart`: abscissa and LMI certificates on a (r, parameter) grid.
``sampling``
    Admissible uncertainties Delta of the set (55)-(56): boundary and uniform samplers, and
    the worst admissible feedthrough.
``montecarlo``
    :func:`monte_carlo`: a population of admissible Delta, the abscissa and the true L2 gain
    of each closed loop, and the certified robust gamma beside them.
"""

from .chart import ChartRun, chart_study, stability_chart
from .cluster import SERIAL, connect, embedded_cluster
from .montecarlo import MonteCarloResult, monte_carlo

__all__ = ["stability_chart", "chart_study", "ChartRun", "monte_carlo", "MonteCarloResult",
           "embedded_cluster", "connect", "SERIAL"]
