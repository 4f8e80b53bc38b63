"""``krasovskii montecarlo``: admissible Delta sampled, each closed loop's abscissa and true
L2 gain on Dask, the certified robust gamma beside them, the worst sample as a file."""

import os

from ..arguments import CLIError, add_common, count, delay, json_matrix, load, number
from ..dask_options import add_dask_options, dask_options, progress

_seed = number(int, lambda v: v >= 0, "an integer >= 0")


def register(sub):
    sp = sub.add_parser("montecarlo", help="robustness population over the uncertainty set")
    add_common(sp)
    sp.add_argument("--gain", type=json_matrix, metavar="K_JSON",
                    help="the state feedback u = K x (default: none, the open loop)")
    sp.add_argument("--samples", type=count, required=True, metavar="N",
                    help="admissible Deltas sampled (required)")
    sp.add_argument("--boundary", action="store_true",
                    help="sample the boundary of the set (extreme points) instead of the "
                         "whole set uniformly")
    sp.add_argument("--seed", type=_seed, default=0, metavar="S",
                    help="sample k uses numpy.random.default_rng([S, k]) (default 0)")
    sp.add_argument("--out", required=True, metavar="X.zarr",
                    help="the zarr store; re-running the same command resumes it")
    sp.add_argument("--reproducer", metavar="FILE.toml",
                    help="where the worst sample is written (default: next to --out, "
                         "X-worst.toml)")
    add_dask_options(sp)


def _reproducer_path(args):
    if args.reproducer:
        return args.reproducer
    base = args.out.rstrip("/")
    base = base[:-5] if base.endswith(".zarr") else base
    return base + "-worst.toml"


def run(args):
    import numpy as np

    from ....studies.montecarlo import monte_carlo
    from ...system_writer import write_system_file
    sf = load(args)
    if sf.uncertainty is None:
        raise CLIError(f"FILE: {args.file} has no [[uncertainty]] blocks to sample")
    if not args.out.rstrip("/").endswith(".zarr"):
        raise CLIError(f"--out: expected a directory name ending in .zarr, got {args.out!r}")
    r = delay(args, sf)
    res = monte_carlo(sf.system, sf.uncertainty, r, K=args.gain, samples=args.samples,
                      boundary=args.boundary, seed=args.seed, solver=args.solver,
                      store=args.out, progress=progress(args),
                      fields={"samples": "--samples", "K": "--gain", "r": "--delay",
                              "store": "--out", "seed": "--seed"},
                      **dask_options(args))
    path = _reproducer_path(args)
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
              f"Reproduce: krasovskii dissipativity {os.path.basename(path)} --json  "
              "(key l2_gain)"]
    write_system_file(path, res.worst_system, delay=r, header=header, basis_strings=basis,
                      l2_supply=True)
    payload = res.to_dict()
    payload["reproducer"] = path
    return payload, str(res) + f"\n  reproducer (worst sample): {path}"
