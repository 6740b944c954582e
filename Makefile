# Two commands for a new user: `make demo` and `make test`. Everything they need is installed
# here from the project's own files into .venv; only Rust, Python 3 and a C compiler must exist
# beforehand.
PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
EXTRAS := test,docs,sweep,mujoco,gym,px4,viewers
# .venv holds one build of the extension: the release one users run (codegen-units 1, LTO), or
# the one the tests import, in the dev profile that `cargo test` and the C test build too, so
# that `make test` compiles the workspace once. Each stamp says which one is there.
STAMP      := $(VENV)/.installed
TEST_STAMP := $(VENV)/.installed-test
TOOLS      := $(VENV)/.tools
DEPS       := $(VENV)/.deps
SOURCES    := pyproject.toml Cargo.toml $(shell find crates python -name '*.rs' -o -name '*.py' -o -name Cargo.toml)

# A CI run builds once from nothing: incremental compilation's bookkeeping only costs it time.
ifeq ($(CI),true)
export CARGO_INCREMENTAL := 0
endif

.PHONY: demo test check format clippy header rustdoc test-rust test-c c-install c-package test-python test-quick bench install clean docs browser

$(PY):
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip

# What lint needs, without building anything of the project's.
$(TOOLS): $(PY)
	$(PY) -m pip install --quiet "maturin>=1.7,<2" "ruff>=0.6"
	touch $@

# The Python packages the package and its extras need (pyproject.toml), without the package:
# `make test` installs them while cargo builds.
$(DEPS): $(TOOLS) pyproject.toml
	$(PY) -c 'import tomllib; p = tomllib.load(open("pyproject.toml", "rb"))["project"]; \
		print("\n".join(p["dependencies"] + [d for e in "$(EXTRAS)".split(",") for d in p["optional-dependencies"][e]]))' \
		> $(VENV)/requirements.txt
	$(PY) -m pip install --quiet -r $(VENV)/requirements.txt
	touch $@

# Rebuilt whenever the Rust or Python sources or the packaging change.
$(STAMP): $(DEPS) $(SOURCES)
	VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop --quiet --release --extras $(EXTRAS)
	rm -f $(TEST_STAMP)
	touch $@

# Built with the tests' compiler (LINT below), or the core would compile a second time.
$(TEST_STAMP): $(DEPS) $(SOURCES)
	$(LINT) VIRTUAL_ENV=$(abspath $(VENV)) $(VENV)/bin/maturin develop --quiet --profile dev --extras $(EXTRAS)
	rm -f $(STAMP)
	touch $@

install: $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/dqmr paper --out out/paper

# Every test on one build: the format check, then the Rust tests, built by clippy's compiler (LINT
# below), which lints as it compiles, and the API documentation on their build's proc macros.
# The Python packages install meanwhile, and the header check builds in its own target directory
# (cbindgen shares nothing with the core); their logs (.venv/deps.log, target/header.log) are
# shown if they fail. Once they are in, the C test (it builds with CMake, a test package) runs
# beside the extension's build for the Python tests.
test: $(TOOLS)
	@mkdir -p target; \
	$(MAKE) --no-print-directory $(DEPS) > $(VENV)/deps.log 2>&1 & deps=$$!; \
	$(MAKE) --no-print-directory header > target/header.log 2>&1 & header=$$!; \
	$(MAKE) --no-print-directory browser > target/browser.log 2>&1 & browser=$$!; \
	$(MAKE) --no-print-directory format test-rust rustdoc; failed=$$?; \
	for job in "$$deps $(VENV)/deps.log" "$$header target/header.log" "$$browser target/browser.log"; do \
		set -- $$job; wait $$1 || { cat $$2; failed=1; }; \
	done; \
	[ $$failed -eq 0 ] && $(MAKE) --no-print-directory -j2 --output-sync=target test-c $(TEST_STAMP) && \
	$(MAKE) --no-print-directory test-python

