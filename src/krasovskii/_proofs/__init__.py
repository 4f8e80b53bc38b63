"""Verdicts that are proofs: ball arithmetic (python-flint arb/acb) on the exact model.

The float answers stay the fast default; ``prove=True`` (``--prove``) re-checks them:

* **proved stable / gamma proved**: the solver's certificate, read as exact rationals,
  put through the program's own block builders with the
  :data:`~krasovskii._lmi.blocks.ARB` back end on the exact data (the file's literals, the
  basis M and m(0) verified symbolically, m(-r), the Gram matrix and its inverse in arb,
  the solver's basis change as the rational matrix it is), every block proved definite by
  an LDL^T whose pivots have positive lower bounds (:mod:`.certificate`);
* **over an interval of delays**: the same with r a Taylor model over [a, b], pieces laid
  adaptively (:mod:`.interval`);
* **proved unstable**: a characteristic root validated on the exact characteristic
  equation with a positive real part (:mod:`krasovskii._judges.spectrum.validate`);
* otherwise **undecided**, with the reasons (:mod:`.verdict`).

Several delays and kernel segments (issue 17) are proved the same way, with one block per
segment of the history: the exact delays and window edges (affine in r), the exact cut
points checked against the float structure, each segment's data in arb
(:mod:`.segments`), and over intervals of delays where the history keeps its structure
(:mod:`.segment_interval`).

Modules, lowest first: ``balls`` (conversions, LDL^T, Taylor models), ``symbolic`` (exact
basis data), ``exact`` (the exact model), ``window`` (per-delay data in arb),
``certificate`` (the ball re-check), ``segments`` (the data of several delays), ``verdict``,
``segment_interval``, ``interval``.
"""

from __future__ import annotations

from .balls import DEFAULT_PRECISION
from .certificate import Proof, ProofContext, prove_program
from .exact import ExactSystem, NotProvable, closed_loop_model, exact_system
from .interval import IntervalProof, prove_interval, prove_windows
from .verdict import (PROVED_STABLE, PROVED_UNSTABLE, UNDECIDED, GainProof, StabilityProof,
                      characteristic_data, prove_dissipativity_solution, prove_instability,
                      prove_stability)

__all__ = ["DEFAULT_PRECISION", "Proof", "ProofContext", "prove_program", "ExactSystem",
           "NotProvable", "exact_system", "closed_loop_model", "IntervalProof", "prove_interval", "prove_windows",
           "PROVED_STABLE", "PROVED_UNSTABLE", "UNDECIDED", "GainProof", "StabilityProof",
           "prove_dissipativity_solution", "prove_stability", "prove_instability",
           "characteristic_data"]
