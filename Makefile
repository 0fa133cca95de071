# Set-up and everyday commands. The environment lives in .venv unless PYTHON points elsewhere:
#   make test                       # install what is missing into .venv, run the suite
#   make train                      # install, then run the default job
#   make PYTHON=/usr/bin/python3 test   # use an existing interpreter instead of .venv
#
# torch is installed first, pinned to the CPU build that lies on this machine's disk: a plain
# "torch" requirement with no torch present would pull a multi-GB CUDA build. pyproject.toml keeps a
# normal range (satisfied by 2.13.0, so nothing more is installed) for users elsewhere.

# MiniWorld renders headless through EGL on Mesa: these Debian packages are installed when the
# libraries are missing (as root, or through sudo where there is one).
GL_PACKAGES ?= libegl1 libegl-mesa0 libgl1-mesa-dri libglu1-mesa
SUDO := $(shell [ "$$(id -u)" = 0 ] || ! command -v sudo >/dev/null || echo sudo)

VENV ?= .venv
PYTHON ?= $(VENV)/bin/python
TORCH_PIN ?= torch==2.13.0
# NIR export's second reader (tests/test_export.py): Norse requires torchvision, whose wheels pin a torch of their
# own (a CUDA build), so it goes in without its dependencies; what it needs at run time (numpy, nir, nirtorch)
# comes with the nir extra. The first reader, snnTorch, is in the extra itself.
NORSE_PIN ?= norse==1.1.0
STAMP := .installed$(subst /,_,$(PYTHON))

.PHONY: install gl train test test-reference test-wheel test-all lint bench reproduce clean

$(VENV)/bin/python:
	python3 -m venv $(VENV)

$(STAMP): pyproject.toml | $(PYTHON)
	$(PYTHON) -c "import torch" 2>/dev/null || $(PYTHON) -m pip install --quiet "$(TORCH_PIN)"
	$(PYTHON) -m pip install --quiet -e ".[all,dev]"
	$(PYTHON) -m pip install --quiet --no-deps "$(NORSE_PIN)"
	touch $@

gl:
	@python3 -c "from ctypes.util import find_library as f; import sys; sys.exit(not all(f(n) for n in ('EGL', 'GL', 'GLU')))" \
	  || { echo "installing EGL/Mesa for headless MiniWorld: $(GL_PACKAGES)"; \
	       $(SUDO) apt-get update -qq && $(SUDO) apt-get install -y -qq --no-install-recommends $(GL_PACKAGES); }

install: gl $(STAMP)

train: install
	$(PYTHON) -m osfd_torchrl.train

# The suite runs on TEST_WORKERS processes (pytest-xdist; the tests share no files or ports).
TEST_WORKERS ?= 2
test: install
	$(PYTHON) -m pytest -q -n $(TEST_WORKERS)

# The reference path (no C++ kernel) on the suites that exercise the core (marked `core`): what runs on a
# machine without a compiler, and the definition the kernel is tested against.
test-reference: install
	OSFD_FUSED=0 $(PYTHON) -m pytest -q -m "core and not slow"

# The package as a user installs it: a wheel in a fresh venv with the core dependencies alone (then the
# maze extra), used from outside the checkout (tests/test_wheel.py; about two minutes of pip).
test-wheel: install
	TORCH_PIN="$(TORCH_PIN)" $(PYTHON) -m pytest -q -m slow tests/test_wheel.py

test-all: install
	$(PYTHON) -m pytest -q -n $(TEST_WORKERS) -m "slow or not slow"

lint: install
	$(PYTHON) -m ruff check .

bench: install
	$(PYTHON) benchmarks/bench_acting.py
	$(PYTHON) benchmarks/bench_synapse.py
	$(PYTHON) benchmarks/bench_envs.py
	$(PYTHON) benchmarks/bench_training.py

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache .ruff_cache

# The reproduction study (study/README.md), run in parts: each call runs the runs not yet committed under
# study/results/reproduction/runs/ (REPRO_HOURS at most; no run starts after it), then rebuilds the report
# there from every committed run. REPRO_ARGS passes more options, e.g. REPRO_ARGS="--only maze_dqn".
REPRO_HOURS ?= 2
reproduce: install
	$(PYTHON) study/reproduce.py --max-hours $(REPRO_HOURS) $(REPRO_ARGS)
