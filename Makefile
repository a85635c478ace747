# Two commands for a fresh clone (README): `make run` runs the main job, `make test` the tests.
# Each sets up what it still needs (virtual environment from pinned requirements, colcon build)
# and skips what is up to date.

PYTHON  ?= python3
VENV    := .venv
VPY     := $(VENV)/bin/python
STAMP   := $(VENV)/.installed
BUILT   := install/.built
PKG_FILES := $(wildcard src/*/package.xml src/*/setup.py src/*/setup.cfg src/*/config/*.yaml \
	src/*/CMakeLists.txt src/*/msg/*.msg src/*/urdf/*)
# Discovery stays on this host unless the user says otherwise (ROS 2 Jazzy setting).
export ROS_AUTOMATIC_DISCOVERY_RANGE ?= LOCALHOST
# The workspace environment, as `source install/setup.bash` gives it.
WS_ENV  := . $(VENV)/bin/activate && . install/setup.sh &&

.PHONY: run report campaign test lint format build venv lock clean
.DEFAULT_GOAL := run

# pip's output goes to $(VENV)/pip.log; on the terminal a line per 10 packages collected and
# the outcome (the first set-up takes about a minute, most of it pip).
PIP_PROGRESS := awk '{ print > "$(VENV)/pip.log" } \
	/^Collecting / { n++; if (n % 10 == 1) { printf "  pip: %d packages collected (%s)\n", n, $$2; fflush() } } \
	/^Installing collected packages/ { printf "  pip: installing %d packages\n", n; fflush() } \
	/^(Successfully installed|ERROR)/ { print "  pip: " substr($$0, 1, 95) (length($$0) > 95 ? "..." : "") }'

$(STAMP): requirements.txt constraints.txt
	@echo "make: setting up $(VENV): a virtual environment with the pinned dependencies (requirements.txt, constraints.txt)"
	$(PYTHON) -m venv $(VENV)
	@echo "make: pip install -r requirements.txt -c constraints.txt (log: $(VENV)/pip.log)"
	@rc=$$(mktemp); \
	{ $(VPY) -m pip install --disable-pip-version-check --progress-bar off \
		-r requirements.txt -c constraints.txt 2>&1; echo $$? > $$rc; } | $(PIP_PROGRESS); \
	code=$$(cat $$rc); rm -f $$rc; \
	if [ "$$code" != 0 ]; then echo "make: pip failed (exit $$code); see $(VENV)/pip.log"; fi; \
	exit $$code
	touch $@

venv: $(STAMP)

# --symlink-install: edits to Python sources take effect without a rebuild.  The interface
# packages (src/tf2_msgs, cmake) find ament_cmake and the rosidl generators in the venv.
$(BUILT): $(STAMP) $(PKG_FILES)
	@echo "make: colcon build --symlink-install: the workspace's packages into install/"
	. $(VENV)/bin/activate && AMENT_PREFIX_PATH=$$VIRTUAL_ENV$${AMENT_PREFIX_PATH:+:$$AMENT_PREFIX_PATH} \
		CMAKE_PREFIX_PATH=$$VIRTUAL_ENV$${CMAKE_PREFIX_PATH:+:$$CMAKE_PREFIX_PATH} \
		colcon --log-base log build --symlink-install \
		--base-paths src --build-base build --install-base install --event-handlers console_cohesion-
	touch $@

build: $(BUILT)

## Main job: the paper's scenario over ROS 2 (the recorder and the five graph nodes, by default
## in one graph_container process), recorded to bags/<run>/,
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

# Foxglove's own client library for the live bridge's tests (npm, pinned by its lock file).
NODE_CLIENT := test/foxglove_client/node_modules/.installed
$(NODE_CLIENT): test/foxglove_client/package.json test/foxglove_client/package-lock.json
	@echo "make: npm ci in test/foxglove_client (Foxglove's WebSocket client library, for the bridge's tests)"
	npm ci --prefix test/foxglove_client --no-audit --no-fund --loglevel=error
	touch $@

## Tests: unit, node and process tests (pytest, no launch_testing).
PYTEST_ARGS ?=
test: $(BUILT) $(NODE_CLIENT)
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
