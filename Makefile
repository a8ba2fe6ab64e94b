# paperwrap: `make run` runs the main job on the simulated cell, `make test` runs the tests.
# Both set up .venv first when it is missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.paperwrap-installed
export MUJOCO_GL ?= egl
export PYOPENGL_PLATFORM ?= egl

.PHONY: setup run test lint bench clean

setup: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip==24.3.1
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	# MediaPipe's HandLandmarker bundle, zipped from the mediapipe==0.10.21 wheel's models.
	$(BIN)/python scripts/build_hand_bundle.py
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/paperwrap wrap --allow-stale --out runs/wrap
	$(BIN)/paperwrap demo --out runs/demo
	$(BIN)/paperwrap plan --out runs/plan

test: $(STAMP)
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/python -m pytest -n 2 --dist loadgroup -q

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks scripts
	$(BIN)/ruff format --check src tests benchmarks scripts

bench: $(STAMP)
	$(BIN)/python benchmarks/sim_speed.py

clean:
	rm -rf $(VENV) runs .pytest_cache .ruff_cache
