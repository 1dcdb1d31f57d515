"""Benchmark: start-up time of the ``sourceseek`` command (issue 14 target: at most 2x numpy).

Side by side in one run, each in a fresh interpreter, alternating so that a busy machine
slows both alike: ``python -m sourceseek.cli --version`` against the baseline
``python -c "import numpy"``. The median of each is taken over the repeats. Also timed,
for information: ``sourceseek --help`` and a verb's ``--help`` (which loads that verb's
modules). Prints, last, ``version_s=<t> numpy_s=<t> ratio=<r>``.

Run: python benchmarks/bench_cli.py [--repeats N]
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time

COMMANDS = {
    "numpy": [sys.executable, "-c", "import numpy"],
    "version": [sys.executable, "-m", "sourceseek.cli", "--version"],
    "help": [sys.executable, "-m", "sourceseek.cli", "--help"],
    "simulate_help": [sys.executable, "-m", "sourceseek.cli", "simulate", "--help"],
}


def timed(cmd: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    args = ap.parse_args()
    for cmd in COMMANDS.values():  # warm the file cache and the bytecode
        timed(cmd)
    times: dict[str, list[float]] = {k: [] for k in COMMANDS}
    for _ in range(args.repeats):
        for k, cmd in COMMANDS.items():
            times[k].append(timed(cmd))
    med = {k: statistics.median(v) for k, v in times.items()}
    for k, v in med.items():
        print(f"{k:>14}: median {v * 1000:7.1f} ms over {args.repeats} runs")
    print(f"version_s={med['version']:.4f} numpy_s={med['numpy']:.4f} "
          f"ratio={med['version'] / med['numpy']:.2f}")


if __name__ == "__main__":
    main()
