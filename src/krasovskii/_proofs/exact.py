"""The model as exact numbers: the system matrices, the basis, the supply and the
uncertainty, read from the file's literals (a decimal is the rational it spells); the basis
(M, m(0)) as proved when it was built (rationals, or exact numbers such as ``pi/3``).

The float model the solver saw is the rounding of these numbers.  Where a system file's
literal table is given (:attr:`~krasovskii._interface.files.SystemFile.literals`, the TOML
document with every float kept as a ``Fraction``) a matrix is taken from it when it
rounds to the model's floats entry by entry; otherwise each float is read as the decimal
it spells (:func:`~.balls.decimal_fraction`), which is the literal for any literal of at
most 15 significant digits.  Every matrix records where it came from (``sources``).

A system with further delays and kernel segments (issue 17) gets them exact as well
(:class:`ExactDelay`, :class:`ExactSegment`): each delay and window edge an affine function
``scale r + offset`` with rational coefficients read from the text it was written as
(``"r/2"``, ``"0.5*r"``, ``"r + 0.2"``: the decimals as written), the matrices of each
``[[delay]]`` (tables at the same delay summed, as the model merges them) and of each
``[[kernel]]`` from the file's literals, each segment's basis exact as the paper's is.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass, field, replace
from fractions import Fraction
from typing import Optional

import numpy as np

from .balls import decimal_fraction, fmpq_of
from .symbolic import NotProvable, exact_basis, exact_expression, verify_combination

__all__ = ["ExactSystem", "ExactDelay", "ExactSegment", "exact_system", "exact_lag",
           "closed_loop_model", "exact_slot", "exact_uncertainty", "stacked_G", "as_fmpq",
           "NotProvable"]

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
    #: the further discrete delays (:class:`ExactDelay`, the model's ``delays`` in order)
    delays: tuple = ()
    #: the kernel segments (:class:`ExactSegment`, the model's ``segments`` in order)
    segments: tuple = ()

    def __getitem__(self, name):
        return self.mats[name]

    @property
    def multi(self) -> bool:
        """The model has further delays or kernel segments (issue 17)."""
        return bool(self.delays or self.segments)

    def rational(self) -> bool:
        """Every entry is a rational (none is an exact irrational such as ``pi/3``)."""
        from .balls import is_exact_irrational
        arrays = [self.M, self.m0] + [np.asarray(X, dtype=object) for X in self.mats.values()]
        arrays += [X for d in self.delays for X in d.mats.values()]
        arrays += [X for sg in self.segments for X in (sg.M, sg.m0, *sg.mats.values())]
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
        out = ExactSystem(mats=mats, M=self.M, m0=self.m0, n=self.n, rho=self.rho,
                          sources={**self.sources, "A1": "A1 + B1 K (exact)",
                                   "C1": "C1 + D1 K (exact)"}, literals=self.literals)
        if not self.multi:
            return out
        # u(t - h) = K x(t - h): an input delay becomes a state delay of the closed loop
        delays = []
        for d in self.delays:
            dm = dict(d.mats)
            dm["A"] = d.mats["A"] + d.mats["B1"].dot(Kx)
            dm["C"] = d.mats["C"] + d.mats["D1"].dot(Kx)
            dm["B1"] = np.zeros((self.n, 0), dtype=object)
            dm["D1"] = np.zeros((d.mats["C"].shape[0], 0), dtype=object)
            delays.append(replace(d, mats=dm, source=d.source + " closed by K (exact)"))
        return replace(out, delays=tuple(delays), segments=self.segments)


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
        expressions), with the source of each; for a system with further delays or
        kernel segments also its :attr:`~ExactSystem.delays` and
        :attr:`~ExactSystem.segments`.
    """
    if isinstance(literals, ExactSystem):
        _check_model(literals, system)
        return literals
    lit = literals or {}
    sysl = lit.get("system", {}) if isinstance(lit.get("system"), dict) else {}
    kern = lit.get("kernel", {}) if isinstance(lit.get("kernel"), dict) else {}
    multi = not getattr(system, "single_delay", True)
    if multi and not getattr(system, "segments", ()) and isinstance(lit.get("kernel"), list) \
            and len(lit["kernel"]) == 1 and isinstance(lit["kernel"][0], dict):
        kern = lit["kernel"][0]  # one [[kernel]] table on [-r, 0]: the paper's term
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
    out = ExactSystem(mats=mats, M=M, m0=m0, n=n, rho=system.rho, sources=sources,
                      literals=literals)
    if not multi:
        return out
    delays = _exact_delays(system, lit.get("delay"), sources)
    segments = _exact_segments(system, lit.get("kernel") if isinstance(lit.get("kernel"), list)
                               else None, sources)
    return replace(out, delays=delays, segments=segments)


