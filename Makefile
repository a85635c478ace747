# Two commands for a fresh clone (README): `make run` runs the main job, `make test` the tests.
# Each sets up what it still needs (virtual environment from pinned requirements, colcon build)
# and skips what is up to date.

PYTHON  ?= python3
VENV    := .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
BUILT   := install/.built
PKG_FILES := $(wildcard src/*/package.xml src/*/setup.py src/*/setup.cfg src/*/config/*.yaml)
# Discovery stays on this host unless the user says otherwise (ROS 2 Jazzy setting).
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
# The workspace environment, as `source install/setup.bash` gives it.
WS_ENV  := . $(VENV)/bin/activate && . install/setup.sh &&

.PHONY: run report campaign test lint format build venv lock clean
.DEFAULT_GOAL := run

$(STAMP): requirements.txt constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(VPY) -m pip install --quiet --disable-pip-version-check -r requirements.txt -c constraints.txt
	touch $@

venv: $(STAMP)

# --symlink-install: edits to Python sources take effect without a rebuild.
$(BUILT): $(STAMP) $(PKG_FILES)
	. $(VENV)/bin/activate && colcon --log-base log build --symlink-install \
		--base-paths src --build-base build --install-base install --event-handlers console_cohesion-
	touch $@

build: $(BUILT)

## Main job: the paper's scenario over ROS 2 (five node processes), recorded to bags/<run>/,
## then analysed into results/<run>/.  Options: make run RUN_ARGS="--mode ctc_nn --timing realtime"
RUN_ARGS ?=
run: $(BUILT)
	$(WS_ENV) python -m ftc_bringup.run_scenario $(RUN_ARGS)

## The paper's scenario headless in each mode (ctc, ctc_nn, ftc): report and figures.
report: $(BUILT)
	$(WS_ENV) python -m ftc_analysis.paper $(RUN_ARGS)

## FDI campaign over a scenario set on Dask (local cluster on all cores; SCHEDULER=tcp://...
## for an existing one): results/campaign/<SET>/.  make campaign SET=standard
SET ?= smoke
CAMPAIGN_ARGS ?=
campaign: $(BUILT)
	$(WS_ENV) python -m ftc_campaign run $(SET) $(if $(SCHEDULER),--scheduler $(SCHEDULER)) $(CAMPAIGN_ARGS)

## Tests: unit, node and process tests (pytest, no launch_testing).
PYTEST_ARGS ?=
test: $(BUILT)
	$(WS_ENV) python -m pytest $(PYTEST_ARGS)

## Lint and format check (ruff: pyflakes, pycodestyle, isort, bugbear; pyproject.toml).
lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

## Format the tree in place.
format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

## Re-pin the transitive dependencies after changing requirements.txt.
lock: $(STAMP)
	{ echo "# Full pinned set (pip freeze of a venv built from requirements.txt). Regenerate: make lock"; \
	  $(VPY) -m pip freeze --exclude-editable; } > constraints.txt

clean:
	rm -rf build install log
