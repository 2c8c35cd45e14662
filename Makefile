# flatrate — the two commands: `make demo` and `make test`. Both install what is missing
# (scripts/install-deps), build in Release (-O2) and run. See README.md.
BUILD_DIR ?= build
BUILD_TYPE ?= Release
CMAKE_FLAGS ?=
JOBS ?= $(shell nproc)
OUT_DIR ?= out
PYTHON := $(CURDIR)/.venv/bin/python

.PHONY: all deps configure build demo test ctest pytest bench sanitize clean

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

demo: build
	BUILD_DIR=$(BUILD_DIR) OUT_DIR=$(OUT_DIR) PYTHON=$(PYTHON) scripts/demo

bench: deps
	$(MAKE) --no-print-directory configure CMAKE_FLAGS="$(CMAKE_FLAGS) -DFLATRATE_BUILD_BENCH=ON"
	cmake --build $(BUILD_DIR) -j $(JOBS)
	BUILD_DIR=$(BUILD_DIR) scripts/bench

# The same tests under AddressSanitizer and UndefinedBehaviorSanitizer, in their own build.
sanitize: deps
	$(MAKE) --no-print-directory configure BUILD_DIR=build-sanitize \
	  CMAKE_FLAGS="$(CMAKE_FLAGS) -DFLATRATE_SANITIZE=address,undefined"
	cmake --build build-sanitize -j $(JOBS)
	LSAN_OPTIONS="$${LSAN_OPTIONS:+$$LSAN_OPTIONS:}suppressions=$(CURDIR)/tests/lsan.supp" \
	  $(MAKE) --no-print-directory ctest BUILD_DIR=build-sanitize

clean:
	rm -rf $(BUILD_DIR) build-sanitize $(OUT_DIR)