# ----------------------------------------------------------------------------- several delays
@dataclass(frozen=True, eq=False)
class ExactDelay:
    """A further discrete delay h = scale r + offset of the exact model.

    Attributes
    ----------
    scale, offset : Fraction
        The delay as an affine function of the analysis delay r, exact.
    mats : dict
        ``A, C, B1, B2, D1`` -> object arrays of Fraction (the model's shapes).
    source : str
        ``delay[k]`` and where its numbers came from.
    """

    scale: Fraction
    offset: Fraction
    mats: dict
    source: str = ""

    def at(self, r):
        """h at the exact delay r."""
        return self.scale * r + self.offset


@dataclass(frozen=True, eq=False)
class ExactSegment:
    """A kernel segment on [a, b] of the exact model.

    Attributes
    ----------
    a, b : (Fraction, Fraction)
        The window edges as (scale, offset) of r.
    M, m0 : object arrays
        The segment's basis m' = M m, m(0) = m0 (absolute tau), exact.
    mats : dict
        ``A3``, ``C3`` -> object arrays (the model's shapes).
    rho : int
    source : str
    """

    a: tuple
    b: tuple
    M: np.ndarray
    m0: np.ndarray
    mats: dict
    rho: int
    source: str = ""

    def window(self, r):
        """(a, b) at the exact delay r."""
        return (self.a[0] * r + self.a[1], self.b[0] * r + self.b[1])


def _exact_number(node, src):
    """(scale, offset) Fractions of an affine expression tree, the decimals as written."""
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) \
            and not isinstance(node.value, bool):
        if isinstance(node.value, int):
            return Fraction(0), Fraction(node.value)
        seg = ast.get_source_segment(src, node)
        return Fraction(0), Fraction((seg or repr(node.value)).replace("_", ""))
    if isinstance(node, ast.Name) and node.id == "r":
        return Fraction(1), Fraction(0)
    if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
        s, o = _exact_number(node.operand, src)
        return (-s, -o) if isinstance(node.op, ast.USub) else (s, o)
    if isinstance(node, ast.BinOp):
        ls, lo = _exact_number(node.left, src)
        rs, ro = _exact_number(node.right, src)
        if isinstance(node.op, ast.Add):
            return ls + rs, lo + ro
        if isinstance(node.op, ast.Sub):
            return ls - rs, lo - ro
        if isinstance(node.op, ast.Mult) and (ls == 0 or rs == 0):
            return ls * ro + rs * lo, lo * ro
        if isinstance(node.op, ast.Div) and rs == 0 and ro != 0:
            return ls / ro, lo / ro
    raise ValueError("not an affine expression of r")


def exact_lag(lag, literal=None) -> tuple:
    """(scale, offset, source) of a :class:`~krasovskii.Lag` as exact rationals.

    The text it was written as (``literal`` from the file, else ``lag.text``) is parsed
    with every decimal the rational it spells (``"0.5*r"`` -> 1/2, ``"r + 0.2"`` ->
    offset 1/5); a number literal is itself.  The result must round to the Lag's floats
    (1e-12 relative), else, or without a text, the decimals of the floats are used.
    """
    def close(x, f):
        return abs(float(x) - f) <= 1e-12 * max(1.0, abs(f))

    if isinstance(literal, (int, Fraction)) and not isinstance(literal, bool):
        got = (Fraction(0), Fraction(literal))
        if close(got[0], lag.scale) and close(got[1], lag.offset):
            return got + ("the file's number",)
    text = literal if isinstance(literal, str) else lag.text
    if isinstance(text, str) and text.strip():
        src = text.strip()
        try:
            got = _exact_number(ast.parse(src, mode="eval").body, src)
        except (SyntaxError, ValueError, ZeroDivisionError):
            got = None
        if got is not None and close(got[0], lag.scale) and close(got[1], lag.offset):
            return got + (f"{src!r} read exactly",)
    return (decimal_fraction(lag.scale), decimal_fraction(lag.offset),
            "decimals of the floats")


def _tables(value) -> list:
    if isinstance(value, dict):
        return [value]
    return [t for t in value if isinstance(t, dict)] if isinstance(value, list) else []


