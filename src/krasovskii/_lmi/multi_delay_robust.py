"""Robust LMIs of a functional with one block per segment of the history: the robust
analysis of Remark 9 (67) and Theorem 2 (62) under the uncertainty (54)-(56), through
Lemma 6 (59), for systems with several delays and kernel segments (issue 17).
Derivation: docs/pages/several-delays.md, section "Robust analysis and Theorem 2 per
segment".

The uncertainty perturbs the matrices it perturbs on one delay (``on`` in A1, B1, A2, A3,
B2, C1, D1, C2, C3, D2: the paper's x(t), u(t), x(t - r), kernel on [-r, 0], w(t)); the
further :class:`~krasovskii.DelayTerm` matrices and the segment kernels are nominal.  Each
block's H acts on the slots of the segment functional

    chi = [(x'), x_0, x_1, ..., x_S, I_1, ..., I_S, w, w_c ..., z~],

    A1, C1   H (X)           on x_0 = x(t)
    B1, D1   H K  (H V)      on x_0
    A2, C2   H (X)           on the cut x(t - r)
    A3, C3   H_i ((I (x) X)) on every I_i of a segment of [-r, 0]:
             H_i = H (diag(d_i) T_i^{-1} (x) I_n), padded with zeros on the functions the
             degree adds (the kernel m seen from the segment's top, m = diag(d_i) T_i^{-1} f_i)
    B2, D2   H               on w(t)

(X, V in the synthesis form), and its G enters through the columns of x' in V' (P on x_0,
Q^T on the integrals, or I~^T after the congruence) and through the supply rate's output
column, exactly as on one delay.  Lemma 6 is :func:`~krasovskii._lmi.robust.lemma6` itself.

The slots must exist: :func:`robust_model` adds a zero delay at r when A2/C2 carry
uncertainty and -r is not a cut, and a zero kernel on [-r, 0] when A3/C3 carry uncertainty
and the system has no term there (a zero term changes no system, only the cuts).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from .._errors import ValidationError
from .._model.delays import DelayTerm, KernelSegment
from .blocks import bmat
from .multi_delay import (derivative_block, multi_dissipativity_program, multi_slack_program,
                          multi_synthesis_program, theta_block)
from .program import Block
from .robust import (lemma6, multiplier_positivity, multiplier_values, multiplier_vars,
                     uncertainty_data)
from .segments import CUT_TOL, cut_points, shifted_basis

__all__ = ["robust_model", "r_cut_index", "paper_kernel_index", "analysis_rows",
           "synthesis_rows", "multi_robust_analysis_program", "multi_theorem2_program",
           "multi_robust_slack_program", "EQ_ROBUST_ANALYSIS", "EQ_THEOREM2", "EQ_ROBUST_SLACK"]

EQ_ROBUST_ANALYSIS = "(33), (49), (67), (59) per segment (several delays)"
EQ_THEOREM2 = "Theorem 2 (21), (62) per segment (several delays)"
EQ_ROBUST_SLACK = "(40), (49), (59) per segment (several delays)"

#: the source name of the zero kernel on [-r, 0] added by :func:`robust_model`
_ADDED_KERNEL = "uncertainty on A3/C3"


# ----------------------------------------------------------------------------- the model
def _same(a, b) -> bool:
    return abs(a - b) <= CUT_TOL * max(1.0, abs(a), abs(b))


def r_cut_index(cuts, r: float) -> int:
    """The 1-based index of the cut -r among ``cuts`` (0 if -r is not a cut)."""
    return next((i for i, c in enumerate(cuts, start=1) if _same(c, -float(r))), 0)


def robust_model(system, uncertainty, r: float):
    """``system`` with the zero terms the uncertainty's slots need at ``r``.

    A block on A2 or C2 acts on x(t - r): when -r is not a cut of the history (A2 = C2 = 0
    and no other delay or window edge at r) a zero delay at r is added.  A block on A3 or C3
    acts on the paper's kernel on [-r, 0]: when A3 = C3 = 0 (no such term) a zero kernel of
    the paper's basis on [-r, 0] is added; if another kernel's window overlaps [-r, 0] that
    is refused (:class:`~krasovskii.ValidationError` naming the block).  The result is the
    same system (only the cuts of its history change).
    """
    r = float(r)
    ons = {b.on for b in uncertainty.blocks}
    out = system
    if ons & {"A2", "C2"}:
        try:
            cuts = cut_points(system, r)[0]
        except ValidationError:  # no delayed term at all (or a bad one: reported later)
            cuts = ()
        if not r_cut_index(cuts, r):
            out = replace(out, delays=tuple(out.delays) + (
                DelayTerm(at="r", A=np.zeros((system.n, system.n))),))
    if ons & {"A3", "C3"} and not (np.any(system.A3) or np.any(system.C3)):
        seg = KernelSegment(window=("-r", "0"), basis=system.basis,
                            A3=np.zeros((system.n, system.n * system.rho)),
                            C3=np.zeros((system.m, system.n * system.rho)))
        out = replace(out, segments=tuple(out.segments) + (seg,))
        try:
            out.distributed_terms(r)
        except ValidationError:
            on = sorted(ons & {"A3", "C3"})[0]
            raise ValidationError(
                f"uncertainty on {on}: it perturbs the kernel A3/C3 on [-r, 0], whose window "
                f"overlaps a [[kernel]] window at r = {r:g} (the system has A3 = C3 = 0); "
                "not supported") from None
    return out


def paper_kernel_index(system, r: float, base=None):
    """The index in ``system.distributed_terms(r)`` of the paper's kernel on [-r, 0] (the
    term "A3/C3", or the zero kernel :func:`robust_model` added, the last segment of
    ``system`` when ``base`` (the model before it) has none); None if there is none."""
    terms = system.distributed_terms(float(r))
    for j, t in enumerate(terms):
        if t.source == "A3/C3":
            return j
    if base is not None and len(system.segments) > len(base.segments):
        name = f"kernel[{len(system.segments) - 1}]"
        for j, t in enumerate(terms):
            if t.source == name:
                return j
    return None


# ----------------------------------------------------------------------------- H rows
def _pieces(block, sd, model, r, kernel_j, n):
    """(HX over [x_0..x_S, I_1..I_S], HV on u(t), Hw on w(t)) of one block: the columns
    of its H in the synthesis form (HX multiplies X chunk by chunk, HV multiplies V)."""
    S, rhos = sd.S, sd.rhos
    nX = n * (S + 1) + n * sum(rhos)
    H = np.asarray(block.H, float)
    p_i = H.shape[0]
    HX = np.zeros((p_i, nX))
    HV = np.zeros((p_i, model.p))
    Hw = np.zeros((p_i, model.q))
    on = block.on
    if on in ("A1", "C1"):
        HX[:, :n] = H
    elif on in ("B1", "D1"):
        HV[:, :] = H
    elif on in ("A2", "C2"):
        c = r_cut_index(sd.cuts, r)
        if not c:  # pragma: no cover - robust_model adds the cut
            raise ValidationError(f"uncertainty on {on}: x(t - r) is not a cut at r = {r:g}")
        HX[:, n * c:n * (c + 1)] = H
    elif on in ("A3", "C3"):
        if kernel_j is None:  # pragma: no cover - robust_model adds the kernel
            raise ValidationError(f"uncertainty on {on}: no kernel on [-r, 0] at r = {r:g}")
        terms = model.distributed_terms(r)
        t = terms[kernel_j]
        off = n * (S + 1)
        covered = False
        for seg, rho in zip(sd.segments, rhos):
            if seg.kernel == kernel_j:
                covered = True
                dsc = shifted_basis(t.basis, seg.top, seg.bottom)[1]
                Dk = np.kron(np.diag(dsc), np.eye(n))
                Tk = np.kron(np.linalg.inv(seg.T), np.eye(n))
                Hs = H @ Dk @ Tk
                HX[:, off:off + Hs.shape[1]] = Hs  # zeros on the functions the degree adds
            off += n * rho
        if not covered:  # pragma: no cover
            raise ValidationError(f"uncertainty on {on}: no segment of [-r, 0] at r = {r:g}")
    else:  # B2, D2
        Hw[:, :] = H
    return HX, HV, Hw


def _blocks_and_kernel(uncertainty, sd, model, base, r):
    kernel_j = paper_kernel_index(model, r, base) if any(
        b.on in ("A3", "C3") for b in uncertainty.blocks) else None
    return uncertainty.ordered(), kernel_j


def synthesis_rows(uncertainty, sd, model, r, *, base=None) -> dict:
    """Per-solve data of :func:`multi_theorem2_program` and
    :func:`multi_robust_slack_program`: ``uncS_{b}`` = [HX, HV, Hw] for the b-th block of
    ``uncertainty.ordered()`` (the order of (63)-(64)).  ``model`` is the system the
    segment data ``sd`` were computed from (:func:`robust_model` of ``base``)."""
    n = model.n
    blocks, kj = _blocks_and_kernel(uncertainty, sd, model, base, r)
    out = {}
    for b, blk in enumerate(blocks):
        out[f"uncS_{b}"] = np.hstack(_pieces(blk, sd, model, float(r), kj, n))
    return out


def analysis_rows(uncertainty, sd, model, r, K, *, base=None) -> dict:
    """Per-solve data of :func:`multi_robust_analysis_program`: ``uncA_{b}``, the b-th
    block's H over the analysis slots [x_0..x_S, I, w] (the B1/D1 blocks as H K on x(t)).
    ``model`` is the open loop the segment data's closed loop was made from."""
    n = model.n
    K = np.asarray(K, float)
    blocks, kj = _blocks_and_kernel(uncertainty, sd, model, base, r)
    out = {}
    for b, blk in enumerate(blocks):
        HX, HV, Hw = _pieces(blk, sd, model, float(r), kj, n)
        HX = HX.copy()
        if np.any(HV):
            HX[:, :n] = HX[:, :n] + HV @ K
        out[f"uncA_{b}"] = np.hstack([HX, Hw])
    return out