# The habits that keep the code readable: one format (rustfmt.toml, [tool.ruff]) and no lint.
# `make check` lints without building: clippy in check mode, its own build of every dependency.
check: format clippy

format: $(TOOLS)
	cargo fmt --all -- --check
	$(VENV)/bin/ruff check python tests benches tools
	$(VENV)/bin/ruff format --check python tests benches tools

clippy:
	cargo clippy --workspace --all-targets -- -D warnings

# `make test` lints the workspace's crates inside its builds: clippy-driver is rustc with clippy's
# lints (what `cargo clippy` runs as the workspace's compiler; CLIPPY_ARGS carries `-D warnings`),
# so the dependencies compile once, not a second time in check mode for `cargo clippy` alone
# (BENCHMARKS.md, "The test loop").
LINT := RUSTC_WORKSPACE_WRAPPER=clippy-driver CLIPPY_ARGS=-Dwarnings

# The tests' build, in the dev profile the extension is built in too (one build of the core for
# both), with the measuring tools (dqmr-tools: their benches run once each); dqmr-header (`make
# header` runs it) holds no tests.
CARGO_TEST := $(LINT) cargo test --profile dev --workspace --exclude dqmr-header

test-rust:
	$(CARGO_TEST)

# crates/dqmr-ffi/include/dqmr.h is what cbindgen makes of the C ABI (tools/header). It parses one
# file: unoptimised, cbindgen and what it needs build in 26 s of CPU instead of 55.
header:
	$(LINT) CARGO_TARGET_DIR=target/header CARGO_PROFILE_DEV_OPT_LEVEL=0 cargo run --quiet -p dqmr-header

# The core's API documentation (the site's rust/), failing on a warning such as a broken link. It
# reads the dependencies' metadata, which the tests' build does not make: after that build, whose
# proc macros it shares, 33 s of wall time from a fresh clone; in a directory of its own beside it,
# 47 s more (BENCHMARKS.md, "The test loop").
rustdoc:
	RUSTDOCFLAGS="-D warnings" cargo doc --quiet --no-deps -p dqmr

# The C library as users install it (docs/embedded.md), under PREFIX: include/dqmr.h,
# lib/libdqmr_ffi.a without its debug info, lib/pkgconfig/dqmr.pc and lib/cmake/dqmr (the
# imported target dqmr::dqmr). `make c-install PREFIX=...` builds the release library first;
# `c-package` installs the library found in C_LIB_DIR.
PREFIX    ?= /usr/local
C_LIB_DIR ?= target/release
STRIP     ?= strip
VERSION   := $(shell sed -n 's/^version = "\(.*\)"/\1/p' Cargo.toml | head -1)

c-install:
	cargo build --release -p dqmr-ffi
	$(MAKE) --no-print-directory c-package

c-package:
	install -d $(PREFIX)/include $(PREFIX)/lib/pkgconfig $(PREFIX)/lib/cmake/dqmr
	install -m 644 crates/dqmr-ffi/include/dqmr.h $(PREFIX)/include/
	install -m 644 $(C_LIB_DIR)/libdqmr_ffi.a $(PREFIX)/lib/
	$(STRIP) --strip-debug $(PREFIX)/lib/libdqmr_ffi.a
	sed -e 's|@PREFIX@|$(abspath $(PREFIX))|' -e 's|@VERSION@|$(VERSION)|' crates/dqmr-ffi/pkg/dqmr.pc.in > $(PREFIX)/lib/pkgconfig/dqmr.pc
	for f in dqmrConfig dqmrConfigVersion; do \
		sed 's|@VERSION@|$(VERSION)|' crates/dqmr-ffi/pkg/$$f.cmake.in > $(PREFIX)/lib/cmake/dqmr/$$f.cmake; \
	done

