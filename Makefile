# Every target creates .venv and installs the project first when needed.
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

# ROBOT: a packaged experiment (`fgrn-warp list`), several ("two_wheeler crawler") or all: side by
# side in one process. Passed to `fgrn-warp evolve` as it is, so a name means here what it means
# there: crawler is USSR's both-arms-down crawler on Newton's Featherstone, the one whose arms can
# propel it (docs/fidelity.md, "Decision"); crawler_fl2_up the spec's fl2-up crawler on MuJoCo.
ROBOT ?= quadruped
DEVICE ?=
SEED ?=
RUNS ?=
GENERATIONS ?=
POP ?=
OUT ?=
# The crawler run folders of Experiment 1 that `make failure` starts from.
FAILURE_FROM ?= $(wildcard runs/crawler-*)

evolve_args = $(ROBOT) \
	$(if $(SEED),--seed $(SEED)) $(if $(RUNS),--runs $(RUNS)) \
	$(if $(GENERATIONS),--generations $(GENERATIONS)) $(if $(POP),--pop $(POP)) \
	$(if $(DEVICE),--device $(DEVICE)) $(if $(OUT),--out $(OUT))

.PHONY: install gl lint test wheel-check evolve bench-kernels bench-episode report failure clean-venv

# Optional extras to install beside the tests' (CI adds ray: EXTRAS=test,ray).
EXTRAS ?= test

$(STAMP): pyproject.toml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[$(EXTRAS)]"
	@$(MAKE) --no-print-directory gl
	@touch $(STAMP)

# OpenGL for the 3-D replay, best effort: installed with apt-get where it is missing and
# this is root on a Debian-like system; otherwise replay draws flat views and says why.
GL_PACKAGES := libegl1 libegl-mesa0 libosmesa6
gl_works = $(PY) -c "import sys; from fgrn_warp.replay.scene3d import gl_backend; sys.exit(gl_backend()[0] is None)"
gl:
	@[ -n "$$MUJOCO_GL" ] || $(gl_works) 2>/dev/null || { \
	  if command -v apt-get >/dev/null 2>&1 && [ "$$(id -u)" = 0 ]; then \
	    echo "installing OpenGL for the 3-D replay: apt-get install $(GL_PACKAGES)"; \
	    { apt-get install -y -qq $(GL_PACKAGES) || { apt-get update -qq && apt-get install -y -qq $(GL_PACKAGES); }; } >/dev/null 2>&1 \
	      || echo "note: apt-get could not install $(GL_PACKAGES); replay will draw flat views"; \
	  else \
	    echo "note: no OpenGL (EGL/OSMesa) for the 3-D replay; as root: apt-get install $(GL_PACKAGES); replay draws flat views until then"; \
	  fi; }

install: $(STAMP)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

test: $(STAMP) lint
	$(PY) -m pytest -q tests

# The wheel, installed without dependencies into a fresh venv that sees .venv's, run from an
# empty folder outside the checkout: every robot, a packaged champion, a one-generation evolve.
wheel-check: $(STAMP)
	.ci/wheel-check $(PY)

evolve: $(STAMP)
	$(PY) -m fgrn_warp evolve $(evolve_args)

bench-kernels: $(STAMP)
	$(PY) benchmarks/bench_kernels.py $(if $(DEVICE),--device $(DEVICE))

bench-episode: $(STAMP)
	$(PY) benchmarks/bench_episode.py $(if $(DEVICE),--device $(DEVICE))

report: $(STAMP)
	$(PY) -m fgrn_warp report --reevaluate runs/*/

failure: $(STAMP)
	@test -n "$(strip $(FAILURE_FROM))" || { echo "error: make failure needs the crawler run folders of Experiment 1: none match runs/crawler-*; run 'make evolve ROBOT=crawler' first, or set FAILURE_FROM=DIR..." >&2; exit 2; }
	$(PY) -m fgrn_warp failure $(FAILURE_FROM) $(if $(DEVICE),--device $(DEVICE)) $(if $(OUT),--out $(OUT))

clean-venv:
	rm -rf $(VENV)
