"""``krasovskii montecarlo``: admissible Delta sampled, each closed loop's abscissa and true
L2 gain on Dask, the certified robust gamma beside them, the worst sample as a file."""

import os

from ..arguments import (CLIError, add_common, add_degree, add_gain, check_output, check_store,
                         count, degree_policy, delay, gain, load, number, progress,
                         solver_options, wrote)
from ..dask_options import PLACEMENT_FIELDS, add_dask_options, dask_options

_seed = number(int, lambda v: v >= 0, "an integer >= 0")


def register(sub):
    sp = sub.add_parser("montecarlo", help="robustness population over the uncertainty set",
                        description="Admissible Delta sampled from the file's "
                                    "[[uncertainty]] set; each perturbed closed loop's "
                                    "spectral abscissa and true L2 gain (w -> inf included), "
                                    "on Dask; the certified robust gamma of K beside them; "
                                    "the worst sample written as a system file.")
    add_common(sp)
    add_gain(sp)
    sp.add_argument("--samples", type=count, required=True, metavar="N",
                    help="number of samples (required)")
    sp.add_argument("--boundary", action="store_true",
                    help="sample the boundary of the set (its extreme points) instead of the "
                         "whole set uniformly")
    sp.add_argument("--seed", type=_seed, default=0, metavar="S",
                    help="sample k uses numpy.random.default_rng([S, k]) (default: 0)")
    sp.add_argument("--out", required=True, metavar="X.zarr",
                    help="the zarr store; the same command again resumes it (required)")
    sp.add_argument("--reproducer", metavar="FILE.toml",
                    help="where the worst sample is written (default: X-worst.toml next to "
                         "--out)")
    add_degree(sp)  # of the LMIs certifying the robust gamma beside the samples
    add_dask_options(sp)


def _reproducer_path(args):
    if args.reproducer:
        return args.reproducer
    base = args.out.rstrip("/")
    base = base[:-5] if base.endswith(".zarr") else base
    return base + "-worst.toml"


def run(args):
    import numpy as np

    from ...._studies.montecarlo import monte_carlo
    from ...._studies.options import StudyOptions
    from ...system_writer import write_system_file
    check_store(args.out)
    path = _reproducer_path(args)
    check_output(path, "--reproducer")
    sf = load(args)
    if sf.uncertainty is None:
        raise CLIError(f"FILE: {args.file} has no [[uncertainty]] blocks to sample")
    g = gain(args, sf.system)
    r = delay(args, sf, g)
    study = StudyOptions(store=args.out,
                         fields={"samples": "--samples", "K": "--gain", "r": "--delay",
                                 "store": "--out", "seed": "--seed", "degree": "--degree",
                                 "max_degree": "--max-degree", **PLACEMENT_FIELDS},
                         **dask_options(args))
    res = monte_carlo(sf.problem, r, K=None if g is None else g.K, samples=args.samples,
                      boundary=args.boundary, seed=args.seed, solver=solver_options(args),
                      degree=degree_policy(args), study=study, progress=progress(args))
    kern = sf.raw.get("kernel", {})
    basis = kern.get("basis") if "A3" in kern or "C3" in kern else None
    K = np.asarray(res.K).tolist()
    header = [f"The worst sample of `krasovskii montecarlo {os.path.basename(args.file)}`: "
              f"sample {res.worst_sample} of {res.samples}",
              f"({'boundary' if res.boundary else 'uniform'} sampler, seed {res.seed}), at "
              f"r = {res.r!r}, under u = K x with K = {K}.",
              "This is the perturbed closed loop (54) itself (no control input left): its L2 "
              f"gain is {res.worst_l2_gain!r},",
              f"its spectral abscissa {float(res.dataset['abscissa'].values[res.worst_sample])!r}.",
              f"Reproduce: krasovskii l2gain {os.path.basename(path)} --json  "
              "(key l2_gain)"]
    write_system_file(path, res.worst_system, delay=r, header=header, basis_strings=basis,
                      l2_supply=True)
    wrote(path, "the worst sample")
    payload = res.to_dict()
    payload["reproducer"] = path
    return payload, str(res) + f"\n  reproducer (worst sample): {path}"
