# acrocur: `make learn` runs the main job, `make test` the tests; both set themselves up.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
RUN ?= runs/demo

.PHONY: install system learn test lint clean

install: system $(STAMP)

# EGL and Mesa for MuJoCo's offscreen renderer (videos); apt-installs what is missing.
system:
	scripts/install_system_packages.sh

# Re-installs only when the project's dependencies change; safe to run again and again. The
# constraints pin what shapes a trial's numbers, so a run here gives the trials README.md reports.
$(STAMP): pyproject.toml constraints.txt
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -c constraints.txt -e '.[test]'
	touch $(STAMP)

# The whole curriculum on C1 (hop, flip, hop-flip, hop-roll, acrobatics; 20,000 trials), 20-40
# minutes on 2 cores (README.md; more on a slower or busy machine); it prints the report at the end.
learn: install
	$(BIN)/acrocur learn $(RUN) --morphology C1 --seed 1

test: install
	$(BIN)/python -m pytest -q

lint: install
	$(BIN)/ruff check acrocur tests scripts
	$(BIN)/ruff format --check acrocur tests scripts

clean:
	rm -rf $(VENV) .pytest_cache
