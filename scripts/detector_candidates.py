"""Candidate recipes for the learned detector v3 (docs/detection/README.md, "Candidate recipes").

    python scripts/detector_candidates.py featurize          # cache the features of the three draws
    python scripts/detector_candidates.py old                # the committed model on the dev draw
    python scripts/detector_candidates.py NAME '{"pre_s": 1.0}'   # configs/detector.yaml + overrides

Each candidate goes through train_learned_detector (the train.py path) on the training pool
(detect-train + detect-train@99174) and is scored on the dev draw detect-train@99175 (never trained on)
at its own out-of-fold threshold.  DET3_DIR (default /work/runs/det3) holds dt-99173.npz, dt-99174.npz
and dt-99175.npz (train_learned.save_data; collect with train_learned.collect("detect-train", n, w, seed=S)),
the candidates (cand/NAME) and results.jsonl."""
import json
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch
import yaml

from hexatip_gym.detectors import train_learned as L
from hexatip_gym.detectors.learned import load_model

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]
R = Path(os.environ.get("DET3_DIR", "/work/runs/det3"))
D0, D1, D2 = str(R / "dt-99173.npz"), str(R / "dt-99174.npz"), str(R / "dt-99175.npz")

def dev_eps():
    eps, names = L.load_data(D2)
    L._load_features(eps, D2)
    if any("x" not in e for e in eps):
        L.featurize(eps, names); L.save_features(eps, D2)
    return eps, names

def evaluate_dev(weights, dev, names):
    net, c = load_model(weights)
    sc = L._episode_scores(net, dev, c, np.asarray(c["mean"], np.float32), np.asarray(c["std"], np.float32))
    return {"dev": L.operating_point(sc, dev, c["threshold"]), "dev_fasm": L.operating_point(L.fasm_scores(dev, names), dev, 0.0),
            "dev_thr_t100": L.calibrate(sc, dev, 1.0)["threshold"], "threshold": c["threshold"]}

if __name__ == "__main__":
    name = sys.argv[1]
    if name == "old":
        dev, names = dev_eps()
        print(json.dumps({"name": "old-v2", **evaluate_dev(str(ROOT / "models" / "detector_cnn.pt"), dev, names)}))
        sys.exit()
    if name == "featurize":
        eps, names, _ = L.collect_draws("detect-train", [None, 99174], [300, 250], 1, [D0, D1])
        t0 = time.perf_counter(); L.featurize(eps, names)
        for s, p in ((None, D0), (99174, D1)):
            L.save_features([e for e in eps if e["draw"] == s], p)
        print("featurized pool", time.perf_counter() - t0, flush=True)
        t0 = time.perf_counter(); dev_eps(); print("featurized dev", time.perf_counter() - t0, flush=True)
        sys.exit()
    kw = json.loads(sys.argv[2]) if len(sys.argv) > 2 else {}
    cfg = yaml.safe_load((ROOT / "configs" / "detector.yaml").read_text())
    cfg.pop("threads"); cfg.update(kw)
    cfg["data"] = [D0, D1]; cfg["out_path"] = str(R / "cand" / name / "detector_cnn.pt")
    rec = L.train_learned_detector(**cfg)
    t = rec["training"]
    res = {"name": name, "kw": kw, "threshold": rec["threshold"],
           "oof": {k: t[k] for k in ("oof_far", "oof_timely", "oof_auc", "oof_recoverable", "oof_safe", "oof_caught_1s")},
           "fasm_oof": [t["fasm_oof_far"], t["fasm_oof_timely"], t["fasm_oof_auc"]],
           "epochs": [(m["epochs"], m["best_epoch"]) for m in t["members"]], "train_s": t["train_s"], "featurize_s": t["featurize_s"]}
    dev, names = dev_eps()
    res.update(evaluate_dev(cfg["out_path"], dev, names))
    print(json.dumps(res), flush=True)
    with open(R / "results.jsonl", "a") as f:
        f.write(json.dumps(res) + "\n")
