"""The problem object and the option objects every task takes (issue 16).

What the user *has* travels as one :class:`Problem` (the system, its supply rate, its
uncertainty, the exact model for proofs, a default delay: what a system file holds);
what the user *chooses* travels as option objects: :class:`SolverOptions` (which SDP
solver, its settings, the engine, the margin tolerance), :class:`DegreePolicy` (a fixed
Legendre degree, or ``"auto"`` with its cap and time budget) and :class:`ProofOptions`
(prove or not, and on which exact model) and, for a design, :class:`TuningOptions` (the
tuning factors of (23), the search and the Lemma 6 multipliers).  Progress is a plain bool.

Each object is a frozen dataclass that validates its fields once, at construction, with
a one-line library error naming the field (the style of diffrax's ``SaveAt`` and
``PIDController``).  A task accepts the plain forms too (``solver="SCS"``,
``degree=2``, ``degree="auto"``, ``prove=True``) and turns them into the object once, at
its public entry, with :meth:`SolverOptions.parse`, :meth:`DegreePolicy.parse` and
:meth:`ProofOptions.parse`; below the entry the objects are passed, not re-threaded as
loose keywords.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Union

from .._errors import ValidationError
from .._lmi.solve import DEFAULT_SOLVER, MARGIN_REL_TOL, check_solver

__all__ = ["SolverOptions", "DegreePolicy", "ProofOptions", "TuningOptions", "Problem",
           "DEFAULT_MARGIN_TOL", "ENGINES"]

#: the relative margin tolerance of the stability LMIs (t* > 1e-9 x the data scale)
DEFAULT_MARGIN_TOL = MARGIN_REL_TOL
#: the ways a program reaches its solver (see :class:`~krasovskii._lmi.solve.Solver`)
ENGINES = ("auto", "direct", "cvxpy")


#: how the stability LMIs are split (see :class:`SolverOptions`)
STRUCTURES = ("auto", "full")


@dataclass(frozen=True)
class SolverOptions:
    """Which SDP solver answers the LMIs, and how.

    Parameters
    ----------
    name : str
        An installed solver with the PSD cone, case-insensitive (default
        :data:`~krasovskii._lmi.solve.DEFAULT_SOLVER`, Clarabel), checked here
        (:func:`~krasovskii._lmi.solve.check_solver`).
    settings : dict, optional
        Solver settings forwarded to the solver once (``{"max_iter": 500}``); string keys.
    engine : {"auto", "direct", "cvxpy"}
        The direct Clarabel engine or cvxpy (``"auto"``: direct when it can).
    margin_tol : float
        The relative margin tolerance of the stability LMIs (see
        :class:`~krasovskii._tasks.stability.StabilityTest`); > 0.
    structure : {"auto", "full"}
        ``"auto"`` (default): when a real change of state coordinates makes the data of a
        single-delay system block diagonal (decoupled parts, identical agents on a
        graph), the stability LMIs are solved as one small program per block and the
        assembled certificate re-checked on the whole system: the same feasible set,
        exactly (:mod:`krasovskii._lmi.structure`).  ``"full"``: always one program.
        Other programs (dissipativity, synthesis) are always solved whole.

    Examples
    --------
    >>> kr.SolverOptions("scs").name
    'SCS'
    >>> kr.SolverOptions.parse(None) == kr.SolverOptions()
    True
    """

    name: str = DEFAULT_SOLVER
    settings: Optional[dict] = field(default=None, compare=True)
    engine: str = "auto"
    margin_tol: float = DEFAULT_MARGIN_TOL
    structure: str = "auto"

    def __post_init__(self):
        # installed and with the PSD cone: one-line errors naming the field "solver"
        object.__setattr__(self, "name", check_solver(self.name))
        if self.settings is not None:
            if not isinstance(self.settings, dict) or not all(
                    isinstance(k, str) for k in self.settings):
                raise ValidationError(f"solver settings: expected a dict with string keys, "
                                      f"got {type(self.settings).__name__}")
            object.__setattr__(self, "settings", dict(self.settings))
        if self.engine not in ENGINES:
            raise ValidationError(f"engine: expected 'auto', 'direct' or 'cvxpy', "
                                  f"got {self.engine!r}")
        tol = self.margin_tol
        if (isinstance(tol, bool) or not isinstance(tol, (int, float))
                or not math.isfinite(tol) or tol <= 0):
            raise ValidationError(f"margin_tol: expected a finite number > 0, got {tol!r}")
        object.__setattr__(self, "margin_tol", float(tol))
        if self.structure not in STRUCTURES:
            raise ValidationError(f"structure: expected 'auto' or 'full', "
                                  f"got {self.structure!r}")

    def __hash__(self):  # settings is a dict: hashed by its items
        items = None if self.settings is None else tuple(sorted(
            (k, repr(v)) for k, v in self.settings.items()))
        return hash((self.name, items, self.engine, self.margin_tol, self.structure))

    @property
    def keywords(self) -> dict:
        """``solver=, engine=, options=`` as the solver layer's :class:`Solver` reads them."""
        return {"solver": self.name, "engine": self.engine, "options": self.settings}

    @classmethod
    def parse(cls, value: Union["SolverOptions", str, None]) -> "SolverOptions":
        """A :class:`SolverOptions` from itself, a solver name, or None (the default).

        Parameters
        ----------
        value : SolverOptions, str or None

        Returns
        -------
        SolverOptions
        """
        if isinstance(value, cls):
            return value
        if value is None:
            return cls()
        return cls(name=value)  # a name (anything else: check_solver's one-line error)


