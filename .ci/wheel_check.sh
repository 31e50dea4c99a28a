#!/usr/bin/env bash
# The wheel works anywhere: build it from this clone, install it in a fresh venv, and from another
# directory make every registered id and run evaluate.py (copied out, so the clone is not on sys.path).
set -euo pipefail
cd "$(dirname "$0")/.."
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
python -m pip wheel -q --no-deps -w "$tmp/dist" .
python3 -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install -q --upgrade pip
"$tmp/venv/bin/python" -m pip install -q "$tmp"/dist/hexatip_gym-*.whl
mkdir "$tmp/elsewhere" && cp evaluate.py "$tmp/elsewhere/"
cd "$tmp/elsewhere"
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
"$tmp/venv/bin/python" evaluate.py --policy none,paper --suite paper6 --episodes 2 --workers 1 --out "$tmp/out"
test -s "$tmp/out/episodes.jsonl"
echo "wheel check passed"
