# The two set-up commands (see README):  make demo   and   make test
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# torch is pinned to the CPU build that installs from a local wheel here; see README for CUDA.
TORCH ?= torch==2.13.0

.PHONY: install demo full test test-slow test-all test-fast bench wheels clean

$(STAMP): pyproject.toml plugins/extension/pyproject.toml plugins/lipnet/pyproject.toml
	$(PY) -m venv $(VENV)
	@# the distributions were named lipfit, lipfit-extension and lipfit-lipnet before 0.4: a venv
	@# made before then holds them under those names
	-@$(BIN)/pip uninstall -q -y lipfit lipfit-extension lipfit-lipnet 2>/dev/null
	$(BIN)/pip install -q "$(TORCH)" -e ".[test,plot,sklearn,xarray,onnx,dask,sindy,release]" -e plugins/extension \
	  -e "plugins/lipnet[train]" -e examples/plugin
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" bash examples/paper/run.sh

full: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" bash examples/paper/run.sh --full

# one torch/OpenMP thread per process: the suite runs lipfit subprocesses beside pytest, and two
# multi-threaded torch processes on 2 cores slow each other down. Two pytest-xdist workers (one
# a core, work stealing: the long tests do not queue behind each other); the long end-to-end
# tests are marked slow and run by `make test-slow`; `make test-all` runs both (CI runs `make test`).
# Byte code is cached even where the environment says not to (PYTHONDONTWRITEBYTECODE): each
# worker and each lipfit subprocess otherwise recompiles every module and test (~5 s a worker).
PYTEST := PYTHONDONTWRITEBYTECODE= OMP_NUM_THREADS=$${OMP_NUM_THREADS:-1} PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python -m pytest -q -n $${TEST_WORKERS:-2} --dist worksteal --durations=15
test: $(STAMP)
	$(PYTEST) -m "not slow"

test-slow: $(STAMP)
	$(PYTEST) -m slow

test-all: test test-slow

# the core and the CLI with torch hidden in every process (tests/no_torch): tests that need a
# LipNet are marked torch and skipped; the others use the extensions or tests/fake_backend.py;
# the core tests of a second or more (tests/heavy.txt) are left to make test
test-fast: $(STAMP)
	LIPFIT_TEST_WITHOUT_TORCH=1 $(PYTEST) -m "not slow and not torch and not heavy" tests/core tests/cli

# wheels and sdists of the core and both plugins into dist/ (with the set-up's setuptools; the
# version of each is its package's __version__)
wheels: $(STAMP)
	rm -rf dist
	for src in . plugins/extension plugins/lipnet; do $(BIN)/python -m build -q --no-isolation -o dist $$src || exit 1; done

bench: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" bash benchmarks/run_all.sh

clean:
	rm -rf $(VENV) out dist
