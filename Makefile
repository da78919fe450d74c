# Two commands: `make` (build the FMU, run the paper's manoeuvres, validate,
# write the report) and `make test` (every Rust and Python test).
# Both install what they need: a .venv with pinned requirements, Cargo.lock.

PYTHON3 ?= python3
VENV    := .venv
PY      := $(VENV)/bin/python
CARGO   ?= cargo
FMU     := dist/TrackedVehicle.fmu
OUT     := out

.PHONY: all fmu venv manoeuvres report borealtc experiments test sysdeps test-rust test-python sanitize conformance-long bench clean

all: fmu venv manoeuvres report borealtc

# --- the FMU ---------------------------------------------------------------
# The packager builds the release cdylib and zips it with the generated
# modelDescription.xml and documentation.
fmu: $(FMU)
$(FMU): Cargo.toml Cargo.lock $(shell find fmu modelDescription tools -name '*.rs' -o -name Cargo.toml -o -name '*.html')
	$(CARGO) run --locked -q -p fmu-tools --bin package-fmu -- --out $(FMU)

# --- Python environment ----------------------------------------------------
venv: $(VENV)/.stamp
$(VENV)/.stamp: requirements.txt harness/pyproject.toml
	test -x $(PY) || $(PYTHON3) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install -q --disable-pip-version-check --no-deps -e harness
	touch $@

# --- the main job ----------------------------------------------------------
manoeuvres: $(FMU) venv
	$(PY) -m tvharness manoeuvres --fmu $(FMU) --out $(OUT)/manoeuvres

report: $(FMU) venv
	$(PY) -m tvharness validate experiments --fmu $(FMU) --out $(OUT)/report

# The two real BorealTC runs, when ../shared/data/borealtc is there (report only).
BOREALTC ?= ../shared/data/borealtc
borealtc: $(FMU) venv
	@if [ -d "$(BOREALTC)/ASPHALT" ]; then \
	  $(PY) -m tvharness borealtc --data $(BOREALTC) --fmu $(FMU) --out $(OUT)/borealtc; \
	else echo "borealtc: no data at $(BOREALTC), skipped"; fi

# Re-generate the shipped synthetic experiments (deterministic, seeded).
experiments: $(FMU) venv
	$(PY) -m tvharness generate --fmu $(FMU) --out experiments

# --- tests -----------------------------------------------------------------
test: sysdeps test-rust test-python sanitize

# System packages the tests need: libclang (bindgen in the `fmi` crate, the
# third-party Rust importer) and valgrind (memcheck of the C API). Installed
# from Debian's packages when missing and we are root; otherwise a clear error.
# chromium (headless: report.html rendered at 1280 px) likewise, but optional:
# when it cannot be installed, that one test is skipped with a visible message.
sysdeps:
	@if ! command -v chromium >/dev/null; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing chromium"; apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null \
	      || echo "note: chromium could not be installed: the report's browser test will be skipped"; \
	  else echo "note: no chromium (e.g. sudo apt-get install chromium): the report's browser test will be skipped"; fi; \
	fi
	@need=""; \
	ls /usr/lib/llvm-*/lib/libclang.so* /usr/lib/*/libclang*.so* >/dev/null 2>&1 || need="libclang-dev"; \
	command -v valgrind >/dev/null || need="$$need valgrind"; \
	if [ -n "$$need" ]; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    echo "installing $$need"; apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$need >/dev/null; \
	  else echo "error: make test needs: $$need (e.g. sudo apt-get install $$need)" >&2; exit 1; fi; \
	fi

test-rust: $(FMU)
	TV_FMU=$(abspath $(FMU)) $(CARGO) test --locked --workspace

# valgrind memcheck of the exported C functions (fuzzed sequences, cycles): ~1 min.
sanitize: $(FMU)
	tests/sanitize/valgrind.sh

# The long conformance campaign (not in CI): fresh seeds, 20k fuzz cases,
# 100k lifetime cycles, valgrind on more cases, AddressSanitizer (nightly).
conformance-long: $(FMU) venv
	TV_FUZZ_RANDOM=1 TV_FUZZ_CASES=20000 TV_ENVELOPE_CASES=500 TV_CYCLES=100000 TV_FMU=$(abspath $(FMU)) \
	  $(CARGO) test --locked --release -p tracked_vehicle --test 'conformance_*' -- --nocapture
	TV_LIFETIME_CYCLES=100000 TV_THREAD_STEPS=4000 TV_FMU=$(abspath $(FMU)) $(PY) -m pytest -q -s \
	  tests/test_conformance_importers.py tests/test_lifetime_cycles.py tests/test_threads_concurrent.py
	TV_FUZZ_RANDOM=1 TV_HARNESS_FUZZ_EXAMPLES=5000 TV_FMU=$(abspath $(FMU)) $(PY) -m pytest -q \
	  harness/tests/test_harness_fuzz_inputs.py harness/tests/test_harness_fuzz_reconstruction.py
	TV_FUZZ_CASES=500 TV_CYCLES=2000 tests/sanitize/valgrind.sh
	tests/sanitize/asan.sh

test-python: $(FMU) venv
	TV_FMU=$(abspath $(FMU)) $(PY) -m pytest -q -rs tests harness/tests

bench: $(FMU) venv
	$(CARGO) bench --locked -p tracked_vehicle
	$(PY) -m tvharness bench --fmu $(FMU) --out docs/benchmarks.md

clean:
	rm -rf target dist $(OUT)
