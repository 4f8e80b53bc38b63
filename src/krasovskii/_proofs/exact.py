"""The model as exact numbers: the system matrices, the basis, the supply and the
uncertainty, read from the file's literals (a decimal is the rational it spells); the basis
(M, m(0)) as proved when it was built (rationals, or exact numbers such as ``pi/3``).

The float model the solver saw is the rounding of these numbers.  Where a system file's
literal table is given (:attr:`~krasovskii._interface.files.SystemFile.literals`, the TOML
document with every float kept as a ``Fraction``) a matrix is taken from it when it
rounds to the model's floats entry by entry; otherwise each float is read as the decimal
it spells (:func:`~.balls.decimal_fraction`), which is the literal for any literal of at
most 15 significant digits.  Every matrix records where it came from (``sources``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction
from typing import Optional

import numpy as np

from .balls import decimal_fraction, fmpq_of
from .symbolic import NotProvable, exact_basis, exact_expression, verify_combination

__all__ = ["ExactSystem", "exact_system", "closed_loop_model", "exact_slot",
           "exact_uncertainty", "stacked_G", "as_fmpq", "NotProvable"]

_MATS = ("A1", "A2", "B1", "B2", "C1", "C2", "D1", "D2")


def _decimals(F) -> np.ndarray:
    F = np.asarray(F, dtype=float)
    out = np.empty(F.shape, dtype=object)
    for idx in np.ndindex(F.shape):
        out[idx] = decimal_fraction(F[idx])
    return out


def _binary(F) -> np.ndarray:
    F = np.asarray(F, dtype=float)
    out = np.empty(F.shape, dtype=object)
    for idx in np.ndindex(F.shape):
        out[idx] = Fraction(float(F[idx]))
    return out


def _literal(lit, F) -> Optional[np.ndarray]:
    """The literal as a Fraction array if it rounds to the floats F entry by entry (a
    literal with fewer columns than F is padded with zeros when F's others are zero: the
    kernel coefficients of a basis enlarged by the degree of the LMIs)."""
    if lit is None:
        return None
    try:
        arr = np.array(lit, dtype=object)
        if arr.ndim == 2 and F.ndim == 2 and arr.shape[0] == F.shape[0] and \
                arr.shape[1] < F.shape[1] and not np.any(F[:, arr.shape[1]:]):
            arr = np.hstack([arr, np.zeros((F.shape[0], F.shape[1] - arr.shape[1]),
                                           dtype=object)])
        if arr.size != F.size:
            return None
        arr = arr.reshape(F.shape)
        out = np.empty(F.shape, dtype=object)
        for idx in np.ndindex(F.shape):
            v = arr[idx]
            if isinstance(v, bool) or not isinstance(v, (int, Fraction)):
                return None
            if float(v) != float(F[idx]):
                return None
            out[idx] = Fraction(v)
        return out
    except (TypeError, ValueError):
        return None


def _matrix(name, lit, F, sources):
    got = _literal(lit, F)
    if got is not None:
        sources[name] = "file literal"
        return got
    if lit is None and not np.any(F):
        sources[name] = "zero"
        return _decimals(F)
    sources[name] = "decimal of the float" if lit is None else \
        "decimal of the float (the file's literal is not the model's matrix)"
    return _decimals(F)


@dataclass(frozen=True, eq=False)
class ExactSystem:
    """The matrices of eq (1) and the basis (M, m(0)) of eq (2) as exact object arrays.

    Entries are Fractions, or exact sympy numbers where the model is irrational (a basis
    or kernel written with ``pi``: M holds ``pi/3``); the proofs turn those into balls at
    their working precision (:func:`~.balls.arb_of_exact`).

    Attributes
    ----------
    mats : dict
        ``A1 ... D2``, ``A3``, ``C3`` -> object arrays of Fraction (the model's shapes).
    M, m0 : object arrays of Fraction
    sources : dict
        Where each item came from ("file literal", "decimal of the float", ...).
    """

    mats: dict
    M: np.ndarray
    m0: np.ndarray
    n: int
    rho: int
    sources: dict = field(default_factory=dict)
    #: the file's literal table it was read from (supply, uncertainty), if any
    literals: Optional[dict] = field(default=None, repr=False)

    def __getitem__(self, name):
        return self.mats[name]

    def rational(self) -> bool:
        """Every entry is a rational (none is an exact irrational such as ``pi/3``)."""
        from .balls import is_exact_irrational
        arrays = [self.M, self.m0] + [np.asarray(X, dtype=object) for X in self.mats.values()]
        return not any(is_exact_irrational(x) for A in arrays
                       for x in np.asarray(A, dtype=object).flat)

    def closed_loop(self, K, *, decimal: bool = False) -> "ExactSystem":
        """The closed loop (3) under u = K x, K read exactly: the binary rationals of the
        floats (the gain as a design implements it), or with ``decimal`` the decimals
        they spell (a gain typed by a user)."""
        if isinstance(K, np.ndarray) and K.dtype == object:
            Kx = K
        else:
            Kx = _decimals(K) if decimal else _binary(K)
        m = self.mats
        mats = dict(m)
        mats["A1"] = m["A1"] + m["B1"].dot(Kx)
        mats["C1"] = m["C1"] + m["D1"].dot(Kx)
        mats["B1"] = np.zeros((self.n, 0), dtype=object)
        mats["D1"] = np.zeros((m["C1"].shape[0], 0), dtype=object)
        return ExactSystem(mats=mats, M=self.M, m0=self.m0, n=self.n, rho=self.rho,
                           sources={**self.sources, "A1": "A1 + B1 K (exact)",
                                    "C1": "C1 + D1 K (exact)"}, literals=self.literals)


def exact_system(system, literals=None) -> ExactSystem:
    """The exact rational model of ``system`` (see the module docstring).

    Parameters
    ----------
    system : DelaySystem
    literals : dict or ExactSystem, optional
        A system file's literal table (``SystemFile.literals``), or an exact model made
        already (e.g. a closed loop ``exact_system(open, lit).closed_loop(K)``): it is
        returned after a check that it rounds to ``system``.

    Raises
    ------
    NotProvable
        If the basis or kernel coefficients cannot be made exact, or an exact model
        given is not ``system``.

    Returns
    -------
    ExactSystem
        The matrices, basis and kernel coefficients as exact rationals (or exact
        expressions), with the source of each.
    """
    if hasattr(system, "require_single_delay"):
        system.require_single_delay("the proofs")
    if isinstance(literals, ExactSystem):
        _check_model(literals, system)
        return literals
    lit = literals or {}
    sysl = lit.get("system", {}) if isinstance(lit.get("system"), dict) else {}
    kern = lit.get("kernel", {}) if isinstance(lit.get("kernel"), dict) else {}
    sources = {}
    mats = {name: _matrix(name, sysl.get(name), np.asarray(getattr(system, name)), sources)
            for name in _MATS}
    texts = kern.get("basis")
    texts = [t for t in texts if isinstance(t, str)] if isinstance(texts, list) else None
    M, m0, exprs, src = exact_basis(system.basis, texts)
    sources["basis"] = src
    n = system.n
    for name in ("A3", "C3"):
        F = np.asarray(getattr(system, name))
        kernels = kern.get(name + "_tau")
        if kernels is not None and exprs is not None and F.size:
            mats[name] = _kernel_coefficients(name, kernels, F, exprs, n)
            sources[name] = f"{name}_tau of the file, coefficients verified symbolically"
        else:
            mats[name] = _matrix(name, kern.get(name), F, sources)
    return ExactSystem(mats=mats, M=M, m0=m0, n=n, rho=system.rho, sources=sources,
                       literals=literals)


def closed_loop_model(system, literals, K):
    """The exact closed loop under a gain typed by a user (its decimals), or ``literals``
    unchanged when the model cannot be made exact (the proof then says why).

    Parameters
    ----------
    system : DelaySystem
        The open loop.
    literals : dict or ExactSystem or None
        The open loop's exact model (a system file's literal table).
    K : (p, n) array_like
        The gain, read as the decimals it spells.

    Returns
    -------
    ExactSystem or dict or None
        The exact closed loop, or ``literals`` when the model cannot be made exact.
    """
    try:
        return exact_system(system, literals).closed_loop(
            np.asarray(K, dtype=float).reshape(system.p, system.n), decimal=True)
    except (NotProvable, ValueError):
        return literals


def _check_model(exact, system):
    """An exact model given for ``system`` must round to it (same shapes, 1e-12)."""
    pairs = [(name, exact.mats[name], np.asarray(getattr(system, name)))
             for name in _MATS + ("A3", "C3")]
    for name, X, F in pairs:
        if X.shape != F.shape:
            raise NotProvable(f"{name}: the exact model has shape {X.shape}, the system {F.shape}")
        if F.size:
            Xf = np.array(X.astype(float), dtype=float)
            if np.max(np.abs(Xf - F)) > 1e-12 * (1.0 + np.max(np.abs(F))):
                raise NotProvable(f"{name}: the exact model given is not this system's")


def _kernel_coefficients(name, kernels, F, exprs, n):
    rows = F.shape[0]
    rho = len(exprs)
    if not isinstance(kernels, list) or len(kernels) != rows:
        raise NotProvable(f"{name}_tau: not a {rows} x {n} table")
    out = np.empty(F.shape, dtype=object)
    for a in range(rows):
        if not isinstance(kernels[a], list) or len(kernels[a]) != n:
            raise NotProvable(f"{name}_tau: not a {rows} x {n} table")
        for b in range(n):
            entry = kernels[a][b]
            target = exact_expression(entry if isinstance(entry, str) else
                                      str(entry) if isinstance(entry, int) else
                                      repr(float(entry)))
            cols = [i * n + b for i in range(rho)]
            coeffs = verify_combination(target, list(exprs), F[a, cols])
            for i, c in zip(cols, coeffs):
                out[a, i] = c
    return out


# ----------------------------------------------------------------------------- supply
def _eye(k):
    out = np.empty((k, k), dtype=object)
    for idx in np.ndindex(out.shape):
        out[idx] = Fraction(int(idx[0] == idx[1]))
    return out


def _zeros(r, c):
    out = np.empty((r, c), dtype=object)
    out[...] = Fraction(0)
    return out


def _scalar(lit, value: float) -> Fraction:
    """A number of the supply: its file literal when it rounds to the model's float, else
    the float's decimal."""
    if isinstance(lit, (int, Fraction)) and not isinstance(lit, bool) and float(lit) == value:
        return Fraction(lit)
    return decimal_fraction(value)


