# Two commands: `make` (build the FMU, run the paper's manoeuvres, validate, calibrate on the shipped real runs,
# write the report) and `make test` (every Rust and Python test).
# Both install what they need: a .venv with pinned requirements, Cargo.lock.

PYTHON3 ?= python3
VENV    := .venv
PY      := $(VENV)/bin/python
CARGO   ?= cargo
FMU     := dist/TrackedVehicle.fmu
# The trivial FMU built from the same FMI layer (tests, the C-API benchmark).
FEEDTHROUGH := dist/Feedthrough.fmu
OUT     := out
RUST_SOURCES := Cargo.toml Cargo.lock $(shell find fmu fmi2 fmi2-description feedthrough modelDescription tools -name '*.rs' -o -name Cargo.toml -o -name '*.html')

.PHONY: all fmu venv manoeuvres report borealtc calibrate track experiments test sysdeps test-rust test-python sanitize conformance-long bench clean fmi-sim
.PHONY: fmu-win64 win64-toolchain win64-sysdeps test-win64 FORCE

all: fmu venv manoeuvres report borealtc calibrate track

# --- the FMU ---------------------------------------------------------------
# The packager builds the release cdylib and zips it with the generated
# modelDescription.xml and documentation. When the Windows toolchain is
# installed (`make win64-toolchain`), the FMU also gets binaries/win64, built
# here from the same sources (tools/win64/build-dll.sh). WIN64=no: linux64
# only; WIN64=yes: win64 required. $(FMU_PLATFORMS) records which platforms
# the FMU has, so that installing the toolchain rebuilds it.
WIN64         ?= auto
WIN64_DLL     := target/win64/x86_64-pc-windows-gnu/release/tracked_vehicle.dll
FMU_PLATFORMS := target/fmu-platforms

fmu: $(FMU) $(FEEDTHROUGH)
	@echo "fmu: $(FMU) has binaries for: $$(cat $(FMU_PLATFORMS))"
$(FMU): $(FMU_PLATFORMS) $(RUST_SOURCES)
	@if grep -q win64 $(FMU_PLATFORMS); then \
	  tools/win64/build-dll.sh && \
	  $(CARGO) run --locked -q -p fmu-tools --bin package-fmu -- --references --out $(FMU) --binary win64=$(WIN64_DLL); \
	else \
	  $(CARGO) run --locked -q -p fmu-tools --bin package-fmu -- --references --out $(FMU) && \
	  echo "fmu: linux64 only ($(if $(filter no,$(WIN64)),WIN64=no,no Windows toolchain: \`make fmu-win64\` installs it and adds win64))"; \
	fi
$(FMU_PLATFORMS): FORCE
	@mkdir -p $(@D); p=linux64; \
	case "$(WIN64)" in \
	  no) ;; \
	  yes) tools/win64/install-toolchain.sh --check >&2 || { echo "WIN64=yes: run make win64-toolchain" >&2; exit 1; }; \
	       p="linux64 win64" ;; \
	  *) if tools/win64/install-toolchain.sh --check >/dev/null; then p="linux64 win64"; fi ;; \
	esac; \
	[ "$$(cat $@ 2>/dev/null)" = "$$p" ] || echo "$$p" > $@
FORCE:

# The trivial FMU (linux64): the Rust tests and the C-API benchmark.
$(FEEDTHROUGH): $(RUST_SOURCES)
	$(CARGO) run --locked -q -p fmu-tools --bin package-fmu -- --model Feedthrough --out $(FEEDTHROUGH)

# dist/TrackedVehicle.fmu with binaries/linux64 and binaries/win64 (installs
# the Windows toolchain from Debian's packages first, as root).
fmu-win64: win64-toolchain
	@$(MAKE) --no-print-directory fmu WIN64=yes
win64-toolchain:
	tools/win64/install-toolchain.sh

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

