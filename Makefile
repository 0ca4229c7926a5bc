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

# Re-install only when the project's dependency list changes. TORCH_INDEX: a wheel index to
# take torch and torchvision from first, e.g. https://download.pytorch.org/whl/cpu for the
# CPU-only build on a machine without a GPU (no CUDA libraries; the pins of constraints.txt
# still hold, and the CUDA packages it lists are then never asked for).
TORCH_INDEX ?=
$(STAMP): pyproject.toml constraints.txt
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(if $(TORCH_INDEX),$(PY) -m pip install --quiet -c constraints.txt --index-url $(TORCH_INDEX) torch torchvision)
	$(PY) -m pip install --quiet -c constraints.txt -e '.[dev]'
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

# Pin what the environment holds now (after a dependency change and a green `make test`).
lock: $(STAMP)
	{ sed -n '/^#/p' constraints.txt; $(PY) -m pip freeze --exclude-editable | grep -v '^daa'; } > constraints.txt.new
	mv constraints.txt.new constraints.txt

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