@dataclass(frozen=True)
class DegreePolicy:
    """The Legendre degree of the functional: fixed, or searched.

    Parameters
    ----------
    degree : int or "auto"
        A fixed degree d >= 0 (0 is the paper's functional (20)), or ``"auto"``: d = 0,
        1, 2, ... until the certificate holds (or, for a gamma, stops improving), up to
        ``max_degree`` or until ``time_budget`` seconds are spent.
    max_degree : int
        The cap of ``"auto"`` (default :data:`~krasovskii._lmi.augmented.MAX_AUTO_DEGREE`);
        ignored for a fixed degree.
    time_budget : float, optional
        Seconds; ``"auto"`` starts no new degree once they are spent.

    Examples
    --------
    >>> kr.DegreePolicy.parse(2).degree, kr.DegreePolicy.parse("auto").auto
    (2, True)
    """

    degree: Union[int, str] = 0
    max_degree: Optional[int] = None
    time_budget: Optional[float] = None

    def __post_init__(self):
        from .._lmi.augmented import MAX_AUTO_DEGREE, as_degree
        object.__setattr__(self, "degree", as_degree(self.degree))
        cap = MAX_AUTO_DEGREE if self.max_degree is None else self.max_degree
        object.__setattr__(self, "max_degree", as_degree(cap, "max_degree", allow_auto=False))
        tb = self.time_budget
        if tb is not None:
            if (isinstance(tb, bool) or not isinstance(tb, (int, float))
                    or not math.isfinite(tb) or tb <= 0):
                raise ValidationError(f"time_budget: expected a finite number of seconds "
                                      f"> 0, got {tb!r}")
            object.__setattr__(self, "time_budget", float(tb))

    @property
    def auto(self) -> bool:
        """True for ``"auto"``."""
        return self.degree == "auto"

    def fixed(self, degree: int) -> "DegreePolicy":
        """This policy at the fixed ``degree`` (the cap and budget kept)."""
        return DegreePolicy(degree, self.max_degree, self.time_budget)

    @classmethod
    def parse(cls, value) -> "DegreePolicy":
        """A :class:`DegreePolicy` from itself, an int, ``"auto"`` or None (degree 0).

        Parameters
        ----------
        value : DegreePolicy, int, "auto" or None

        Returns
        -------
        DegreePolicy
        """
        if isinstance(value, cls):
            return value
        return cls(0 if value is None else value)


@dataclass(frozen=True, eq=False)
class ProofOptions:
    """Whether to prove the verdict in ball arithmetic, and on which exact model.

    Parameters
    ----------
    prove : bool
        Also give a proved verdict (:mod:`krasovskii._proofs`).
    literals : dict or ExactSystem, optional
        The exact model: a system file's ``SystemFile.literals`` or an
        :class:`~krasovskii._proofs.exact.ExactSystem` (default: every float read as the
        decimal it spells).  A :class:`Problem`'s literals are used when this is None.

    Examples
    --------
    >>> kr.ProofOptions.parse(True).prove
    True
    """

    prove: bool = False
    literals: Any = None

    def __post_init__(self):
        if not isinstance(self.prove, bool):
            raise ValidationError(f"prove: expected True or False, got {self.prove!r}")
        lit = self.literals
        if lit is not None and not isinstance(lit, dict) and not hasattr(lit, "mats"):
            raise ValidationError(f"literals: expected a dict of exact literals or an "
                                  f"ExactSystem, got {type(lit).__name__}")

    @classmethod
    def parse(cls, value, literals=None) -> "ProofOptions":
        """A :class:`ProofOptions` from itself or a bool; ``literals`` fill in a missing
        exact model (a :class:`Problem`'s).

        Parameters
        ----------
        value : ProofOptions or bool
        literals : dict or ExactSystem, optional

        Returns
        -------
        ProofOptions
        """
        if isinstance(value, cls):
            if value.literals is None and literals is not None:
                return cls(value.prove, literals)
            return value
        return cls(value, literals)


def _int_at_least(value, low: int, field_name: str) -> int:
    ok = isinstance(value, int) and not isinstance(value, bool)
    if not ok or value < low:
        raise ValidationError(f"{field_name}: expected an integer >= {low}, got {value!r}")
    return int(value)


