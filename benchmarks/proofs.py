"""Costs of the proofs of issue 11 (run by hand).

    PYTHONPATH=src python benchmarks/proofs.py [--repeat 5]

Prints one table:

* the float solve of (49)+(52) for Example 4.1 at r = 0.13 (``StabilityTest``, compiled,
  best of ``--repeat``) against the ball re-check of its certificate (``prove_program``:
  exact data, ARB blocks, LDL^T) and the whole ``prove_stability`` (the exact model, its
  symbolic basis check cached after the first call) -- the issue's bound is 50x;
* the proved instability at r = 0.3 (spectrum + Krawczyk on the exact Delta);
* root validation alone for the six roots of Example 4.1 at 0.3 and of Example 4.2.1;
* the gamma proofs of Examples 4.2.1 and 4.2.2 (``prove_design``: the analysis solve and
  its ball re-check);
* the five-window proof of Example 4.1 over [0.01, 2.6] (``certify --prove``: the
  spectral windows, each proved by :func:`krasovskii._proofs.prove_windows`) -- the
  issue's bound is 60 s -- with the proved fraction of each exact window, and the same
  for ``sweep --prove``.
"""

from __future__ import annotations

import argparse
import time

from krasovskii import (LMIJudge, StabilityTest, certify_windows, example_path, paper,
                        Problem, prove_design, read_system_file, spectrum, stability_intervals,
                        synthesize, validate_roots)
from krasovskii._lmi.data import window_data
from krasovskii._proofs import (ProofContext, characteristic_data, exact_system, prove_program,
                               prove_stability)


def best(fn, repeat):
    out, t_best = None, float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        t_best = min(t_best, time.perf_counter() - t)
    return t_best, out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    rows = []
    ex41 = read_system_file(example_path("example_4_1"))
    s = ex41.system
    test = StabilityTest(s)
    test(0.13)
    t_float, res = best(lambda: test(0.13), args.repeat)
    wd = window_data(s, 0.13)
    t_exact_first = time.perf_counter()
    ctx = ProofContext(exact_system(s, ex41.literals))
    t_exact_first = time.perf_counter() - t_exact_first
    t_ball, pr = best(lambda: prove_program(test.program, res.variables, wd.as_dict(), ctx,
                                            0.13, wd.T), args.repeat)
    t_verdict, sp = best(lambda: prove_stability(s, 0.13, res, literals=ex41.literals),
                         args.repeat)
    rows += [("4.1 r=0.13 float solve (49)+(52)", t_float, f"t* = {res.margin:.4g}"),
             ("4.1 r=0.13 exact model (first call, sympy check)", t_exact_first, ""),
             ("4.1 r=0.13 ball re-check of the certificate", t_ball,
              f"min pivot >= {pr.min_pivot_lower_bound:.4g}, x{t_ball / t_float:.1f} float"),
             ("4.1 r=0.13 prove_stability (whole verdict)", t_verdict,
              f"{sp.verdict}, x{t_verdict / t_float:.1f} float")]
    res3 = test(0.3)
    t_unst, sp3 = best(lambda: prove_stability(s, 0.3, res3, literals=ex41.literals), args.repeat)
    rows.append(("4.1 r=0.3 prove_stability", t_unst,
                 f"{sp3.verdict}: Re s in [{sp3.root.real_lower:.10g}, "
                 f"{sp3.root.real_upper:.10g}]"))
    for name, r in (("example_4_1", 0.3), ("example_4_2_1", 1.0)):
        sf = read_system_file(example_path(name))
        roots = spectrum(sf.system, r, count=6).roots
        exact = characteristic_data(sf.system, r, sf.literals)
        t_val, enc = best(lambda: validate_roots(sf.system, r, roots, exact=exact), args.repeat)
        rows.append((f"validate 6 roots, {name} r={r:g}", t_val,
                     f"{sum(e.validated for e in enc)}/6 validated, max radius "
                     f"{max(e.radius for e in enc):.1e}"))
    for name, robust in (("example_4_2_1", False), ("example_4_2_2", True)):
        sf = read_system_file(example_path(name))
        syn = synthesize(Problem(sf.system, supply=sf.supply,
                                 uncertainty=sf.uncertainty if robust else None), 1.0)
        t_syn = syn.wall_time_s
        t_g, gp = best(lambda: prove_design(sf.system, 1.0, syn.K, syn.gamma, supply=sf.supply,
                                            uncertainty=sf.uncertainty if robust else None,
                                            literals=sf.literals), max(1, args.repeat // 2))
        rows.append((f"{name} gamma proof (synthesis itself {t_syn:.2f} s)", t_g,
                     f"proved={gp.proved}, gamma={syn.gamma:.6g}, "
                     f"min pivot >= {gp.certificate.min_pivot_lower_bound:.3g}"))
    t0 = time.perf_counter()
    cert = certify_windows(s, 0.01, 2.6)
    t_cert = time.perf_counter() - t0
    t0 = time.perf_counter()
    certp = certify_windows(s, 0.01, 2.6, prove=True, literals=ex41.literals)
    t_certp = time.perf_counter() - t0
    exact = paper.exact_intervals_4_1(5)
    fr = [sum(b - a for a, b in w["proven"]) / (hi - lo)
          for w, (lo, hi) in zip(certp.windows, exact)]
    inside = all(lo < a < b < hi for w, (lo, hi) in zip(certp.windows, exact)
                 for a, b in w["proven"])
    t_proofs = sum(w["proof"]["time_s"] for w in certp.windows)
    rows.append(("4.1 certify [0.01, 2.6] (float)", t_cert, f"{len(cert.windows)} windows"))
    rows.append(("4.1 certify [0.01, 2.6] --prove (five windows)", t_certp,
                 f"proofs {t_proofs:.2f} s, {sum(w['solves'] for w in certp.windows)} solves; "
                 f"proved fraction of each exact window: "
                 f"{', '.join(f'{100 * f:.3f} %' for f in fr)}; inside: {inside}"))
    t0 = time.perf_counter()
    sweep = stability_intervals(LMIJudge(s), 0.01, 2.6, prove=True, literals=ex41.literals)
    t_sweep = time.perf_counter() - t0
    rows.append(("4.1 sweep [0.01, 2.6] --prove (LMI judge)", t_sweep,
                 f"{len(sweep.intervals)} intervals, proved fractions "
                 f"{', '.join(f'{100 * p.proven_fraction:.2f} %' for p in sweep.proofs)}"))
    w = max(len(r[0]) for r in rows)
    print(f"{'case'.ljust(w)}  {'time':>10}  note")
    print("-" * (w + 60))
    for name, t, note in rows:
        print(f"{name.ljust(w)}  {t * 1e3:8.1f} ms  {note}")


if __name__ == "__main__":
    main()
