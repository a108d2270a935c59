# The two set-up commands (see README):  make demo   and   make test
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# torch is pinned to the CPU build that installs from a local wheel here; see README for CUDA.
TORCH ?= torch==2.13.0

.PHONY: install demo full test bench clean

$(STAMP): pyproject.toml plugins/extension/pyproject.toml plugins/lipnet/pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install -q "$(TORCH)"
	$(BIN)/pip install -q -e ".[test,plot]" -e plugins/extension -e plugins/lipnet -e examples/plugin
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" bash examples/paper/run.sh

full: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" bash examples/paper/run.sh --full

test: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" $(BIN)/python -m pytest -q

bench: $(STAMP)
	PATH="$(CURDIR)/$(BIN):$$PATH" bash benchmarks/run_all.sh

clean:
	rm -rf $(VENV) out