def exact_slot(supply, data: dict, literals: Optional[dict] = None) -> dict:
    """The supply-rate data of :func:`~krasovskii._lmi.dissipative.supply_slot`, exact.

    ``data`` is the constant data of the program (the float slot it was built with).  Its
    factor ``Lz`` of J1^{-1} = Lz^T Lz is used when it is exact (verified in rationals),
    as it is for the L2 gain, passivity and sector supplies.  A fixed gamma of an L2
    supply is the file's literal when the program used it, else the binary rational of
    the float the program used (the bound that is reported).
    """
    sl = (literals or {}).get("supply", {})
    sl = sl if isinstance(sl, dict) else {}
    m, q, k = data["m"], data["q"], data["k"]
    out = {"k": k, "gamma_var": data["gamma_var"]}
    if supply.kind == "l2":
        out["J2"], out["Lz"] = _zeros(m, q), _eye(m)
        if not data["gamma_var"]:
            g_float = -float(np.asarray(data["J3"])[0, 0])
            g = _scalar(sl.get("gamma"), g_float) if sl.get("gamma") is not None \
                and float(sl["gamma"]) == g_float else Fraction(g_float)
            out["J3"], out["Dz"] = -g * _eye(q), -g * _eye(m)
        return out
    if supply.kind == "passivity":
        J1inv, J2, J3 = _zeros(m, m), -_eye(m), _zeros(q, q)
    elif supply.kind == "sector":
        a = _scalar(sl.get("alpha"), float(supply.alpha))
        b = _scalar(sl.get("beta"), float(supply.beta))
        J1inv, J2, J3 = _eye(m), -(a + b) / 2 * _eye(m), a * b * _eye(q)
    else:
        J1inv = _matrix("J1inv", sl.get("J1inv"), supply.J1inv, {})
        J2 = _matrix("J2", sl.get("J2"), supply.J2, {})
        J3 = _matrix("J3", sl.get("J3"), supply.J3, {})
    Lz = _binary(data["Lz"])
    if (Lz.size and not np.array_equal(Lz.T.dot(Lz), J1inv)) or (not Lz.size and np.any(J1inv)):
        raise NotProvable("supply: the factor of J1^{-1} used by the LMIs is not exact")
    out.update(J2=J2, Lz=Lz, J3=J3, Dz=-_eye(k))
    return out


