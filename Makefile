# Two commands do all the set-up on a fresh Debian machine:
#   make demo   install what is missing, then plan, run and postprocess a small built-in campaign
#   make test   install what is missing, then run the whole test suite
# Debian packages are installed only when their program is missing (apt needs root or sudo).

VENV      ?= .venv
PYTHON    ?= python3
PY        := $(VENV)/bin/python
BIN       := $(VENV)/bin
DEMO_DIR  ?= demo-campaign
PYTEST_ARGS ?=

# program -> Debian package that provides it
DEBS := liggghts:liggghts mpirun:openmpi-bin stdbuf:coreutils slurmctld:slurmctld slurmd:slurmd \
        sbatch:slurm-client munged:munge chromium:chromium
DOCS := /usr/share/doc/liggghts/doc/fix_wall_gran.txt.gz:liggghts-doc /usr/lib/x86_64-linux-gnu/libpmix.so:libpmix-dev

SUDO := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: deps debs venv test demo bench calibration-samplers clean help

help:
	@echo "make demo   - install what is missing, run the demo campaign, print where the report is"
	@echo "make test   - install what is missing, run the test suite"
	@echo "make bench  - the benchmarks in bench/ (each prints ratios against a baseline run beside it);"
	@echo "              bench/ratios.py first: planning 10,000 runs, reading dumps, postprocessing and the"
	@echo "              continuum model against LIGGGHTS; bench/tribometer.py: CPU per mu point, tribometer"
	@echo "              against droplet"
	@echo "make calibration-samplers - GrainLearning against CMA-ES on surrogates (docs/calibration.md), in its own"
	@echo "              venv $(GL_VENV) (grainlearning --no-deps: it pins numpy<2); writes docs/calibration/samplers.csv"

deps: debs venv

debs:
	@missing=""; \
	for pair in $(DEBS); do prog=$${pair%%:*}; pkg=$${pair##*:}; \
	  command -v $$prog >/dev/null 2>&1 || [ -x /usr/sbin/$$prog ] || missing="$$missing $$pkg"; done; \
	for pair in $(DOCS); do f=$${pair%%:*}; pkg=$${pair##*:}; [ -e $$f ] || missing="$$missing $$pkg"; done; \
	if [ -n "$$missing" ]; then \
	  echo "installing Debian packages:$$missing"; \
	  $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get update -qq && \
	  $(SUDO) env DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing </dev/null; \
	fi

$(VENV)/.installed: pyproject.toml
	@[ -x $(PY) ] || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip setuptools wheel
	$(PY) -m pip install -q -e '.[test]'
	@touch $@

venv: $(VENV)/.installed

test: deps
	$(BIN)/python -m pytest $(PYTEST_ARGS)

demo: deps
	$(BIN)/campaign init --preset demo --out $(DEMO_DIR).toml --force
	$(BIN)/campaign plan $(DEMO_DIR).toml --out $(DEMO_DIR)
	$(BIN)/campaign predict $(DEMO_DIR)
	$(BIN)/campaign run $(DEMO_DIR)
	$(BIN)/postprocess $(DEMO_DIR)
	@echo
	@echo "demo campaign: $(abspath $(DEMO_DIR))"
	@echo "results: $(abspath $(DEMO_DIR))/results/ (runs.csv, friction_law.json, figures/, a .pvd series per run)"
	@echo "report: $(abspath $(DEMO_DIR))/results/report.html"

bench: deps
	$(BIN)/python bench/ratios.py
	$(BIN)/python bench/theory.py
	$(BIN)/python bench/dump_read.py
	$(BIN)/python bench/dump_read.py --gzip
	$(BIN)/python bench/dump_read.py --vtk
	$(BIN)/python bench/run_overhead.py
	$(BIN)/python bench/tribometer.py

# GrainLearning 2.0.5 declares numpy<2 and is GPLv2: never a dependency of the project (docs/calibration.md), only
# installed here, without its dependencies, beside numpy 2, to rerun the comparison that chose cma
GL_VENV ?= .venv-gl
$(GL_VENV)/.installed:
	@[ -x $(GL_VENV)/bin/python ] || $(PYTHON) -m venv $(GL_VENV)
	$(GL_VENV)/bin/python -m pip install -q "numpy>=2" scipy pandas "cma>=4.0,<5" "scikit-learn>=1.6,<2"
	$(GL_VENV)/bin/python -m pip install -q --no-deps grainlearning==2.0.5
	@touch $@

calibration-samplers: $(GL_VENV)/.installed
	OPENBLAS_NUM_THREADS=1 nice -n 5 $(GL_VENV)/bin/python bench/calibration/compare.py

clean:
	rm -rf $(VENV) $(GL_VENV) $(DEMO_DIR) $(DEMO_DIR).toml build *.egg-info
