"""The leaderboard is generated, never hand-edited: the committed docs/leaderboard.md and the README's
block equal what hexatip_gym.leaderboard makes from the committed records; the reproduce script names
every run the leaderboard reads."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import yaml

from hexatip_gym.leaderboard import kind_of, recovery_rows

ROOT = Path(__file__).resolve().parents[1]


def test_committed_leaderboard_equals_the_generated_one():
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "leaderboard.py"), "--check"], capture_output=True,
                       text=True, cwd=ROOT)
    assert r.returncode == 0, r.stdout + r.stderr


def test_every_leaderboard_draw_is_a_reproduce_run():
    m = yaml.safe_load((ROOT / "docs" / "leaderboard.yaml").read_text())
    outs = {r["out"] for r in m["runs"]}
    for track in m["recovery"]:
        for d in track["draws"]:
            for path in d["records"] if isinstance(d["records"], list) else [d["records"]]:
                assert str(Path(path).parent) in outs, d
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "reproduce.py"), "--list"], capture_output=True,
                       text=True, cwd=ROOT)
    assert r.returncode == 0 and all(x["name"] in r.stdout for x in m["runs"]), r.stdout + r.stderr


def test_kinds():
    assert kind_of("none") == kind_of("legs-down-t0") == "trivial"
    assert kind_of("paper-guard") == kind_of("detect:fasm+paper") == "scripted"
    assert kind_of("ppo:models/x.zip") == kind_of("detect:learned+paper") == kind_of("sb3:m.zip") == "learned"
    assert kind_of("oracle-any") == "oracle"
    assert kind_of("mypkg.mod:make") == "user"


def test_a_users_run_prints_in_the_leaderboard_format():
    recs = [{"policy": p, "suite": "s", "scenario": f"s-a-{i:03d}", "family": "a", "score": sc, "success": sc > 0,
             "job_progress": sc, "n_commands": int(p != "none"), "t_first_command": None}
            for p, scores in (("none", (1.0, 0.0)), ("mine.mod:make", (0.5, 0.5))) for i, sc in enumerate(scores)]
    head, rows, fams = recovery_rows(recs)
    assert head[:3] == ["method", "kind", "score mean [95 % CI]"] and fams == ["a"]
    mine = rows[1]
    assert mine[0] == "`mine.mod:make`" and mine[1] == "user" and mine[2].startswith("0.500")
    assert mine[4:7] == ["1.00", "1.00", "0.00"]          # rescue, needless, harm against none


def test_a_committed_detection_report_equals_the_generated_one():
    """report.md of a detection run (the manifest's ``report:``) is made from its records, not edited."""
    m = yaml.safe_load((ROOT / "docs" / "leaderboard.yaml").read_text())
    runs = [r for r in m["runs"] if r.get("report")]
    assert runs, "no run with a report"
    r = runs[0]
    cmd = r["report"].format(out=r["out"]).split()
    out = subprocess.run([sys.executable, *cmd], capture_output=True, text=True, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    committed = (ROOT / r["out"] / "report.md").read_text()
    assert committed.split("\n", 1)[1] == out.stdout          # after the "made by" comment line
    assert "| learned | tuned |" in out.stdout and "paired" in out.stdout
