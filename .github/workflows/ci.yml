# The repository's CI: a clean checkout runs .ci/run (make lint, then the README's test
# command; the Makefile sets up the pinned virtual environment and the colcon build itself).
name: ci
on:
  push:
  pull_request:
jobs:
  ci:
    runs-on: ubuntu-24.04
    timeout-minutes: 90
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"   # the interpreter the pinned wheels are resolved for
      - name: .ci/run
        run: .ci/run
