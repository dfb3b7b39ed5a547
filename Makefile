# Set-up and entry points. Everything installs into .venv from PyPI (drake comes from PyPI as `drake`).
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
OUT ?= out

.PHONY: reproduce test bench endurance studies lint clean check-browser

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(VENV)/.installed: pyproject.toml | $(BIN)/python
	$(BIN)/python -m pip install --quiet -e .
	touch $@

$(VENV)/.installed-test: pyproject.toml $(VENV)/.installed
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $@

reproduce: $(VENV)/.installed
	$(BIN)/rrc-drake reproduce --out $(OUT)

test: $(VENV)/.installed-test
	$(BIN)/ruff check .
	$(BIN)/python -m pytest

bench: $(VENV)/.installed
	$(BIN)/rrc-drake bench --out $(OUT)

endurance: $(VENV)/.installed
	$(BIN)/python -m rrc_drake.endurance --duration 600 3600 --out $(OUT)

# Parameter studies on dask.distributed (rrc_drake/sweep, examples/sweeps/): resumable, rerun to continue.
STUDIES := robustness robustness_after_0.5s maps rho baselines
studies: $(VENV)/.installed
	@# Exit 3 (a run diverged) is a finding of a study (e.g. WP on a plant with less damping), not a failure.
	@for s in $(STUDIES); do \
		$(BIN)/python -m rrc_drake.sweep examples/sweeps/$$s.yaml --out $(OUT)/studies/$$s; \
		rc=$$?; [ $$rc -eq 0 -o $$rc -eq 3 ] || exit $$rc; \
	done
	$(BIN)/python -m rrc_drake.baseline_study $(OUT)/studies/baselines

# Not part of `make test`: renders every animation of $(OUT)/animations (written first by
# `rrc-drake reproduce --animate --force` if there are none) in headless Chromium and saves a screenshot
# next to each HTML file. CHROMIUM=/path/to/chromium if it is not on the PATH.
check-browser: $(VENV)/.installed
	$(BIN)/python examples/check_browser.py --out $(OUT)

lint: $(VENV)/.installed-test
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

clean:
	rm -rf $(VENV) $(OUT) .pytest_cache .ruff_cache