# The C ABI (crates/dqmr-ffi, docs/embedded.md): the paper's experiment flown from C through
# include/dqmr.h, each controller's commands checked against the Rust flight's step for step,
# built against the tests' library packaged as users install it: with pkg-config, then again
# with CMake's find_package (a shorter flight).
# The paper's recovery term chatters at the rotor limits after the hold, where the rounding of
# the C API's state grows to a millimetre before it settles: its closed loop gets a centimetre.
CC ?= cc
C_FLIGHT := target/c/paper_flight
C_PREFIX := target/c/prefix

# The library is the tests' build of dqmr-ffi's staticlib, found in cargo's report of that build:
# `cargo build -p dqmr-ffi` would resolve other features and compile the core again.
test-c: $(DEPS)
	mkdir -p target/c
	lib=$$($(CARGO_TEST) --quiet --no-run --message-format=json | $(PY) -c 'import json, sys; \
		print(next(f for m in map(json.loads, sys.stdin) if m.get("reason") == "compiler-artifact" \
		and m["target"]["name"] == "dqmr_ffi" for f in m["filenames"] if f.endswith(".a")))') && \
	$(MAKE) --no-print-directory c-package PREFIX=$(C_PREFIX) C_LIB_DIR=$$(dirname $$lib)
	export PKG_CONFIG_PATH=$(abspath $(C_PREFIX))/lib/pkgconfig; \
	$(CC) -std=c11 -O2 -Wall -Wextra -Werror $$(pkg-config --cflags dqmr) \
		-o $(C_FLIGHT) crates/dqmr-ffi/c/paper_flight.c $$(pkg-config --static --libs dqmr)
	$(C_FLIGHT) scenarios/paper.toml tracking pid regulation regulation-30 recovery recovery-optimal recovery-paper=1e-2 se3 se3-regulation
	{ $(VENV)/bin/cmake -S crates/dqmr-ffi/c -B target/c/cmake -DCMAKE_PREFIX_PATH=$(abspath $(C_PREFIX)) \
		-DCMAKE_C_FLAGS="-Wall -Wextra -Werror" && $(VENV)/bin/cmake --build target/c/cmake; } > target/c/cmake.log 2>&1 \
		|| { cat target/c/cmake.log; exit 1; }
	target/c/cmake/paper_flight scenarios/paper.toml regulation > target/c/cmake_flight.log && tail -1 target/c/cmake_flight.log

# On every core (pytest-xdist); the slowest tests carry the `slow` mark, and the run ends with the
# 15 slowest of this machine. The wheel's test (tests/test_install.py) packages the tests' build:
# with their compiler, or the core compiles again.
test-python: $(TEST_STAMP)
	$(LINT) $(PY) -m pytest -q -n auto --dist worksteal --durations=15

# The edit loop: the Rust tests and the Python tests but the slow ones.
test-quick: $(TEST_STAMP)
	$(CARGO_TEST)
	$(LINT) $(PY) -m pytest -q -n auto -m "not slow"

# The documentation site (mkdocs.yml) into target/site, offline: the pages, the references made
# from the code (the CLI's parser, the Python docstrings, rustdoc under rust/), the paper's
# figures flown for it; strict, so a warning or a broken link fails it. Not -q: mkdocs counts the
# warnings it logs, and -q logs none. Open it served: python3 -m http.server -d target/site.
docs: $(STAMP) rustdoc
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build
	rm -rf target/site/rust && cp -r target/doc target/site/rust

# A headless browser for the docs' test (tests/test_docs.py): Debian's chromium where it is
# missing and apt can install it (CI); elsewhere that test is skipped, saying why.
browser:
	@if command -v chromium > /dev/null 2>&1; then exit 0; \
	elif command -v apt-get > /dev/null 2>&1 && { $(APT) install chromium || { $(APT) update && $(APT) install chromium; }; }; then exit 0; \
	else echo "no chromium: the docs' browser test will be skipped"; fi
APT := DEBIAN_FRONTEND=noninteractive apt-get -y -qq

bench: $(STAMP)
	cargo bench -p dqmr-tools --bench core
	cargo bench -p dqmr-tools --bench boundary
	$(PY) benches/summary.py

clean:
	rm -rf $(VENV) target out