# ----------------------------------------------------------------------------- uncertainty
def exact_uncertainty(unc, literals: Optional[dict] = None) -> dict:
    """The constant uncertainty data of :func:`~krasovskii._lmi.robust.uncertainty_data`
    (unc_F, unc_T1..T3, unc_Gs, unc_Go), exact, and each block's exact H (``H`` by block,
    in the order of ``unc.ordered()``)."""
    items = (literals or {}).get("uncertainty")
    items = items if isinstance(items, list) else [items] if isinstance(items, dict) else []
    exact = {}
    for k, b in enumerate(unc.blocks):
        it = items[k] if k < len(items) and isinstance(items[k], dict) else {}
        if it.get("on", b.on) != b.on:
            it = {}
        mats = {}
        for name in ("G", "H", "F", "Xi", "Lambda", "Gamma"):
            F = np.asarray(getattr(b, name))
            if it.get("norm_bound") is True and name in ("Xi", "Lambda", "Gamma"):
                mats[name] = _binary(F)  # I, 0, -I: exact
            else:
                mats[name] = _matrix(name, it.get(name), F, {})
        exact[id(b)] = mats
    bl = unc.ordered()
    if any(np.any(exact[id(b)]["F"]) for b in bl):
        raise NotProvable("uncertainty: F != 0, the well-posedness (57) is not proved here")

    def diag(name):
        mats = [exact[id(b)][name] for b in bl]
        r = sum(x.shape[0] for x in mats)
        c = sum(x.shape[1] for x in mats)
        out = _zeros(r, c)
        i = j = 0
        for x in mats:
            out[i:i + x.shape[0], j:j + x.shape[1]] = x
            i, j = i + x.shape[0], j + x.shape[1]
        return out

    widths = [exact[id(b)]["G"].shape[1] for b in bl]
    return {"unc_F": diag("F"), "unc_T1": diag("Xi"), "unc_T2": diag("Lambda"),
            "unc_T3": diag("Gamma"), "_blocks": [(b.on, exact[id(b)]) for b in bl],
            "_widths": widths}


def stacked_G(unc_exact, n: int, m: int):
    """G_state and G_out of :meth:`~krasovskii._model.uncertainty.Uncertainty.G_rows`, exact."""
    from .._model.uncertainty import STATE_TARGETS
    blocks, widths = unc_exact["_blocks"], unc_exact["_widths"]
    Gs, Go = _zeros(n, sum(widths)), _zeros(m, sum(widths))
    c = 0
    for (on, mats), w in zip(blocks, widths):
        if on in STATE_TARGETS:
            Gs[:, c:c + w] = mats["G"]
        else:
            Go[:, c:c + w] = mats["G"]
        c += w
    return Gs, Go


def as_fmpq(A):
    """An object array of Fraction -> python-flint ``fmpq_mat``."""
    from flint import fmpq_mat
    A = np.asarray(A, dtype=object)
    out = fmpq_mat(A.shape[0], A.shape[1])
    for i in range(A.shape[0]):
        for j in range(A.shape[1]):
            out[i, j] = fmpq_of(A[i, j])
    return out
