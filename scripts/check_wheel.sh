#!/usr/bin/env bash
# The wheel check (issue 30, item 4): build the wheel from this repository, install it (not
# editable) in a fresh virtual environment in a temporary folder, and from a working folder outside
# the clone run every documented feature: gym.make and a step of every registered id, evaluate of
# each preset's shipped policy, `parachute-glide reproduce --quick`, a steered footprint with a
# shipped policy, `parachute-glide --help` and the recipes. torch==2.13.0 goes in first (on these
# machines pip takes it from a local CPU build), and the extras under a constraint that keeps it.
#
#     bash scripts/check_wheel.sh            # about 4 minutes on 2 cores
#     KEEP=1 bash scripts/check_wheel.sh     # keep the temporary folder (its path is printed)
set -euo pipefail
repo="$(cd "$(dirname "$0")/.." && pwd)"
tmp="$(mktemp -d)"
if [ -z "${KEEP:-}" ]; then trap 'rm -rf "$tmp"' EXIT; else echo "keeping $tmp"; fi
start=$SECONDS
step() { echo "[check_wheel $((SECONDS - start)) s] $*"; }

step "building the wheel"
python3 -m pip wheel --quiet --no-deps -w "$tmp/dist" "$repo"
wheel="$(ls "$tmp"/dist/parachute_glide-*.whl)"
python3 - "$wheel" <<'EOF'
import sys, zipfile
names = zipfile.ZipFile(sys.argv[1]).namelist()
assert not [n for n in names if n.startswith("tests/")], "tests in the wheel"
for need in ("parachute_glide/cli.py", "agents/recipes/gusty-pred.yml", "agents/hyperparams/ppo.yml",
             "agents/policies/ppo-largetilt/model.zip", "agents/policies/runs/GustyPred-ppo-s104000/model.zip"):
    assert need in names, f"{need} is not in the wheel"
assert any(n.endswith("entry_points.txt") for n in names), "no console entry point"
size = sum(i.file_size for i in zipfile.ZipFile(sys.argv[1]).infolist())
print(f"{sys.argv[1].rsplit('/', 1)[-1]}: {len(names)} files, {size / 1e6:.1f} MB unpacked")
EOF

step "installing it in a fresh venv"
python3 -m venv "$tmp/venv"
py="$tmp/venv/bin/python"
"$py" -m pip install --quiet torch==2.13.0
echo "torch==2.13.0" > "$tmp/constraints.txt"
"$py" -m pip install --quiet -c "$tmp/constraints.txt" "${wheel}[rl,plot,dask]"

mkdir "$tmp/work"
cd "$tmp/work"  # outside the clone: only the installed package can be imported
export PATH="$tmp/venv/bin:$PATH" MPLBACKEND=Agg
step "gym.make of every id, evaluate of every shipped policy"
"$py" - <<'EOF'
import pathlib
import gymnasium as gym
import numpy as np
import agents
import parachute_env
from agents.evaluation import evaluate
from agents.training import SHIPPED_POLICIES, load_policy

assert "site-packages" in agents.__file__, agents.__file__
for env_id in parachute_env.ENV_IDS:
    env = gym.make(env_id)
    obs, _ = env.reset(seed=0)
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert np.all(np.isfinite(obs)), env_id
    env.close()
    print(f"{env_id}: made and stepped")
for env_id, folder in SHIPPED_POLICIES.items():
    assert pathlib.Path(folder, "model.zip").is_file(), folder
    s = evaluate(load_policy(folder, env_id=env_id), 4, seed=50000, env_id=env_id).to_dict()
    assert s["failure_rate"] < 1.0, (env_id, s)
    print(f"{env_id}: shipped policy {pathlib.Path(folder).name}, median miss {s['median_miss']:.3f} L")
EOF
step "parachute-glide --help, recipes"
parachute-glide --help > help.txt && grep -q "footprint" help.txt
parachute-glide train --help > /dev/null
parachute-glide recipes > recipes.txt && grep -q "gusty-pred" recipes.txt
step "parachute-glide reproduce --quick"
parachute-glide reproduce --quick --out repro > repro.log
test -s repro/report.md && test -s repro/fig8c.png
step "a steered footprint with a shipped policy"
policy="$("$py" -c 'from agents.training import SHIPPED_POLICIES; print(SHIPPED_POLICIES["ParachuteGlide-v0"])')"
parachute-glide footprint --n-samples 300 --seed 1 --controller "$policy" --no-progress --out fp | tail -4
test -s fp.csv && test -s fp.png
step "parachute-glide evaluate (one preset, small)"
parachute-glide evaluate --env-id ParachuteGlideCalm-v0 --n-episodes 4 --seed 5000 --calibration-episodes 0 \
    --no-planner --json eval.json > /dev/null
"$py" -c 'import json; d = json.load(open("eval.json")); assert {"guidance", "policy"} <= set(d), d'
step "passed"
