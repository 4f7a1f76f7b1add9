"""A sweep's throughput on a Dask LocalCluster against the same runs one after another.

Run by hand::

    python benchmarks/bench_sweep.py [--repeats 3] [--workers 2] [--sources spur open-water]
        [--followers 1 2 3]

The sweep: the generator kinds (or files) given, seeds 0-1, the school sizes given, both
controllers (by default 24 runs, no figures). Each repeat runs them serially in this process
(``run_one`` in a loop, kernels already compiled), then on a fresh ``LocalCluster``, each into
a fresh folder, and prints runs per second: for the cluster with its start-up, and without it
(from the end of the first run, which also loads each worker's kernels, to the end of the
last). The table gives the medians and the ratios to serial.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from pathlib import Path

from shoal.studies.sweep import expand_sweep, run_one, run_sweep


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--sources", nargs="+", default=["spur", "open-water"])
    parser.add_argument("--followers", nargs="+", type=int, default=[1, 2, 3])
    args = parser.parse_args()
    grid = {"formation.followers": args.followers, "controller.kind": ["fuzzy", "l-psi"]}
    specs = expand_sweep(args.sources, grid, seeds=[0, 1])
    with tempfile.TemporaryDirectory() as scratch:
        run_one(specs[0], str(Path(scratch) / "warm"))  # compile (or load) the kernels once
        serial, dask_all, dask_runs = [], [], []
        for repeat in range(args.repeats):
            started = time.perf_counter()
            for spec in specs:
                run_one(spec, str(Path(scratch) / f"serial-{repeat}"))
            serial.append(len(specs) / (time.perf_counter() - started))
            marks: list[float] = []

            def mark(done: int, total: int, marks: list[float] = marks) -> None:
                marks.append(time.perf_counter())

            started = time.perf_counter()
            run_sweep(specs, Path(scratch) / f"dask-{repeat}", workers=args.workers, progress=mark)
            dask_all.append(len(specs) / (time.perf_counter() - started))
            # marks[0] is before the cluster starts, marks[1] the first run's end
            dask_runs.append((len(specs) - 1) / (marks[-1] - marks[1]))
            print(
                f"repeat {repeat + 1}: serial {serial[-1]:.2f} runs/s, dask {dask_all[-1]:.2f} "
                f"runs/s ({dask_runs[-1]:.2f} without start-up)",
                flush=True,
            )
    print(f"\n{len(specs)} runs, {args.workers} workers, median of {args.repeats}:\n")
    print("| how | runs/s | ratio to serial |")
    print("|---|---|---|")
    base = statistics.median(serial)
    for label, values in [
        ("one process, one after another", serial),
        (f"LocalCluster, {args.workers} workers, start-up included", dask_all),
        (f"LocalCluster, {args.workers} workers, after the first run", dask_runs),
    ]:
        median = statistics.median(values)
        print(f"| {label} | {median:.2f} | {median / base:.2f} |")


if __name__ == "__main__":
    main()
