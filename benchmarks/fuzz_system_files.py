"""Fuzz the system-file reader by hand: N generated texts, which limits fired, how long.

    PYTHONPATH=src python benchmarks/fuzz_system_files.py [N]      (default 2000)

The generator is the one of ``tests/test_model_limits.py`` (``system_file_texts``: valid-ish
and hostile TOML texts) and so is the check (``check_one``: a SystemFile whose window data
at the file's delay can be formed, or a one-line KrasovskiiError; warnings are errors).
Any other exception stops the run with the text that caused it.  Prints the outcomes, the
limits that fired and how often, and the slowest cases.
"""

from __future__ import annotations

import importlib.util
import sys
import time
from collections import Counter
from pathlib import Path

from hypothesis import HealthCheck, given, settings

HERE = Path(__file__).resolve().parent
spec = importlib.util.spec_from_file_location("tml", HERE.parent / "tests" / "test_model_limits.py")
tml = importlib.util.module_from_spec(spec)
spec.loader.exec_module(tml)


def main(n: int) -> None:
    outcomes: Counter = Counter()
    times = []

    @settings(max_examples=n, deadline=None, database=None,
              suppress_health_check=list(HealthCheck))
    @given(text=tml.system_file_texts())
    def run(text):
        t0 = time.perf_counter()
        try:
            outcomes[tml.check_one(text)] += 1
        except BaseException:
            print("ESCAPED on:", repr(text)[:2000])
            raise
        times.append((time.perf_counter() - t0, text))

    t0 = time.perf_counter()
    run()
    total = time.perf_counter() - t0
    times.sort(key=lambda x: -x[0])
    print(f"{len(times)} cases in {total:.1f} s; slowest {times[0][0]:.2f} s, "
          f"cases over 1 s: {sum(t > 1 for t, _ in times)}, over 30 s: "
          f"{sum(t > 30 for t, _ in times)}")
    print("\n| outcome | cases |\n|---|---|")
    for k, v in outcomes.most_common():
        print(f"| {k} | {v} |")
    print("\n| limit fired | times |\n|---|---|")
    for k, v in sorted(tml.FIRED.items(), key=lambda kv: -kv[1]):
        print(f"| `{k}` | {v} |")
    print("\nslowest texts:")
    for t, text in times[:3]:
        print(f"  {t:.2f} s  {repr(text)[:1500]}")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 2000)
