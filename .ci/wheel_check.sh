#!/usr/bin/env bash
# The wheel works anywhere: build it from this clone, install it in a fresh venv, and from another
# directory make every registered id and run the installed commands and evaluate.py (copied out, so the
# clone is not on sys.path): the detection track with every detector, a shipped ppo: model (package
# data), and a plug-in policy from a copied examples/ file (by module name and by path).
set -euo pipefail
cd "$(dirname "$0")/.."
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
python -m pip wheel -q --no-deps -w "$tmp/dist" .
python3 -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install -q --upgrade pip
whl=$(ls "$tmp"/dist/hexatip_gym-*.whl)
# the train extra: the learned detector and ppo: need torch/SB3
"$tmp/venv/bin/python" -m pip install -q "$whl[train]"
mkdir "$tmp/elsewhere" && cp evaluate.py examples/custom_policy.py "$tmp/elsewhere/"
cd "$tmp/elsewhere"
export MUJOCO_GL="${MUJOCO_GL:-egl}"
"$tmp/venv/bin/python" - <<'PY'
import gymnasium as gym
import hexatip_gym
assert "site-packages" in hexatip_gym.__file__, hexatip_gym.__file__
import importlib.util
assert importlib.util.find_spec("baselines") is None, "a global 'baselines' package is installed"
for env_id in [k for k in gym.registry if k.startswith("hexatip_gym/")]:
    env = gym.make(env_id)
    env.reset(seed=0)
    env.close()
    print("wheel: made and reset", env_id)
PY
bin="$tmp/venv/bin"
"$bin/python" evaluate.py --policy none,paper --suite paper6 --episodes 2 --workers 1 --out "$tmp/out"
test -s "$tmp/out/episodes.jsonl"
"$bin/hexatip-evaluate" --detectors all --suite detect-small --episodes 2 --workers 2 --out "$tmp/det"
test -s "$tmp/det/detection.csv"
"$bin/hexatip-evaluate" --policy ppo:models/ppo_v3_s0.zip,custom_policy:make,custom_policy.py:make \
    --suite paper6 --episodes 2 --workers 2 --no-counterfactual --out "$tmp/plug"
test "$(grep -c '"error": null' "$tmp/plug/episodes.jsonl")" = 6
"$bin/hexatip-train" --help | grep -q -- "--seeds"
echo "wheel check passed"
