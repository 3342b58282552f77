# Thin wrapper over deploy/install-deps.sh, CMake presets and CTest.
# Every target does its own setup, so any of them works as the first command on a
# fresh Debian 12 machine (as root).
SHELL := /bin/bash
JOBS ?= $(shell nproc)
FUZZ_SECONDS ?= 300        # per target, `make fuzz`
CHECK_FUZZ_SECONDS ?= 20   # per target, inside `make check`
CHECK_FUZZ_SEED ?= 1       # `make check` fuzzes reproducibly; `make fuzz` explores afresh

# ccache (installed by install-deps.sh) keyed relative to the checkout, so a second clone
# on the same machine reuses the first one's objects.
export CCACHE_BASEDIR := $(CURDIR)
export CCACHE_NOHASHDIR := true

.PHONY: all deps configure build test check check-asan check-tsan check-fuzz bench fuzz demo clean

all: build

deps:
	./deploy/install-deps.sh
	@# The browser test's driver (playwright-core, pinned in package-lock.json); Chromium
	@# itself is Debian's, installed above.
	[ -d node_modules/playwright-core ] || npm ci --no-audit --no-fund

configure: deps
	cmake --preset release

build: configure
	cmake --build --preset release -j $(JOBS)

test: build
	ctest --preset release

check-asan: deps
	cmake --preset debug-asan
	cmake --build --preset debug-asan -j $(JOBS)
	ctest --preset debug-asan

check-tsan: deps
	cmake --preset tsan
	cmake --build --preset tsan -j $(JOBS)
	setarch "$$(uname -m)" -R ctest --preset tsan

fuzz-build: deps
	cmake --preset fuzz
	cmake --build --preset fuzz -j $(JOBS)

check-fuzz: fuzz-build
	FUZZ_SEED=$(CHECK_FUZZ_SEED) ./tests/run_fuzzers.sh build/fuzz $(CHECK_FUZZ_SECONDS)

# make check: every unit and integration test in the release preset, then the parser and
# threading tests again under ASan+UBSan and TSan, then each fuzzer for a bounded time.
check: test check-asan check-tsan check-fuzz
	@echo "make check: all stages passed"

bench: build
	./bench/run_all.sh build/release

fuzz: fuzz-build
	./tests/run_fuzzers.sh build/fuzz $(FUZZ_SECONDS)

# make demo: the empty pool, a 3-node networked session take of the simulated swimmer
# (namespaces as root, loopback otherwise), `swimcap-process run` on it and a summary
# against the simulator's ground truth. Builds only what the demo runs.
DEMO_TARGETS := swimcap-client swimcap-server swimcapctl swimcap-process
demo: configure
	cmake --build --preset release -j $(JOBS) --target $(DEMO_TARGETS)
	./deploy/demo/demo.sh build/release

clean:
	rm -rf build

# h11-deploy: Debian package of everything built (cmake/SwimcapInstall.cmake):
# build/release/swimcap_<version>_<arch>.deb
.PHONY: package
package: build
	cd build/release && cpack -G DEB

# h-console: the operator console on a live session (server + 3 nodes x 2 simulated pool
# cameras on loopback); prints the URL and the login token, runs until Ctrl-C.
# DEMO_CONSOLE_HEADLESS=SECONDS: a bounded take with screenshots (build/demo/console.png).
.PHONY: demo-console
demo-console: build
	./deploy/demo/console_demo.sh build/release

# h-chaos: the fault matrix (tests/chaos/chaos.py --mode long: 20 client kills, link down
# 5 s and 60 s, server kill, disk full, GigE camera loss, clock step/drift, slow disk) and
# the hostile-LAN checks, as root; the table goes to build/release/chaos-long.md. Their
# short versions are CTest tests (chaos/short, chaos/security), so `make check` runs them.
# make soak: a 3-node session taking takes for SOAK_MINUTES (30), failing on an upward
# trend of RSS, fds or threads of any daemon; `make check` runs the short soak (CTest
# soak/short, about 75 s: exact frame accounting, no fd/thread leak, server RSS bound).
SOAK_MINUTES ?= 30
.PHONY: chaos soak
chaos: build
	python3 tests/chaos/chaos.py --mode long --build build/release \
	  --json build/release/chaos-long.json --markdown build/release/chaos-long.md
	python3 tests/chaos/security.py --build build/release

soak: build
	SOAK_MINUTES=$(SOAK_MINUTES) python3 tests/soak/soak.py --build build/release \
	  --csv build/release/soak.csv --json build/release/soak.json
