# The two commands of the README: `make demo` (set up, then run the main job) and
# `make test` (set up, then run the test suite). Both are idempotent.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: setup browser demo test lint bench clean lerobot-check lock

setup: $(STAMP)

# Install exactly the files requirements.lock names (their SHA-256 checked), then daa itself.
# TORCH_INDEX: a wheel index to take torch and torchvision from instead, e.g.
# https://download.pytorch.org/whl/cpu for the CPU-only build on a machine without a GPU
# (the lock's CUDA packages are then left out; torch keeps the lock's version).
LOCK := requirements.lock
GPU_ONLY := ^(torch|torchvision|triton|nvidia-[a-z0-9-]+|cuda-[a-z-]+)==
TORCH_INDEX ?=
$(STAMP): pyproject.toml $(LOCK)
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
ifeq ($(TORCH_INDEX),)
	$(PY) -m pip install --quiet --require-hashes --no-deps -r $(LOCK)
else
	grep -v -E '$(GPU_ONLY)' $(LOCK) > $(VENV)/lock-without-cuda.txt
	$(PY) -m pip install --quiet --require-hashes --no-deps -r $(VENV)/lock-without-cuda.txt
	$(PY) -m pip install --quiet --no-deps --index-url $(TORCH_INDEX) \
	  $$(grep -o -E '^torch(vision)?==[^ ]+' $(LOCK))
endif
	$(PY) -m pip install --quiet --no-deps --no-build-isolation -e .
	touch $(STAMP)

# Debian's chromium, which the teleop browser test drives (tests/teleop/test_browser.py):
# installed once, as root or through sudo, when it is not on the PATH.
browser:
	@command -v chromium >/dev/null 2>&1 || { \
	  sudo=$$( [ "$$(id -u)" = 0 ] || echo sudo ); \
	  echo "installing Debian's chromium for the browser test"; \
	  $$sudo apt-get update -qq && DEBIAN_FRONTEND=noninteractive $$sudo apt-get install -y -qq chromium >/dev/null; }

demo: $(STAMP)
	$(VENV)/bin/daa demo

# Test files run in TEST_WORKERS processes (pytest-xdist; a file's tests stay in one, so
# its module fixtures are built once): 2 halves the suite on the 2-core CI machine.
TEST_WORKERS ?= 2
test: export OMP_NUM_THREADS ?= 1
test: $(STAMP) browser
	$(VENV)/bin/ruff check src tests
	$(VENV)/bin/pytest -n $(TEST_WORKERS) --dist loadfile

lint: $(STAMP)
	$(VENV)/bin/ruff check src tests
	$(VENV)/bin/ruff format --check src tests

# The two-way LeRobot 0.6 check in the side environment (LeRobot and daa together).
lerobot-check:
	scripts/lerobot_env.sh
	.venv-lerobot/bin/python scripts/lerobot_check.py

# Lock what the environment holds now (after a dependency change and a green `make test`).
lock: $(STAMP)
	$(PY) -m pip freeze --exclude-editable | grep -v '^daa' > $(VENV)/freeze.txt
	$(PY) -m pip install --quiet --dry-run --ignore-installed --report $(VENV)/report.json -r $(VENV)/freeze.txt
	$(PY) scripts/write_lock.py $(VENV)/report.json > $(LOCK)

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
