"""Compare evaluate.py records field by field against the reference run (before the restructure).

    python scripts/compare_records.py NEW_DIR REF_DIR      # e.g. results/p6 results/p6-before
Timing fields (wall_s, qp_time_mean_us) are skipped; policies/scenarios absent from NEW are skipped.
Exit 1 if any other field differs (exact equality, floats included)."""
import json, sys
new_dir, ref_dir = sys.argv[1], sys.argv[2]
SKIP = {"wall_s", "qp_time_mean_us"}
def load(d):
    return {(r["policy"], r["scenario"]): r for r in map(json.loads, open(f"{d}/episodes.jsonl"))}
new, ref = load(new_dir), load(ref_dir)
bad = 0; n = 0
for k, r in new.items():
    if k not in ref:
        continue
    n += 1
    for f in sorted(set(r) | set(ref[k])):
        if f in SKIP: continue
        if f not in ref[k] and f in ("error", "counterfactual"): continue   # fields added by the new evaluate.py
        if r.get(f, "<missing>") != ref[k].get(f, "<missing>"):
            bad += 1; print(f"DIFF {k} {f}: new={r.get(f, '<missing>')} ref={ref[k].get(f, '<missing>')}")
print(f"{n} records compared, {bad} differing fields")
sys.exit(1 if bad or n == 0 else 0)
