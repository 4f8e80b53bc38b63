"""The outcome of :func:`~krasovskii._judges.simulation.simulate`: :class:`SimulationResult`."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from ..._errors import ValidationError
from ..._model.system import DelaySystem
from ..._serial import JsonLayout, Serialised
from ..._status import Status, raise_unless
from .trajectory import Trajectory

__all__ = ["SimulationResult"]


@dataclass(frozen=True, eq=False, repr=False)
class SimulationResult(Serialised):
    """A trajectory of eq (1) (or of the closed loop (3) when a gain was given).

    Attributes
    ----------
    t : (N,) ndarray
        Output times, increasing, ``t[-1] == T``.
    x : (N, n) ndarray
        The state x(t).
    z : (N, m) ndarray or None
        The output z(t) of eq (1); ``None`` when the system has no output (m = 0).
    zeta : (N, n rho) ndarray
        zeta(t) = int_{-r}^0 (m(tau) (x) I_n) x(t + tau) dtau, integrated with eq (27);
        for a system with several distributed terms, the zeta_j of every term (the
        order of ``system.distributed_terms(r)``) side by side, (N, n sum_j rho_j).
    r : float
        The delay.
    system : DelaySystem
        The system that was integrated (the closed loop when a gain K was given).
    stats : dict
        ``segments``, ``steps`` (accepted solver steps), ``nfev`` (right-hand side
        evaluations), ``rtol``, ``atol``, ``resync``, ``zeta0_error`` and
        ``zeta0_converged`` (the quadrature of zeta(0) for a non-constant history: its
        error estimate and whether it met the tolerance -- reported here, not warned).

    All arrays are read-only.  :meth:`state_at`, :meth:`zeta_at` and :meth:`output_at`
    evaluate the dense solution anywhere in [0, T] (the state also on the history
    [-H, 0], H = :attr:`history_length`).
    """

    t: np.ndarray
    x: np.ndarray
    z: Optional[np.ndarray]
    zeta: np.ndarray
    r: float
    system: DelaySystem = field(repr=False)
    stats: dict = field(default_factory=dict)
    _trajectory: Optional[Trajectory] = field(default=None, repr=False)

    _json = JsonLayout(omit=("zeta", "r", "system", "stats"), omit_none=("z",),
                       extra={"final_norm": "final_norm"})

    def __repr__(self):
        return (f"SimulationResult(n={self.x.shape[1]}, r={self.r:g}, T={self.T:g}, "
                f"points={self.t.size}, final_norm={self.final_norm:.6g})")

    def __str__(self):
        lines = [f"simulation of {self.system!r}",
                 f"  delay r = {self.r:g}, t in [0, {self.T:g}], {self.t.size} output points",
                 f"  ||x(0)|| = {np.linalg.norm(self.x[0]):.6g}, "
                 f"||x(T)|| = {self.final_norm:.6g}, max ||x|| = "
                 f"{float(np.max(np.linalg.norm(self.x, axis=1))):.6g}"]
        if self.z is not None:
            lines.append(f"  ||z(T)|| = {float(np.linalg.norm(self.z[-1])):.6g}")
        st = self.stats
        if st:
            lines.append(f"  DOP853 rtol={st.get('rtol', 0):g} atol={st.get('atol', 0):g}: "
                         f"{st.get('segments', 0)} segments, {st.get('steps', 0)} steps, "
                         f"{st.get('nfev', 0)} evaluations")
        return "\n".join(lines)

    @property
    def T(self) -> float:
        """The final time."""
        return float(self.t[-1])

    @property
    def history_length(self) -> float:
        """H: the state is the initial history on [-H, 0] (H = r for the paper's model,
        ``system.history_length(r)`` with several delays)."""
        tr = self._trajectory
        return float(tr.H) if tr is not None else float(self.r)

    @property
    def final_norm(self) -> float:
        """||x(T)||, the Euclidean norm of the final state."""
        return float(np.linalg.norm(self.x[-1]))

    def _times(self, times, lo):
        arr = np.asarray(times, dtype=float)
        if not np.all(np.isfinite(arr)):
            raise ValidationError("times: expected finite times")
        tol = 1e-12 * max(1.0, self.T)
        if arr.size and (arr.min() < lo - tol or arr.max() > self.T + tol):
            raise ValidationError(
                f"times: expected times in [{lo:g}, {self.T:g}], got "
                f"[{arr.min():g}, {arr.max():g}]")
        return arr

    def state_at(self, times) -> np.ndarray:
        """x at arbitrary times in [-H, T] from the dense output (history for t < 0).

        Returns shape (n,) for a scalar time and (k, n) for k times.
        """
        H = self.history_length
        arr = self._times(times, -H)
        out = self._trajectory.x_at(np.clip(arr.ravel(), -H, self.T))
        return out[0] if arr.ndim == 0 else out.reshape(arr.shape + (out.shape[1],))

    def zeta_at(self, times) -> np.ndarray:
        """zeta at times in [0, T] (dense): (n rho,) for a scalar, (k, n rho) for k times."""
        arr = self._times(times, 0.0)
        y = self._trajectory.y_at(np.clip(arr.ravel(), 0.0, self.T))[:, self.system.n:]
        return y[0] if arr.ndim == 0 else y.reshape(arr.shape + (y.shape[1],))

    def output_at(self, times) -> Optional[np.ndarray]:
        """z at times in [0, T] (dense), or None when m = 0."""
        if self.system.m == 0:
            return None
        arr = self._times(times, 0.0)
        z, _ = self._trajectory.output_and_w(np.clip(arr.ravel(), 0.0, self.T))
        return z[0] if arr.ndim == 0 else z.reshape(arr.shape + (z.shape[1],))

    @property
    def status(self) -> Status:
        """COMPUTED: a trajectory within the integrator's tolerances (no stability claim);
        UNKNOWN when the quadrature of zeta(0) missed its tolerance (``stats``)."""
        if self.stats.get("zeta0_converged", True) is False:
            return Status.UNKNOWN
        return Status.COMPUTED

    @property
    def why(self) -> str:
        """Empty, or why zeta(0) is uncertain."""
        if self.status == Status.UNKNOWN:
            return (f"the quadrature of zeta(0) did not meet its tolerance (error estimate "
                    f"{self.stats.get('zeta0_error', float('nan')):.3g})")
        return ""

    def raise_for_status(self):
        """Return self when COMPUTED, else raise :class:`~krasovskii._errors.ResultError`."""
        return raise_unless(self, (Status.COMPUTED,))

    def to_dict(self) -> dict:
        """JSON-ready dict: ``t``, ``x``, ``z`` (only when there is an output),
        ``final_norm``, ``status`` and ``why``."""
        return super().to_dict()

    def plot(self, ax=None, path=None):
        """Plot the state components (and the output, if any) against t.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Draw into these axes; a new figure is made otherwise.
        path : str or Path, optional
            Save the figure there (rendered with the Agg backend; the global matplotlib
            backend is left alone).

        Returns
        -------
        matplotlib.axes.Axes

        Raises
        ------
        ImportError
            If matplotlib is not installed (``pip install krasovskii[plot]``).
        """
        import importlib.util
        if importlib.util.find_spec("matplotlib") is None:  # pragma: no cover
            raise ImportError("plotting needs matplotlib: pip install 'krasovskii[plot]'") from None
        if ax is None:
            if path is not None:
                from matplotlib.backends.backend_agg import FigureCanvasAgg
                from matplotlib.figure import Figure
                fig = Figure(figsize=(7, 4))
                FigureCanvasAgg(fig)
                ax = fig.add_subplot(1, 1, 1)
            else:
                import matplotlib.pyplot as plt
                _, ax = plt.subplots(figsize=(7, 4))
        for i in range(self.x.shape[1]):
            ax.plot(self.t, self.x[:, i], label=f"x{i + 1}")
        if self.z is not None:
            for i in range(self.z.shape[1]):
                ax.plot(self.t, self.z[:, i], linestyle="--", label=f"z{i + 1}")
        ax.set_xlabel("t")
        ax.set_title(f"simulation, r = {self.r:g}")
        ax.axhline(0.0, color="0.7", linewidth=0.5)
        ax.legend(loc="best", fontsize="small")
        if path is not None:
            fig = ax.figure
            if fig.canvas is None or type(fig.canvas).__name__ == "FigureCanvasBase":
                from matplotlib.backends.backend_agg import FigureCanvasAgg
                FigureCanvasAgg(fig)
            fig.savefig(str(path), dpi=120, bbox_inches="tight")
        return ax
