"""Parallel scaling of evaluate.py: the same suite with --workers 1 and --workers N, wall time ratio.

    python benchmarks/bench_workers.py [--policy paper] [--suite paper6] [--workers 2]

Results are identical whatever the number of workers (tests/test_evaluate.py); this measures speed only.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(policy: str, suite: str, workers: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        t = time.perf_counter()
        subprocess.run([sys.executable, str(ROOT / "evaluate.py"), "--policy", policy, "--suite", suite,
                        "--workers", str(workers), "--out", out], check=True, cwd=ROOT,
                       stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - t


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--policy", default="none,paper")
    ap.add_argument("--suite", default="paper6")
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args()
    t1 = run(a.policy, a.suite, 1)
    tn = run(a.policy, a.suite, a.workers)
    print(f"{a.suite} / {a.policy}: 1 worker {t1:.1f} s, {a.workers} workers {tn:.1f} s, speed-up {t1 / tn:.2f}×")


if __name__ == "__main__":
    main()
