# Two commands for a new user: `make demo` and `make test`. Everything they need is installed
# here from the project's own files into .venv; only Rust, Python 3 and a C compiler must exist
# beforehand.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

.PHONY: demo test lint test-rust test-c test-python bench install clean

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# Rebuilt whenever the Rust or Python sources or the packaging change.
$(STAMP): $(PY) pyproject.toml Cargo.toml $(shell find crates python -name '*.rs' -o -name '*.py' -o -name Cargo.toml)
	$(PY) -m pip install --quiet "maturin>=1.7,<2"
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop --quiet --release --extras test,sweep,mujoco,gym,px4,viewers
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/dqmr paper --out out/paper

test: lint test-rust test-c test-python

# The habits that keep the code readable: one format (rustfmt.toml, [tool.ruff]) and no lint.
lint: $(STAMP)
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(VENV)/bin/ruff check python tests benches
	$(VENV)/bin/ruff format --check python tests benches

test-rust:
	cargo test --workspace

# The C ABI (crates/dqmr-ffi, docs/embedded.md): the paper's experiment flown from C through
# include/dqmr.h, each controller's commands checked against the Rust flight's step for step.
# The paper's recovery term chatters at the rotor limits after the hold, where the rounding of
# the C API's state grows to a millimetre before it settles: its closed loop gets a centimetre.
CC ?= cc
C_FLIGHT := target/c/paper_flight

test-c:
	cargo build --quiet --release -p dqmr-ffi
	mkdir -p target/c
	$(CC) -std=c11 -O2 -Wall -Wextra -Werror -Icrates/dqmr-ffi/include \
		-o $(C_FLIGHT) crates/dqmr-ffi/c/paper_flight.c target/release/libdqmr_ffi.a -lm -lpthread -ldl
	$(C_FLIGHT) scenarios/paper.toml tracking pid regulation regulation-30 recovery recovery-optimal recovery-paper=1e-2

test-python: $(STAMP)
	$(PY) -m pytest -q

bench: $(STAMP)
	cargo bench -p dqmr --bench core
	cargo bench -p dqmr-ffi --bench boundary
	$(PY) benches/summary.py

clean:
	rm -rf $(VENV) target out
