"""The console script's answers that need no simulation: time from process start to exit.

    python -m benchmarks.cli [--repeats 7]

Runs the installed ``esojax`` script (beside this interpreter) for ``--help``, ``tune --help``
and ``--version``, each ``--repeats`` times in a fresh process, and prints the median wall time
(goal: well under a second) beside two peers measured in the same run: an empty Python start
(the floor) and ``python -c "import jax"`` (what every answer cost while ``import esojax``
loaded JAX).
"""

from __future__ import annotations

import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path


def median_seconds(command: list[str], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        subprocess.run(command, check=True, capture_output=True)
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7)
    args = parser.parse_args()
    script = str(Path(sys.executable).with_name("esojax"))
    peers = {
        "python -c pass": [sys.executable, "-c", "pass"],
        'python -c "import jax"': [sys.executable, "-c", "import jax"],
    }
    answers = {
        "esojax --help": [script, "--help"],
        "esojax tune --help": [script, "tune", "--help"],
        "esojax --version": [script, "--version"],
    }
    jax_start = None
    print(f"median of {args.repeats} fresh processes")
    for name, command in {**peers, **answers}.items():
        seconds = median_seconds(command, args.repeats)
        if name.endswith('"import jax"'):
            jax_start = seconds
        ratio = f"  ({jax_start / seconds:.0f}x faster than importing JAX)" if name in answers else ""
        print(f"{name:<26s} {1e3 * seconds:8.0f} ms{ratio}")


if __name__ == "__main__":
    main()
