"""Side check for docs/hard/wide: oracle-seq-wide with a 3 × 3 foothold grid in its wide stage (u, v ∈
{−1, 0, 1}: the 5 default footholds + the 4 corners), run through evaluate.py's own episode code
(``run_episode``, the suite's seeds) on the named episodes of the hard suite; writes JSON lines.

    python scripts/oracle_wide_footholds.py OUT.jsonl [--seed 2] SCENARIO_INDEX ...
"""
import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import evaluate as ev  # noqa: E402
from hexatip_gym.baselines.oracle_seq import FOOTHOLDS  # noqa: E402
from hexatip_gym.baselines.policies import ORACLE_SEQ_WIDE, POLICIES, _oracle_seq  # noqa: E402
from hexatip_gym.scenarios import load_suite_file, suite_label, suite_scenarios, suite_seed  # noqa: E402

NAME = "oracle-seq-wide-grid9"
GRID = tuple((u, v) for u in (-1.0, 0.0, 1.0) for v in (-1.0, 0.0, 1.0))
KW = {**ORACLE_SEQ_WIDE, "wide_footholds": [f for f in GRID if f not in FOOTHOLDS], "wide_max_rollouts": 3000,
      "name": NAME}       # 5 · (4 legs · 9 · 5 · 3 + 2) = 2,710 < 3,000: complete up to 4 swing legs

if __name__ == "__main__":
    ap = argparse.ArgumentParser()
    ap.add_argument("out", type=Path)
    ap.add_argument("--seed", type=int, default=None)
    ap.add_argument("index", type=int, nargs="+")
    a = ap.parse_args()
    POLICIES[NAME] = lambda env, **kw: _oracle_seq(env, **{**KW, **kw})
    label = suite_label("hard") if a.seed is None else f"hard@{a.seed}"
    scs = suite_scenarios("hard", seed=a.seed)
    env_kwargs = {**load_suite_file("hard")["env_kwargs"], "counterfactual": True}
    with open(a.out, "a") as f:
        for i in a.index:
            rec, _ = ev.run_episode({"policy": NAME, "label": label, "scenario": scs[i], "seed": suite_seed(label, i),
                                     "trace": False, "env_kwargs": env_kwargs})
            f.write(json.dumps(rec) + "\n")
            f.flush()
            print(rec["scenario"], rec["success"], rec["rollouts"], round(rec["wall_s"], 1), flush=True)