def _exact_delays(system, tables, sources) -> tuple:
    """The model's ``delays`` exact: the file's ``[[delay]]`` tables grouped as the model
    merges them (the same affine delay), their literals summed exactly."""
    from .._model.delays import Lag
    groups = []  # (Lag, [tables])
    for t in _tables(tables):
        try:
            at = Lag.parse(t.get("at"), "at")
        except Exception:  # noqa: BLE001 - a table the model refused cannot be matched
            groups = None
            break
        for lag, ts in groups:
            if lag.same_as(at):
                ts.append(t)
                break
        else:
            groups.append((at, [t]))
    if groups is not None and len(groups) != len(system.delays):
        groups = None
    out = []
    for k, d in enumerate(system.delays):
        group = groups[k][1] if groups is not None and groups[k][0].same_as(d.at) else []
        scale, offset, lsrc = exact_lag(d.at, group[0].get("at") if group else None)
        mats, src = {}, {}
        for name in ("A", "C", "B1", "B2", "D1"):
            F = np.asarray(getattr(d, name))
            mats[name] = _matrix(name, _summed(group, name, F.shape), F, src)
        sources[f"delay[{k}]"] = f"at {lsrc}; " + ", ".join(f"{a}: {b}" for a, b in src.items())
        out.append(ExactDelay(scale, offset, mats, f"delay[{k}]"))
    return tuple(out)


def _summed(group, name, shape):
    """The literals of ``name`` in the tables of a merged delay, summed exactly (None when
    no table has it; a table without it adds zero)."""
    if not group or not any(name in t for t in group):
        return None
    total = None
    for t in group:
        if name not in t:
            continue
        try:
            arr = np.array(t[name], dtype=object)
            if arr.shape != shape or any(isinstance(v, bool) or not isinstance(v, (int, Fraction))
                                         for v in arr.flat):
                return None
        except (TypeError, ValueError):
            return None
        total = arr if total is None else total + arr
    return total.tolist()


def _exact_segments(system, tables, sources) -> tuple:
    """The model's ``segments`` exact: each basis (as the paper's, from the table's
    ``basis`` texts when given) and its A3, C3 (``A3_tau`` verified symbolically)."""
    tables = _tables(tables) if tables is not None else []
    if len(tables) != len(system.segments):
        tables = [{} for _ in system.segments]
    out = []
    n = system.n
    for j, sg in enumerate(system.segments):
        t = tables[j]
        texts = t.get("basis")
        texts = [x for x in texts if isinstance(x, str)] if isinstance(texts, list) else None
        try:
            M, m0, exprs, bsrc = exact_basis(sg.basis, texts)
        except NotProvable as exc:
            raise NotProvable(f"kernel[{j}].{exc}") from None
        mats, src = {}, {"basis": bsrc}
        for name in ("A3", "C3"):
            F = np.asarray(getattr(sg, name))
            kernels = t.get(name + "_tau")
            if kernels is not None and exprs is not None and F.size:
                try:
                    mats[name] = _kernel_coefficients(name, kernels, F, exprs, n)
                except NotProvable as exc:
                    raise NotProvable(f"kernel[{j}].{exc}") from None
                src[name] = f"{name}_tau of the file, coefficients verified symbolically"
            else:
                mats[name] = _matrix(name, t.get(name), F, src)
        wa = t.get("window") if isinstance(t.get("window"), list) and len(t["window"]) == 2 \
            else (None, None)
        a = exact_lag(sg.window[0], wa[0])
        b = exact_lag(sg.window[1], wa[1])
        src["window"] = f"{a[2]}, {b[2]}"
        sources[f"kernel[{j}]"] = ", ".join(f"{x}: {y}" for x, y in src.items())
        out.append(ExactSegment(a[:2], b[:2], M, m0, mats, sg.basis.rho, f"kernel[{j}]"))
    return tuple(out)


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
    delays, segments = getattr(system, "delays", ()), getattr(system, "segments", ())
    if len(exact.delays) != len(delays) or len(exact.segments) != len(segments):
        raise NotProvable("the exact model given has other delays or kernel segments than "
                          "the system")
    for k, (ed, d) in enumerate(zip(exact.delays, delays)):
        if abs(float(ed.scale) - d.at.scale) > 1e-12 * max(1.0, abs(d.at.scale)) or \
                abs(float(ed.offset) - d.at.offset) > 1e-12 * max(1.0, abs(d.at.offset)):
            raise NotProvable(f"delay[{k}].at: the exact model given is not this system's")
        _check_pairs([(f"delay[{k}].{nm}", ed.mats[nm], np.asarray(getattr(d, nm)))
                      for nm in ("A", "C", "B1", "B2", "D1")])
    for j, (es, sg) in enumerate(zip(exact.segments, segments)):
        _check_pairs([(f"kernel[{j}].{nm}", es.mats[nm], np.asarray(getattr(sg, nm)))
                      for nm in ("A3", "C3")])


def _check_pairs(pairs):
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
