"""Cart-pole experiments of Section V-A (Figs. 3, 4a, 4b, 5), each writing a PNG and a JSON.

* :func:`~.figures.fig3`: NVC and SAC at 5 N from pi, and the smallest limit NVC still inverts at.
* :func:`~.figures.fig4a`: NVC, SAC, iLQR-limited and iLQR-unlimited from pi.
* :func:`~.montecarlo.montecarlo`: initial angles uniform in [0, 2 pi) (Fig. 4b).
* :func:`~.sweep.sweep_q`: a log grid over the theta and x_c weights of Q (Fig. 5).

Trials run through :func:`~.parallel.parallel_map` (joblib, or Dask with the same code).
"""

from .cartpole.figures import fig3, fig4a
from .cartpole.montecarlo import montecarlo
from .cartpole.sweep import sweep_q

__all__ = ["fig3", "fig4a", "montecarlo", "sweep_q"]
