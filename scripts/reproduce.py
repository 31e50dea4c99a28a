"""Re-run, from scratch, every evaluation that feeds docs/leaderboard.md and the README's tables, then
regenerate them (scripts/leaderboard.py).

    python scripts/reproduce.py --list            # the runs and their commands
    python scripts/reproduce.py                   # all of them (hours on 2 cores: see each run's wall_s)
    python scripts/reproduce.py --only job-test   # one run (names from --list)

The runs are docs/leaderboard.yaml's ``runs:``: a name, the ``hexatip-evaluate`` arguments and the
output directory (``--out`` and ``--overwrite`` are added here) — or a ``script:`` (a repository script
and its arguments, e.g. the physics checks), whose printed report is saved as ``OUT/report.txt``.  A run's
optional ``report:`` (a script; ``{out}`` is its output directory) runs after it and is saved as
``OUT/report.md`` (the detection track's tables).  Each run directory gets ``run.json``:
the command, the commit (``git rev-parse HEAD``, with ``-dirty`` for uncommitted changes), the numerics
version and the wall time — the leaderboard prints the commit beside its table.
"""
from __future__ import annotations

import argparse
import json
import shlex
import subprocess
import sys
import time
from pathlib import Path

import yaml

from hexatip_gym.params import NUMERICS_VERSION

ROOT = Path(__file__).resolve().parents[1]
MANIFEST = ROOT / "docs" / "leaderboard.yaml"


def commit(out: str | None = None, outputs=()) -> str:
    """HEAD, with ``-dirty`` if a tracked file other than a run's output is changed: ``out`` (this run's)
    and ``outputs`` (every run's directory and the generated leaderboard pages — records that an earlier
    run of the same invocation rewrote are results, not code)."""
    try:
        c = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.strip()
        skip = [x for x in (out, *outputs) if x]
        spec = ["--", ".", *(f":(exclude){x}" for x in skip)] if skip else []
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", *spec], cwd=ROOT,
                               capture_output=True, text=True).stdout.strip()
        return c + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default=None, help="comma-separated run names")
    ap.add_argument("--list", action="store_true", help="print the runs and exit")
    args = ap.parse_args(argv)
    runs = yaml.safe_load(MANIFEST.read_text())["runs"]
    names = [r["name"] for r in runs]
    outputs = [r["out"] for r in runs] + ["docs/leaderboard.md", "README.md"]
    if args.only:
        want = [x.strip() for x in args.only.split(",") if x.strip()]
        bad = [x for x in want if x not in names]
        if bad:
            ap.error(f"unknown run(s) {bad}; available: {names}")
        runs = [r for r in runs if r["name"] in want]
    for r in runs:
        script = r.get("script")
        cmd = (["python", *shlex.split(script)] if script else
               ["hexatip-evaluate", *shlex.split(r["args"]), "--out", r["out"], "--overwrite"])
        if args.list:
            print(f"{r['name']}: {shlex.join(cmd)}")
            continue
        print(f"== {r['name']}: {shlex.join(cmd)}", flush=True)
        t0 = time.perf_counter()
        out = ROOT / r["out"]
        if script:
            out.mkdir(parents=True, exist_ok=True)
            proc = subprocess.run([sys.executable, *cmd[1:]], cwd=ROOT, capture_output=True, text=True)
            print(proc.stdout, end="", flush=True)
            (out / "report.txt").write_text(f"$ {shlex.join(cmd)}\n{proc.stdout}{proc.stderr}")
            rc = proc.returncode
        else:
            rc = subprocess.run([sys.executable, "-m", "hexatip_gym.cli.evaluate", *cmd[1:]], cwd=ROOT).returncode
        (out / "run.json").write_text(json.dumps({"name": r["name"], "command": shlex.join(cmd), "commit": commit(r["out"], outputs),
                                                  "numerics": NUMERICS_VERSION, "exit": rc,
                                                  "wall_s": round(time.perf_counter() - t0, 1)}, indent=1) + "\n")
        # 1: some episodes recorded errors (kept in the records, the tables made); a crash exits 1 too,
        # but leaves no table: stop then
        made = script or (out / "summary.csv").exists() or (out / "detection.csv").exists()
        if rc not in (0, 1) or not made:
            print(f"reproduce: {r['name']} failed (exit {rc}{'' if made else ', no table written'})", file=sys.stderr)
            return rc or 1
        if r.get("report"):                       # a script that turns the run's records into OUT/report.md
            rep = ["python", *shlex.split(r["report"].format(out=r["out"]))]
            proc = subprocess.run([sys.executable, *rep[1:]], cwd=ROOT, capture_output=True, text=True)
            if proc.returncode != 0:
                print(f"reproduce: {r['name']}'s report failed: {proc.stderr.strip()[-500:]}", file=sys.stderr)
                return proc.returncode
            (out / "report.md").write_text(f"<!-- made by: {shlex.join(rep)} -->\n{proc.stdout}")
    if not args.list:
        from leaderboard import main as board      # scripts/leaderboard.py, beside this file
        return board([])
    return 0


if __name__ == "__main__":
    sys.path.insert(0, str(Path(__file__).resolve().parent))
    sys.exit(main())
