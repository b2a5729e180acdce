"""Clean exits over repeated runs: ``detect-bag`` in detection mode, N times, exit codes tallied.

Usage::

    MUJOCO_GL=egl .venv/bin/python bench/exit_codes.py [--runs 50] [--seconds 8] [--json]

Records ``thesis_lab`` for ``--seconds`` of sim time with ``lcfusion record-sim`` (the bag
kind that once ended in an abort, "terminate called without an active exception", exit 134,
when a run finished while the OpenVINO back end compiled a batch size), then runs
``lcfusion detect-bag BAG --no-frames --quiet`` ``--runs`` times, each as its own process
into a fresh folder, and prints how many runs ended with each exit code and how many
printed ``terminate called``. Every run must exit 0.
"""

from __future__ import annotations

import argparse
import collections
import json
import subprocess
import sys
import tempfile
from pathlib import Path


def _lcfusion(*args: str) -> list[str]:
    return [sys.executable, "-m", "lcfusion.app.cli", *args]


def main() -> None:
    """Record the bag, run detect-bag ``--runs`` times, print the tally."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=50)
    parser.add_argument("--seconds", type=float, default=8.0)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "thesis_lab.bag"
        record = ["record-sim", "thesis_lab", "--seconds", str(args.seconds), "--quiet"]
        subprocess.run(
            _lcfusion(*record, "--out", str(bag)), check=False, capture_output=True, timeout=600
        )
        if not bag.is_file():
            raise SystemExit(f"record-sim wrote no bag at {bag}")
        codes: collections.Counter[int] = collections.Counter()
        aborts = 0
        for run in range(args.runs):
            out = Path(tmp) / f"out_{run:03d}"
            result = subprocess.run(
                _lcfusion("detect-bag", str(bag), "--no-frames", "--quiet", "--out", str(out)),
                capture_output=True,
                text=True,
                timeout=600,
                check=False,
            )
            codes[result.returncode] += 1
            aborts += "terminate called" in result.stderr
    result_doc = {"runs": args.runs, "exit_codes": dict(sorted(codes.items())), "aborts": aborts}
    print(
        f"{args.runs} detect-bag runs in detection mode: exit codes "
        f"{dict(sorted(codes.items()))}, 'terminate called' in {aborts}"
    )
    if args.json:
        print(json.dumps(result_doc))


if __name__ == "__main__":
    main()