# ----------------------------------------------------------------------------- G and H
def _extras(d):
    k = d["k"]
    return [d["q"]] + [d["q"]] * len(d["wcuts"]) + ([k] if k else [])


def _nX(d):
    return d["n"] * (d["S"] + 1) + d["n"] * sum(d["rhos"])


def _gout(d, lead):
    """[0; J2^T; 0 ...; Lz] over the slots: the supply rate's column of the output."""
    m, q, k = d["m"], d["q"], d["k"]
    parts = [np.zeros((lead + _nX(d), m)), d["J2"].T] + [np.zeros((q, m)) for _ in d["wcuts"]]
    if k:
        parts.append(d["Lz"])
    return np.vstack(parts)


def _H_analysis(d, xp):
    """H of (68) per segment (constant: K is data)."""
    rows = []
    ex = _extras(d)[1:]  # after w: the delayed w's and z~
    for b in range(len(d["unc_sizes"])):
        Hb = d[f"uncA_{b}"]
        rows.append([Hb] + [np.zeros((Hb.shape[0], e)) for e in ex])
    return bmat(rows, xp)


def _H_synthesis(v, d, xp):
    """H of (65) per segment on [x', x_0..x_S, I, w, w_c..., z~]: H X on the state chunks,
    H (I (x) X) on the integrals (chunk by chunk), H V on x(t), H on w."""
    n, p, q = d["n"], d["p"], d["q"]
    X = v["X"] if "X" in v else d["X"]
    V = v["V"] if "V" in v else d["V"]
    nX = _nX(d)
    Z = np.zeros
    ex = _extras(d)[1:]
    rows = []
    for b in range(len(d["unc_sizes"])):
        Hb = d[f"uncS_{b}"]
        p_i = Hb.shape[0]
        HX, HV, Hw = Hb[:, :nX], Hb[:, nX:nX + p], Hb[:, nX + p:nX + p + q]
        row = [Z((p_i, n))]
        for c in range(nX // n):
            Hc = HX[:, c * n:(c + 1) * n]
            piece = Hc @ X if np.any(Hc) else None
            if c == 0 and np.any(HV):
                piece = HV @ V if piece is None else piece + HV @ V
            row.append(Z((p_i, n)) if piece is None else piece)
        row.append(Hw)
        row += [Z((p_i, e)) for e in ex]
        rows.append(row)
    return bmat(rows, xp)


def _G_analysis(v, d, xp):
    """G of (68) per segment: [P; 0 ...; Q^T; 0 ...] G_state + [0; J2^T; 0; Lz] G_out."""
    n, S = d["n"], d["S"]
    Z = np.zeros
    rows = [[v["P"]]] + [[Z((n, n))] for _ in range(S)] + [[xp.transpose(v["Q"])]]
    rows += [[Z((e, n))] for e in _extras(d)]
    return bmat(rows, xp) @ d["unc_Gs"] + _gout(d, 0) @ d["unc_Go"]


def _G_synthesis(v, d, xp):
    """G of (63) per segment: I~^T G_state + [0; J2^T; 0; Lz] G_out, I~ the tuning factors
    (data ``Itil``) or the free slack (variable ``Wt``), zero on the supply slots."""
    n = d["n"]
    base = xp.transpose(v["Wt"]) if "Wt" in v else d["Itil"]
    itil = bmat([[base] + [np.zeros((n, e)) for e in _extras(d)]], xp)
    return xp.transpose(itil) @ d["unc_Gs"] + _gout(d, n) @ d["unc_Go"]


# the robust blocks (module-level functions, so that the programs can be pickled)
def robust_psi_block(v, d, xp):
    """(67) per segment with Lemma 6 (59): Psi of (33) per segment of the closed loop."""
    return lemma6(derivative_block(v, d, xp), _G_analysis(v, d, xp), _H_analysis(d, xp), d,
                  xp, mult=multiplier_values(v, d), congruent=False)


def robust_theta_block(v, d, xp):
    """(62) per segment in lambda_i = 1/kappa_i: Lemma 6 on Theta of (22) per segment."""
    return lemma6(theta_block(v, d, xp), _G_synthesis(v, d, xp), _H_synthesis(v, d, xp), d,
                  xp, mult=multiplier_values(v, d), congruent=True)


def robust_slack_block(v, d, xp):
    """(40) per segment with Lemma 6 (59), X = I and V = K data, the slack W free."""
    return lemma6(theta_block(v, d, xp), _G_synthesis(v, d, xp), _H_synthesis(v, d, xp), d,
                  xp, mult=multiplier_values(v, d), congruent=False)


# ----------------------------------------------------------------------------- programs
def _robust(base, uncertainty, system, replaced: str, builder, equation: str, name: str,
            mult_name: str, multipliers: str, equations: str):
    """``base`` with its block ``replaced`` swapped for the robust ``builder`` and the
    multipliers of Lemma 6 added (variables, positivity, data)."""
    mults = multiplier_vars(mult_name, uncertainty, multipliers)
    blocks = tuple(Block(f"robust {b.name}", builder, b.sign, b.strict, equation)
                   if b.name == replaced else b for b in base.blocks)
    if not any(b.builder is builder for b in blocks):  # pragma: no cover
        raise AssertionError(f"{base.name}: no block {replaced!r}")
    blocks += multiplier_positivity(mults, "(59)")
    data = {**base.constant_data, **uncertainty_data(uncertainty, system),
            "unc_mult": tuple(x.name for x in mults)}
    return replace(base, name=name, variables=base.variables + mults, blocks=blocks,
                   constant_data=data, equations=equations)


def multi_robust_analysis_program(closed_loop, supply, uncertainty, sig, *, margin_bound=None,
                                  multipliers: str = "block"):
    """Robust dissipativity of a closed loop (with several delays) for every admissible
    Delta: (33) per segment with Lemma 6 (59), the slots of (67)-(68), S_i, U_i, W_c > 0.
    The per-solve data: :meth:`SegmentData.as_dict` of the closed loop and
    :func:`analysis_rows` (K enters the B1/D1 rows there)."""
    base = multi_dissipativity_program(closed_loop, supply, sig, margin_bound=margin_bound)
    return _robust(base, uncertainty, closed_loop, "dissipation", robust_psi_block,
                   "(67), (59)", "robust analysis (several delays)", "kappa", multipliers,
                   EQ_ROBUST_ANALYSIS)


def multi_theorem2_program(system, supply, uncertainty, sig, *, margin_bound=None,
                           multipliers: str = "block"):
    """Theorem 2 per segment: (21) and (62) with one block per segment of the history, an
    exact LMI in lambda_i = 1/kappa_i (PAPER-NOTES item 3); K = V X^{-1}.  The tuning
    factors are the data ``Itil`` as in :func:`~.multi_delay.multi_synthesis_program`; the
    H rows the data of :func:`synthesis_rows`."""
    base = multi_synthesis_program(system, supply, sig, margin_bound=margin_bound)
    return _robust(base, uncertainty, system, "theta", robust_theta_block, "(62)",
                   "theorem2 (several delays)", "lam", multipliers, EQ_THEOREM2)


def multi_robust_slack_program(system, supply, uncertainty, sig, *, margin_bound=None,
                               multipliers: str = "block"):
    """(40) per segment with Lemma 6 (59) for a fixed gain (data X = I, V = K, and
    :func:`synthesis_rows`): its slack W gives matrix tuning factors for Theorem 2."""
    base = multi_slack_program(system, supply, sig, margin_bound=margin_bound)
    return _robust(base, uncertainty, system, "slack theta", robust_slack_block,
                   "(40), (59)", "robust slack analysis (several delays)", "kappa",
                   multipliers, EQ_ROBUST_SLACK)