# Calibration on real data (docs/calibrate.md): per terrain, the FMU's parameters fitted on
# the training runs of calibrations/<terrain>.toml (shipped BorealTC runs, data/borealtc) and
# scored with the kinematic baselines on its held-out runs; out/calibrate/<terrain>/ (params.toml,
# report.html) and the README's table, out/calibrate/table.md (about 3 min on 2 cores).
CALIBRATIONS := $(wildcard calibrations/*.toml)
calibrate: $(FMU) venv
	@for s in $(CALIBRATIONS); do \
	  t=$$(basename $$s .toml); echo "calibrate: $$t"; \
	  $(PY) -m tvharness calibrate $$s --fmu $(FMU) --out $(OUT)/calibrate/$$t --no-progress || exit $$?; \
	done
	$(PY) -m tvharness.calibrate.table $(OUT)/calibrate --out $(OUT)/calibrate/table.md

# Path tracking (docs/track.md): the LTV MPC (Model Exchange derivatives, OSQP) against pure
# pursuit on the four shipped paths, plant = the Co-Simulation FMU (about 10-20 s); and the
# linearisation at a steady turn (out/linearize).
TRACK_PATHS := paths/line_offset.toml paths/circle.toml paths/lane_change.toml paths/figure_eight.toml
track: $(FMU) venv
	$(PY) -m tvharness track $(TRACK_PATHS) --fmu $(FMU) --out $(OUT)/track
	$(PY) -m tvharness linearize --fmu $(FMU) --steady omega_L=4,omega_R=3 --dt 0.1 --out $(OUT)/linearize > /dev/null

# Re-generate the shipped synthetic experiments (deterministic, seeded).
experiments: $(FMU) venv
	$(PY) -m tvharness generate --fmu $(FMU) --out experiments

# --- tests -----------------------------------------------------------------
test: sysdeps win64-sysdeps test-rust test-python sanitize test-win64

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

test-rust: $(FMU) $(FEEDTHROUGH)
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

# The Windows toolchain for test-win64, installed when we are root with apt;
# elsewhere (or with WIN64=no) the Windows part is skipped with a message.
win64-sysdeps:
	@if [ "$(WIN64)" = no ]; then echo "win64: WIN64=no, the Windows part is skipped"; exit 0; fi; \
	tools/win64/install-toolchain.sh; rc=$$?; \
	if [ $$rc = 3 ]; then echo "win64: SKIPPED: the Windows toolchain cannot be installed here; make test runs linux64 only"; exit 0; fi; \
	exit $$rc

# The win64 binary under Wine against the linux64 binary of the same FMU
# (tests/wine/): the paper's manoeuvres and stop-and-go with both solvers,
# FMU states, Reset, misuse and resource URIs; about 10 s after the builds.
test-win64: win64-sysdeps
	@if [ "$(WIN64)" != no ] && tools/win64/install-toolchain.sh --check >/dev/null; then \
	  $(MAKE) --no-print-directory fmu WIN64=yes && \
	  $(PYTHON3) tests/wine/run_wine_test.py --fmu $(FMU) --work target/win64/wine-test; \
	else echo "test-win64: SKIPPED ($(if $(filter no,$(WIN64)),WIN64=no,no Windows toolchain: see win64 above))"; fi

# fmi-sim (a pure-Rust FMI importer; tests/test_model_exchange.py runs the
# FMU's Model Exchange interface with it): built once into target/fmi-sim,
# unoptimised and without debug info (about 2 min on 2 cores, where the release
# build took 9-17 min; the test then takes 2 min instead of 1: the FMU it runs
# is the release build either way); needs libclang, see sysdeps.
FMI_SIM := target/fmi-sim/bin/fmi-sim
FMI_SIM_VERSION := 0.7.0
fmi-sim: $(FMI_SIM)
$(FMI_SIM):
	CARGO_PROFILE_DEV_DEBUG=0 $(CARGO) install --locked --debug fmi-sim --version $(FMI_SIM_VERSION) --root target/fmi-sim

test-python: $(FMU) $(FEEDTHROUGH) venv $(FMI_SIM)
	TV_FMU=$(abspath $(FMU)) TV_FMI_SIM=$(abspath $(FMI_SIM)) $(PY) -m pytest -q -rs tests harness/tests

bench: $(FMU) $(FEEDTHROUGH) venv
	$(CARGO) bench --locked -p tracked_vehicle
	$(PY) -m tvharness bench --fmu $(FMU) --baseline-fmu $(FEEDTHROUGH) --out docs/benchmarks.md
	$(PY) tests/bench_model_exchange.py --fmu $(FMU)
	$(PY) tests/bench_calibrate.py --fmu $(FMU) --serial

clean:
	rm -rf target dist $(OUT)

# Targets of their own (FMI 3.0, aarch64, the compliance checker, ...): one fragment each in mk/;
# a fragment may add prerequisites to all, test and dist.
-include mk/*.mk
