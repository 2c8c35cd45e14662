# flatrate — the two commands: `make demo` and `make test`. Both install what is missing
# (scripts/install-deps), build in Release (-O2) and run. See README.md.
BUILD_DIR ?= build
BUILD_TYPE ?= Release
CMAKE_FLAGS ?=
JOBS ?= $(shell nproc)
OUT_DIR ?= out
FW_BUILD_DIR ?= build-fw
PYTHON := $(CURDIR)/.venv/bin/python

.PHONY: all deps configure build demo test ctest pytest wheel-check bench sanitize fuzz firmware-check clean

all: build

deps:
	scripts/install-deps

configure:
	cmake -S . -B $(BUILD_DIR) -G Ninja -DCMAKE_BUILD_TYPE=$(BUILD_TYPE) $(CMAKE_FLAGS)

build: deps configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

# ctest exits non-zero when a test fails and (--no-tests=error) when no test ran.
ctest:
	cd $(BUILD_DIR) && ctest --output-on-failure --no-tests=error -j $(JOBS)

# pytest exits 5 when it collected no test: that counts as a failure here too.
pytest:
	FLATRATE_C_LIB=$(CURDIR)/$(BUILD_DIR)/src/libflatrate_c.so FLATRATE_BUILD_DIR=$(CURDIR)/$(BUILD_DIR) \
	  $(PYTHON) -m pytest -q tests/python

test: build
	$(MAKE) --no-print-directory ctest
	$(MAKE) --no-print-directory pytest

# The Python package as a user installs it (docs/python.md): the wheel built from $(BUILD_DIR)
# (nothing recompiled; fails if anything is), installed into a fresh venv and run from an empty
# folder with a clean environment. About 35 s after `make build` (numpy and Dask from the index).
wheel-check:
	BUILD_DIR=$(BUILD_DIR) scripts/wheel-check

demo: build
	BUILD_DIR=$(BUILD_DIR) OUT_DIR=$(OUT_DIR) PYTHON=$(PYTHON) scripts/demo

bench: deps
	$(MAKE) --no-print-directory configure CMAKE_FLAGS="$(CMAKE_FLAGS) -DFLATRATE_BUILD_BENCH=ON"
	cmake --build $(BUILD_DIR) -j $(JOBS)
	BUILD_DIR=$(BUILD_DIR) scripts/bench

# The onboard stack cross-compiled for a Cortex-M4F and run in qemu on recorded flights, compared
# tick for tick with the same program built for the host, plus the static checks of the linked
# program and the table of sizes and instruction counts (scripts/firmware-check, docs/embedded.md).
# Needs no project build. Non-zero on disagreement or a forbidden symbol (FW_STRICT=1: also on a
# missed size/stack/cost target).
firmware-check:
	FW_BUILD_DIR=$(FW_BUILD_DIR) scripts/firmware-check

# The same tests under AddressSanitizer and UndefinedBehaviorSanitizer, in their own build.
# SANITIZE_AREAS: only these test areas (tests/<area>, comma-separated), e.g. the ones that
# read outside input, as CI does (.ci/run); all when empty.
SANITIZE_AREAS ?=
sanitize: deps
	$(MAKE) --no-print-directory configure BUILD_DIR=build-sanitize \
	  CMAKE_FLAGS="$(CMAKE_FLAGS) -DFLATRATE_SANITIZE=address,undefined -DFLATRATE_TEST_AREAS=$(SANITIZE_AREAS)"
	cmake --build build-sanitize -j $(JOBS)
	LSAN_OPTIONS="$${LSAN_OPTIONS:+$$LSAN_OPTIONS:}suppressions=$(CURDIR)/tests/lsan.supp" \
	  $(MAKE) --no-print-directory ctest BUILD_DIR=build-sanitize

# libFuzzer (clang, ASan + UBSan) on each target for FUZZ_SECONDS, in its own build
# (build-fuzz); not part of `make test`. New inputs go to build-fuzz/corpus/<target>,
# seeds are read from tests/fuzz/corpus/<target>, and a crash is saved there as crash-*
# so that ctest replays it from then on (commit it with the fix). tests/fuzz/CMakeLists.txt.
FUZZ_SECONDS ?= 600
FUZZ_TARGETS ?= waypoints urdf c_api autopilot lcm
FUZZ_FLAGS := -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined -Wno-unknown-warning-option
fuzz: deps
	cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DCMAKE_C_COMPILER=clang \
	  -DCMAKE_CXX_COMPILER=clang++ -DFLATRATE_BUILD_PLANT=OFF -DFLATRATE_BUILD_FUZZ=ON \
	  "-DCMAKE_C_FLAGS=$(FUZZ_FLAGS)" "-DCMAKE_CXX_FLAGS=$(FUZZ_FLAGS)" $(CMAKE_FLAGS)
	cmake --build build-fuzz -j $(JOBS) --target $(addprefix fuzz_,$(FUZZ_TARGETS))
	@for t in $(FUZZ_TARGETS); do \
	  mkdir -p build-fuzz/corpus/$$t; \
	  echo "fuzz: $$t for $(FUZZ_SECONDS) s (log build-fuzz/fuzz_$$t.log)"; \
	  UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1 build-fuzz/tests/fuzz/fuzz_$$t build-fuzz/corpus/$$t \
	    tests/fuzz/corpus/$$t -max_total_time=$(FUZZ_SECONDS) -print_final_stats=1 \
	    -artifact_prefix=$(CURDIR)/tests/fuzz/corpus/$$t/crash- > build-fuzz/fuzz_$$t.log 2>&1 \
	    || { tail -n 40 build-fuzz/fuzz_$$t.log; echo "fuzz: $$t FAILED (input saved in tests/fuzz/corpus/$$t/)"; exit 1; }; \
	  grep -E "^#[0-9]+[[:space:]]+DONE" build-fuzz/fuzz_$$t.log; grep -E "stat::(number_of_executed_units|average_exec_per_sec)" build-fuzz/fuzz_$$t.log; \
	done

clean:
	rm -rf $(BUILD_DIR) build-sanitize $(FW_BUILD_DIR) $(OUT_DIR)
