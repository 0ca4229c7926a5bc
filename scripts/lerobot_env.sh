#!/usr/bin/env bash
# Build the side environment `.venv-lerobot` (Python 3.12 + lerobot 0.6.x) used only by the
# two-way LeRobot check (scripts/lerobot_check.py) and by `daa bench dataset --lerobot`.
# daa itself never imports lerobot. Idempotent: an existing, working env is kept.
set -euo pipefail
cd "$(dirname "$0")/.."
PY312="${PY312:-$HOME/.pyenv/versions/3.12.1/bin/python}"
ENV=.venv-lerobot
if [ -x "$ENV/bin/python" ] && "$ENV/bin/python" -c "import lerobot.datasets.lerobot_dataset, accelerate, lerobot_doctor, daa" 2>/dev/null; then
  echo "$ENV ready: lerobot $("$ENV/bin/python" -c 'import importlib.metadata as m; print(m.version("lerobot"))')"
  exit 0
fi
test -x "$PY312" || { echo "need Python 3.12 at $PY312 (set PY312=...)" >&2; exit 1; }
test -x "$ENV/bin/python" || "$PY312" -m venv "$ENV"
"$ENV/bin/python" -m pip install --quiet --upgrade pip
"$ENV/bin/python" -m pip install "lerobot[dataset,training]==0.6.*" "lerobot-doctor==0.2.*"
# daa without its heavy deps (the check needs only numpy, pyarrow, av, pillow, tqdm).
"$ENV/bin/python" -m pip install --no-deps -e .
"$ENV/bin/python" -m pip install numpy pyarrow av pillow tqdm
"$ENV/bin/python" -c "import lerobot.datasets.lerobot_dataset, daa; print('lerobot side env ready')"