@dataclass(frozen=True, eq=False)
class TuningOptions:
    """How a state-feedback design is tuned (:func:`~krasovskii._tasks.synthesis.synthesize`).

    Parameters
    ----------
    search : bool
        Search the tuning factors (Nelder-Mead within ``budget`` SDP solves), then
        alternate analysis and redesign for ``rounds`` rounds.  ``tune=True`` of
        :func:`synthesize` is ``TuningOptions()``, ``tune=False`` is
        ``TuningOptions(search=False)``.
    eta1, eta2 : float, optional
        The tuning factors of (23) (defaults 1 and 0, the paper's): the start of the
        search, or the factors of the one design without it.
    eps : sequence of float, optional
        One per basis function of the system (default zeros); its length is checked
        against the system by the task.
    budget : int
        SDP solves of the scalar search (>= 1; default 40).
    rounds : int, optional
        Alternation rounds (>= 0; default 3 at degree 0, 6 above it).
    multipliers : {"block", "single"}
        Lemma 6 with one multiplier per uncertainty block (default) or the paper's one,
        in Theorem 2's design and the robust re-analyses.

    Examples
    --------
    >>> kr.TuningOptions.parse(True).search, kr.TuningOptions(eta1=2.0).eta1
    (True, 2.0)
    """

    search: bool = True
    eta1: Optional[float] = None
    eta2: Optional[float] = None
    eps: Optional[tuple] = None
    budget: int = 40
    rounds: Optional[int] = None
    multipliers: str = "block"

    def __post_init__(self):
        from .._validate import as_real
        if not isinstance(self.search, bool):
            raise ValidationError(f"tune: expected True, False or TuningOptions, got "
                                  f"{self.search!r}")
        object.__setattr__(self, "eta1", 1.0 if self.eta1 is None else as_real(self.eta1,
                                                                               "eta1"))
        object.__setattr__(self, "eta2", 0.0 if self.eta2 is None else as_real(self.eta2,
                                                                               "eta2"))
        if self.eps is not None:
            try:
                eps = tuple(self.eps)
            except TypeError:
                raise ValidationError(f"eps: expected a sequence of numbers, got "
                                      f"{self.eps!r}") from None
            object.__setattr__(self, "eps", tuple(as_real(e, "eps") for e in eps))
        _int_at_least(self.budget, 1, "tune_budget")
        if self.rounds is not None:
            _int_at_least(self.rounds, 0, "rounds")
        if self.multipliers not in ("block", "single"):
            raise ValidationError(f"multipliers: expected 'block' or 'single', got "
                                  f"{self.multipliers!r}")

    @classmethod
    def parse(cls, value) -> "TuningOptions":
        """A :class:`TuningOptions` from itself or a bool (``tune=True``: the search).

        Parameters
        ----------
        value : TuningOptions or bool

        Returns
        -------
        TuningOptions
        """
        return value if isinstance(value, cls) else cls(search=value)


@dataclass(frozen=True, eq=False)
class Problem:
    """What the user has: the model and its specifications, as one object.

    A system file holds one (``kr.read_system_file(path).problem``); every task accepts
    it in place of the bare system and reads from it what it needs: the supply rate
    (dissipativity, synthesis), the uncertainty (robust tasks), the exact literals (the
    proofs), the default delay (when ``r`` is not given).

    Parameters
    ----------
    system : DelaySystem
        The model.
    supply : SupplyRate, optional
    uncertainty : Uncertainty, optional
    literals : dict or ExactSystem, optional
        The exact model for proofs.
    delay : float, optional
        A default delay.
    measurement : Measurement, optional
        The measured output y of an estimator (:func:`~krasovskii._tasks.estimator.
        design_estimator`), a system file's ``[measurement]``.

    Examples
    --------
    >>> p = kr.read_system_file(kr.example_path("example_4_1")).problem
    >>> type(p.system).__name__, p.literals is not None
    ('DelaySystem', True)
    """

    system: Any
    supply: Any = None
    uncertainty: Any = None
    literals: Any = None
    delay: Optional[float] = None
    measurement: Any = None

    def __post_init__(self):
        from .._model.system import DelaySystem
        if not isinstance(self.system, DelaySystem):
            raise ValidationError(f"system: expected a DelaySystem, got "
                                  f"{type(self.system).__name__}")
        if self.delay is not None:
            from .checks import check_delay
            object.__setattr__(self, "delay", check_delay(self.delay, "delay"))
        if self.measurement is not None:
            from .._model.measurement import Measurement
            if not isinstance(self.measurement, Measurement):
                raise ValidationError(f"measurement: expected a Measurement, got "
                                      f"{type(self.measurement).__name__}")
            object.__setattr__(self, "measurement", self.measurement.for_system(self.system))


def unpack(system, r=None, *, supply=None, uncertainty=None):
    """``(system, r, supply, uncertainty, literals)`` from a :class:`Problem` or a bare
    system; explicit arguments win over the problem's, and ``r`` (the problem's delay
    when None) is validated here, once.  A public entry calls this first."""
    from .checks import check_delay
    literals = None
    if isinstance(system, Problem):
        p = system
        system, literals = p.system, p.literals
        supply = p.supply if supply is None else supply
        uncertainty = p.uncertainty if uncertainty is None else uncertainty
        if r is None:
            r = p.delay
    if r is None:
        raise ValidationError("r: expected a delay r > 0 (the problem has no default delay)")
    return system, check_delay(r), supply, uncertainty, literals
