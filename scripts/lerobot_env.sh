#!/usr/bin/env bash
# Build `.venv-lerobot`: one Python 3.12 environment holding LeRobot 0.6 and daa together
# (daa with all its dependencies, resolved against LeRobot's torch < 2.12 and numpy >= 2).
# Used by the two-way LeRobot check (`make lerobot-check`), by `daa bench dataset --lerobot`,
# and by anyone who trains LeRobot policies on daa data in the same process.
# Idempotent: an existing, working env is kept.
set -euo pipefail
cd "$(dirname "$0")/.."
ENV=.venv-lerobot
IMPORTS="import lerobot.datasets.lerobot_dataset, accelerate, diffusers, lerobot_doctor, daa.sim, daa.models, robosuite, gym_aloha"
if [ -x "$ENV/bin/python" ] && "$ENV/bin/python" -c "$IMPORTS" 2>/dev/null; then
  echo "$ENV ready: lerobot $("$ENV/bin/python" -c 'import importlib.metadata as m; print(m.version("lerobot"))')"
  exit 0
fi
# Python 3.12 (LeRobot 0.6 needs >= 3.12): $PY312, else python3.12 on PATH, else pyenv's.
is312() { [ -n "$1" ] && "$1" -c 'import sys; assert sys.version_info[:2] == (3, 12)' 2>/dev/null; }
PY312="${PY312:-}"
is312 "$PY312" || PY312="$(command -v python3.12 || true)"
if ! is312 "$PY312" && command -v pyenv >/dev/null; then
  PY312="$(pyenv root)/versions/$(pyenv versions --bare | grep -E '^3\.12' | tail -1)/bin/python"
fi
is312 "$PY312" || { echo "lerobot_env.sh: need Python 3.12 (none found; set PY312=/path/to/python3.12)" >&2; exit 1; }
test -x "$ENV/bin/python" || "$PY312" -m venv "$ENV"
"$ENV/bin/python" -m pip install --quiet --upgrade pip
# One resolve, so pip picks versions both accept (robosuite 1.5.1 with a numpy-2 mink).
"$ENV/bin/python" -m pip install "lerobot[dataset,training,diffusion]==0.6.*" "lerobot-doctor==0.2.*" -e '.[dev]'
"$ENV/bin/python" -c "$IMPORTS; print('lerobot side env ready: lerobot and daa in one environment')"
