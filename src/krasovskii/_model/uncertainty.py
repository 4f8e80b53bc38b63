"""Linear-fractional uncertainty with full-block constraints (eqs 54-57).

Each block perturbs one of the ten matrices (A1 B1 A2 A3 B2 C1 D1 C2 C3 D2) by

    G_i (I - Delta_i F_i)^{-1} Delta_i H_i,

with Delta_i in the set (55) ``[I; Delta]^T [[Xi^{-1}, Lambda], [*, Gamma]] [I; Delta] >= 0``,
Xi > 0, Gamma <= 0 (read as printed, PAPER-NOTES item 4).  ``norm_bound = true`` is the
shortcut ||Delta|| <= 1: Xi = I, Lambda = 0, Gamma = -I, F = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as sla

from .._validate import as_matrix, check_magnitude, short_repr
from .._errors import DimensionError, ValidationError

__all__ = ["UncertaintyBlock", "Uncertainty", "TARGETS", "STATE_TARGETS", "OUTPUT_TARGETS"]

TARGETS = ("A1", "B1", "A2", "A3", "B2", "C1", "D1", "C2", "C3", "D2")
STATE_TARGETS = TARGETS[:5]
OUTPUT_TARGETS = TARGETS[5:]


@dataclass(frozen=True, eq=False)
class UncertaintyBlock:
    """One term G (I - Delta F)^{-1} Delta H on the matrix ``on``.

    Delta is (G.shape[1], H.shape[0]); Xi (p x p), Lambda (p x m'), Gamma (m' x m'), F (p x m')
    with m' = G.shape[1] and p = H.shape[0].
    """

    on: str
    G: np.ndarray
    H: np.ndarray
    F: np.ndarray
    Xi: np.ndarray
    Lambda: np.ndarray
    Gamma: np.ndarray

    @property
    def delta_shape(self):
        return (self.G.shape[1], self.H.shape[0])

    def is_well_posed(self) -> bool:
        """Condition (57) (or (61)): exists alpha > 0 making the matrix positive definite."""
        return _well_posed(self)

    def sample_delta(self, rng, *, boundary: bool = True) -> np.ndarray:
        """A random admissible Delta (on the boundary of the set (55) if ``boundary``)."""
        mm, p = self.delta_shape
        Gi = np.linalg.inv(self.Gamma) if np.linalg.matrix_rank(self.Gamma) == mm else None
        if Gi is None:
            raise ValidationError(f"uncertainty on {self.on}: sampling needs Gamma < 0")
        negG_isqrt = np.real(sla.sqrtm(np.linalg.inv(-self.Gamma)))
        center = -Gi @ self.Lambda.T
        W = np.linalg.inv(self.Xi) - self.Lambda @ Gi @ self.Lambda.T
        W_sqrt = np.real(sla.sqrtm(0.5 * (W + W.T)))
        Q = rng.standard_normal((mm, p))
        U, s, Vt = np.linalg.svd(Q, full_matrices=False)
        if boundary:
            Q = U @ Vt
        else:
            Q = U @ np.diag(rng.uniform(0, 1, size=s.shape)) @ Vt
        return center + negG_isqrt @ Q @ W_sqrt

    def perturbation(self, delta) -> np.ndarray:
        """G (I - Delta F)^{-1} Delta H."""
        mm = self.G.shape[1]
        return self.G @ np.linalg.solve(np.eye(mm) - delta @ self.F, delta @ self.H)


def _well_posed(b: UncertaintyBlock) -> bool:
    if not np.any(b.F):
        return True
    mm = b.G.shape[1]
    p = b.H.shape[0]
    for alpha in np.logspace(-6, 6, 121):
        top = np.hstack([np.eye(mm), -np.eye(mm) - alpha * b.F.T @ b.Lambda, alpha * b.F.T])
        mid = np.hstack([np.zeros((mm, mm)), np.eye(mm) - alpha * b.Gamma, np.zeros((mm, p))])
        bot = np.hstack([np.zeros((p, mm)), np.zeros((p, mm)), alpha * b.Xi])
        Mx = np.vstack([top, mid, bot])
        Mx = np.triu(Mx) + np.triu(Mx, 1).T
        if np.linalg.eigvalsh(Mx)[0] > 1e-10:
            return True
    return False


@dataclass(frozen=True, eq=False)
class Uncertainty:
    """A set of uncertainty blocks on a system (eq 54), Delta = (+) Delta_i in U (56).

    Parameters
    ----------
    blocks : tuple of UncertaintyBlock
        One term G (I - Delta F)^{-1} Delta H each, validated against the system by
        :meth:`block` (or read from a system file's ``[[uncertainty]]`` array by
        :meth:`from_dicts`).

    Attributes
    ----------
    blocks : tuple of UncertaintyBlock
    """

    blocks: tuple

    @classmethod
    def from_dicts(cls, items, system) -> "Uncertainty":
        """The ``[[uncertainty]]`` array of a system file."""
        if isinstance(items, dict):
            items = [items]
        if not isinstance(items, list) or not items:
            raise ValidationError("[[uncertainty]]: expected an array of tables")
        return cls(tuple(cls.block(system, **_keys(it, k)) for k, it in enumerate(items)))

    @staticmethod
    def block(system, *, on, G, H, F=None, Xi=None, Lambda=None, Gamma=None,
              norm_bound=False, name=None) -> UncertaintyBlock:
        """Validate one block against ``system``."""
        where = name or f"uncertainty on {short_repr(on)}"
        if not isinstance(on, str) or on not in TARGETS:
            raise ValidationError(f"{where}: 'on' must be one of {', '.join(TARGETS)}, got "
                                  f"{short_repr(on)}")
        if not isinstance(norm_bound, (bool, np.bool_)):
            raise ValidationError(f"{where}: norm_bound: expected true or false, got "
                                  f"{short_repr(norm_bound)}")
        target = getattr(system, on)
        rows, cols = target.shape
        G = as_matrix(G, f"{where}: G", (rows, None))
        H = as_matrix(H, f"{where}: H", (None, cols))
        mm, p = G.shape[1], H.shape[0]
        if norm_bound:
            if any(x is not None for x in (Xi, Lambda, Gamma)):
                raise ValidationError(f"{where}: norm_bound = true excludes Xi, Lambda, Gamma")
            if mm != p:
                raise DimensionError(
                    f"{where}: norm_bound needs a square Delta; G has {mm} columns, H {p} rows")
            Xi, Lambda, Gamma = np.eye(p), np.zeros((p, mm)), -np.eye(mm)
        if Xi is None or Gamma is None:
            raise ValidationError(f"{where}: expected Xi and Gamma (or norm_bound = true)")
        Xi = as_matrix(Xi, f"{where}: Xi", (p, p), symmetric=True)
        if np.linalg.eigvalsh(Xi)[0] <= 0:
            raise ValidationError(f"{where}: Xi must be positive definite (Xi^-1 > 0 in (55))")
        Gamma = as_matrix(Gamma, f"{where}: Gamma", (mm, mm), nsd=True)
        Lambda = as_matrix(np.zeros((p, mm)) if Lambda is None else Lambda,
                           f"{where}: Lambda", (p, mm))
        F = as_matrix(np.zeros((p, mm)) if F is None else F, f"{where}: F", (p, mm))
        # the limit on model entries (krasovskii._limits, entry_magnitude): these enter the
        # LMIs (67) as the system matrices do
        for label, X in (("G", G), ("H", H), ("F", F), ("Xi", Xi), ("Lambda", Lambda),
                         ("Gamma", Gamma)):
            check_magnitude(X, f"{where}: {label}")
        blk = UncertaintyBlock(on=on, G=G, H=H, F=F, Xi=Xi, Lambda=Lambda, Gamma=Gamma)
        if not blk.is_well_posed():
            raise ValidationError(
                f"{where}: the LFT is ill-posed: (I - Delta F) may be singular on the set (55); "
                "condition (57) has no alpha > 0")
        return blk

    # -------------------------------------------------------------- stacked data (63)-(65)
    @property
    def state_blocks(self):
        return [b for b in self.blocks if b.on in STATE_TARGETS]

    @property
    def output_blocks(self):
        return [b for b in self.blocks if b.on in OUTPUT_TARGETS]

    def ordered(self):
        """State-side blocks first, then output-side blocks (the order of G in (63))."""
        return self.state_blocks + self.output_blocks

    def multipliers(self):
        """(F, Theta1, Theta2, Theta3) = ((+)F_i, (+)Xi_i, (+)Lambda_i, (+)Gamma_i), eq (64)."""
        bl = self.ordered()
        return (sla.block_diag(*[b.F for b in bl]), sla.block_diag(*[b.Xi for b in bl]),
                sla.block_diag(*[b.Lambda for b in bl]), sla.block_diag(*[b.Gamma for b in bl]))

    def G_rows(self, n, m):
        """G_state (n x sum m_i over state blocks, zero elsewhere) and G_out (m x ...)."""
        bl = self.ordered()
        widths = [b.G.shape[1] for b in bl]
        Gs = np.zeros((n, sum(widths)))
        Go = np.zeros((m, sum(widths)))
        c = 0
        for b, w in zip(bl, widths):
            if b.on in STATE_TARGETS:
                Gs[:, c:c + w] = b.G
            else:
                Go[:, c:c + w] = b.G
            c += w
        return Gs, Go

    # -------------------------------------------------------------- sampling
    def sample(self, rng, *, boundary: bool = True):
        """One admissible (Delta_1, ..., Delta_k)."""
        return [b.sample_delta(rng, boundary=boundary) for b in self.blocks]

    def perturbed(self, system, deltas):
        """The system (54) for the given Deltas."""
        from dataclasses import replace
        mats = {k: np.array(getattr(system, k)) for k in TARGETS}
        for b, d in zip(self.blocks, deltas):
            mats[b.on] = mats[b.on] + b.perturbation(d)
        return replace(system, **mats)


def _keys(item, k):
    if not isinstance(item, dict):
        raise ValidationError(f"[[uncertainty]] #{k + 1}: expected a table")
    allowed = {"on", "G", "H", "F", "Xi", "Lambda", "Gamma", "norm_bound"}
    bad = set(item) - allowed
    if bad:
        raise ValidationError(f"[[uncertainty]] #{k + 1}: unknown field(s) "
                              f"{sorted(short_repr(str(b), 40) for b in bad)[:5]}; "
                              f"expected some of {sorted(allowed)}")
    for req in ("on", "G", "H"):
        if req not in item:
            raise ValidationError(f"[[uncertainty]] #{k + 1}: missing field {req!r}")
    out = dict(item)
    on = item["on"]
    out["name"] = f"[[uncertainty]] #{k + 1} (on {on if on in TARGETS else short_repr(on)})"
    return out
