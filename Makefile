# Every target creates .venv and installs the project into it when needed, so each works from a
# fresh clone with only Python 3.11, pip and gcc on the machine.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp

.PHONY: demo test bench lint clean replay-refs replay-check

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev,ray]'
	@# The planar casts' numba kernels compile once (about 11 s) into their cache here, not in
	@# the first run that uses them.
	$(BIN)/python -c 'from snakeform.sensors.kernels import kernel_module; kernel_module()'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/snakeform run scenarios/paper_two_rooms.yaml --followers 3 --out logs/demo.mcap --force
	$(BIN)/snakeform report logs/demo.mcap --out logs/demo-report --force
	@echo "Open logs/demo.mcap in Foxglove (File > Open local file), or see logs/demo-report/."

test: $(STAMP)
	$(BIN)/python -m pytest -n 2 --dist loadfile -q

# Regression by replay: record reference logs with the code before a change (make replay-refs,
# into build/replay-refs/; logs stay out of git), then replay them through the code after it:
# replay-check fails on any tick whose command differs from the logged one.
replay-refs: $(STAMP)
	$(BIN)/python tools/gen_replay_refs.py --out build/replay-refs --force

replay-check: $(STAMP)
	@test -f build/replay-refs/kinematic.mcap || $(BIN)/python tools/gen_replay_refs.py --out build/replay-refs
	@for m in kinematic dynamic; do \
	  $(BIN)/snakeform replay build/replay-refs/$$m.mcap --out build/replay-check/$$m --force \
	    || exit 1; \
	done

# The benchmarks also measure the peer simulator (benchmarks/bench_peers.py): its extra first.
$(VENV)/.peers-stamp: $(STAMP)
	$(BIN)/python -m pip install --quiet -e '.[dev,ray,peers]'
	touch $@

bench: $(VENV)/.peers-stamp
	$(BIN)/python benchmarks/run_all.py

lint: $(STAMP)
	$(BIN)/ruff check snakeform tests benchmarks tools
	$(BIN)/ruff format --check snakeform tests benchmarks tools

clean:
	rm -rf $(VENV) build *.egg-info .pytest_cache
