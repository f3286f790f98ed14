"""How fast the difficulty study runs: scenes per second with one and with all cores.

    python benchmarks/study_speed.py [--scenes 400] [--full-scenes 80]

Prints, for subset 1 and for the full 40-object set, the rate with one worker and with
one worker per core, the speed-up measured in the same run, and the time 5,000 scenes
would take. Timings depend on the machine and on what else runs on it; the ratio is
the figure to compare.
"""

from __future__ import annotations

import argparse
import os
import time

from cepb_annotate.commands.study import compute


def rate(subset, scenes: int, workers: int) -> float:
    start = time.perf_counter()
    result = compute([subset], scenes, 0, workers)
    elapsed = time.perf_counter() - start
    if len(result.subsets[0].gammas) != scenes:  # an interrupted run measures nothing
        raise SystemExit("interrupted")
    return scenes / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", type=int, default=400, help="subset-1 scenes per measurement")
    parser.add_argument("--full-scenes", type=int, default=80, help="full-set scenes per measurement")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    for subset, n in ((1, args.scenes), ("full", args.full_scenes)):
        one = rate(subset, n, 1)
        many = rate(subset, n, cores)
        print(f"{'subset 1' if subset == 1 else 'full set'}: {one:6.1f} scenes/s with 1 worker, "
              f"{many:6.1f} with {cores} (speed-up {many / one:.2f}x); "
              f"5000 scenes in {5000 / many:.0f} s")


if __name__ == "__main__":
    main()
