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

# Re-installs only when the project's dependencies change; safe to run again and again.
$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

# The curriculum as far as it goes (hop, then flip: 2,000 trials each), about 75 s on 2 cores.
learn: install
	$(BIN)/acrocur learn $(RUN) --morphology C1 --skills hop,flip --trials 4000 --seed 1

test: install
	$(BIN)/python -m pytest -q

lint: install
	$(BIN)/ruff check acrocur tests scripts
	$(BIN)/ruff format --check acrocur tests scripts

clean:
	rm -rf $(VENV) .pytest_cache
