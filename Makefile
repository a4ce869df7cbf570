# Every target creates .venv and installs the project first when needed.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

ROBOT ?= quadruped
DEVICE ?=
SEED ?=
RUNS ?=
GENERATIONS ?=
POP ?=
OUT ?=

evolve_args = $(ROBOT) \
	$(if $(SEED),--seed $(SEED)) $(if $(RUNS),--runs $(RUNS)) \
	$(if $(GENERATIONS),--generations $(GENERATIONS)) $(if $(POP),--pop $(POP)) \
	$(if $(DEVICE),--device $(DEVICE)) $(if $(OUT),--out $(OUT))

.PHONY: install test evolve bench-kernels bench-episode report failure clean-venv

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test]"
	@touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(PY) -m pytest -q tests

evolve: $(STAMP)
	$(PY) -m fgrn_warp evolve $(evolve_args)

bench-kernels: $(STAMP)
	$(PY) benchmarks/bench_kernels.py $(if $(DEVICE),--device $(DEVICE))

bench-episode: $(STAMP)
	$(PY) benchmarks/bench_episode.py $(if $(DEVICE),--device $(DEVICE))

report: $(STAMP)
	$(PY) -m fgrn_warp report runs/*/

failure: $(STAMP)
	$(PY) -m fgrn_warp failure

clean-venv:
	rm -rf $(VENV)
