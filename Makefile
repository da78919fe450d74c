# Two commands: `make` (build the FMU, run the paper's manoeuvres, validate, calibrate on the shipped
# real runs, track paths, write the reports) and `make test` (every Rust and Python test).
# Both install what they need: a .venv with pinned requirements, Cargo.lock.
#
# Every output is a file target with its dependencies (the FMU's Rust sources, the harness's Python
# sources, the inputs of each study): a second `make` rebuilds nothing that is up to date and says so.
# `make` builds the linux64 binaries; `make dist` adds every platform whose toolchain can be installed
# (win64 today, tools/win64; fragments in mk/ add theirs: `dist: <their target>`).

PYTHON3 ?= python3
VENV    := .venv
PY      := $(VENV)/bin/python
STAMP   := $(VENV)/.stamp
CARGO   ?= cargo
FMU     := dist/TrackedVehicle.fmu
# The trivial FMU built from the same FMI layer (tests, the C-API benchmark).
FEEDTHROUGH := dist/Feedthrough.fmu
OUT     := out
RUST_SOURCES := Cargo.toml Cargo.lock $(shell find fmu fmi2 fmi2-description feedthrough modelDescription tools -name '*.rs' -o -name Cargo.toml -o -name '*.html')
# What every output of the harness depends on besides its own inputs: the harness's code.
HARNESS := $(shell find harness/tvharness -name '*.py') harness/pyproject.toml
# The outputs `make` reports on at the end (built in this run, or up to date); fragments may add theirs.
OUTPUTS :=

# When this make started: an output newer than this was built by it.
START := target/.make-start
ifeq ($(MAKELEVEL),0)
$(shell mkdir -p target && touch $(START))
endif

.PHONY: all fmu venv manoeuvres report borealtc calibrate track experiments test sysdeps test-rust test-python sanitize conformance-long bench clean fmi-sim dist
.PHONY: dist-win64 fmu-win64 win64-toolchain win64-sysdeps test-win64 test-platforms long-studies fmu-and-venv

all: fmu-and-venv manoeuvres report borealtc calibrate track
	@for f in $(OUTPUTS); do \
	  if [ ! -e "$$f" ]; then echo "make: $$f: not made"; \
	  elif [ "$$f" -nt $(START) ]; then echo "make: $$f: built"; else echo "make: $$f: up to date"; fi; \
	done
	@echo "make: $(FMU) has binaries for: $$(cat $(FMU_PLATFORMS)); \`make dist\` adds every platform whose toolchain can be installed (win64: tools/win64)"

# --- the FMU ---------------------------------------------------------------
# The packager builds the release cdylib and zips it with the generated modelDescription.xml and
# documentation (cargo's own progress lines show). $(FMU_PLATFORMS) records which platforms the FMU
# has: linux64, which `make` builds, and what `make dist` added (then kept: a later `make` after a
# source change rebuilds them all, with the toolchain dist installed).
WIN64         ?= auto
WIN64_DLL     := target/win64/x86_64-pc-windows-gnu/release/tracked_vehicle.dll
FMU_PLATFORMS := target/fmu-platforms
# the packager itself is a debug build: the release profile (fat LTO, one codegen unit) is for the
# model's library, which the packager builds (`cargo build --release`)
PACKAGE_FMU   := $(CARGO) run --locked -p fmu-tools --bin package-fmu --

# The FMU (cargo) and the venv (pip) at once: two jobs waiting on different things (about a minute
# less in a fresh clone); their progress lines interleave.
fmu-and-venv:
	@$(MAKE) --no-print-directory -j2 $(FMU) $(STAMP)

fmu: $(FMU) $(FEEDTHROUGH)
	@echo "fmu: $(FMU) has binaries for: $$(cat $(FMU_PLATFORMS))"
$(FMU): $(RUST_SOURCES) $(FMU_PLATFORMS)
	@echo "fmu: building $(FMU) for $$(cat $(FMU_PLATFORMS))"
	@if grep -qw win64 $(FMU_PLATFORMS); then \
	  tools/win64/build-dll.sh && $(PACKAGE_FMU) --references --out $(FMU) --binary win64=$(WIN64_DLL); \
	else $(PACKAGE_FMU) --references --out $(FMU); fi
$(FMU_PLATFORMS):
	@mkdir -p $(@D) && echo linux64 > $@

# The trivial FMU (linux64): the Rust tests and the C-API benchmark.
$(FEEDTHROUGH): $(RUST_SOURCES)
	$(PACKAGE_FMU) --model Feedthrough --out $(FEEDTHROUGH)

# Every platform whose toolchain can be installed. Fragments add their own: `dist: <target>`.
dist: $(FMU) dist-win64
	@echo "dist: $(FMU) has binaries for: $$(cat $(FMU_PLATFORMS))"

# win64: the toolchain from Debian's packages (as root, tools/win64/install-toolchain.sh), then the
# FMU again with binaries/win64 (tools/win64/build-dll.sh). WIN64=no skips it; WIN64=yes requires it.
dist-win64: win64-sysdeps
	@if [ "$(WIN64)" != no ] && tools/win64/install-toolchain.sh --check >/dev/null; then \
	  grep -qw win64 $(FMU_PLATFORMS) 2>/dev/null || { mkdir -p target && echo "linux64 win64" > $(FMU_PLATFORMS); }; \
	  $(MAKE) --no-print-directory $(FMU); \
	elif [ "$(WIN64)" = yes ]; then echo "dist: WIN64=yes but the Windows toolchain is missing (make win64-toolchain)" >&2; exit 1; \
	else echo "dist: no win64 ($(if $(filter no,$(WIN64)),WIN64=no,the Windows toolchain cannot be installed here: see win64 above))"; fi
fmu-win64: dist-win64
win64-toolchain:
	tools/win64/install-toolchain.sh

# --- Python environment ----------------------------------------------------
venv: $(STAMP)
$(STAMP): requirements.txt harness/pyproject.toml
	@echo "venv: $(VENV) with the pinned requirements (requirements.txt) and the harness"
	test -x $(PY) || $(PYTHON3) -m venv $(VENV)
	$(PY) -m pip install -q --disable-pip-version-check -r requirements.txt
	$(PY) -m pip install -q --disable-pip-version-check --no-deps -e harness
	touch $@

# --- the main job: one file target per output ------------------------------
RUN := $(FMU) $(STAMP) $(HARNESS)

MANOEUVRES := $(OUT)/manoeuvres/summary.md
OUTPUTS += $(MANOEUVRES)
manoeuvres: $(MANOEUVRES)
$(MANOEUVRES): $(RUN)
	$(PY) -m tvharness manoeuvres --fmu $(FMU) --out $(@D)

REPORT := $(OUT)/report/report.html
OUTPUTS += $(REPORT)
report: $(REPORT)
$(REPORT): $(RUN) $(wildcard experiments/*)
	$(PY) -m tvharness validate experiments --fmu $(FMU) --out $(@D) --no-progress

# The two runs of the BorealTC dataset (report only): BOREALTC=DIR names the dataset's folder (nothing
# outside the repository is looked for by default). Without it: skipped (`tvharness borealtc` alone
# validates the runs this repository ships, data/borealtc, which `make calibrate` fits and scores).
BOREALTC ?=
ifneq ($(BOREALTC),)
BOREALTC_REPORT := $(OUT)/borealtc/report.html
OUTPUTS += $(BOREALTC_REPORT)
borealtc: $(BOREALTC_REPORT)
$(BOREALTC_REPORT): $(RUN)
	$(PY) -m tvharness borealtc --data $(BOREALTC) --fmu $(FMU) --out $(@D) --no-progress
else
borealtc:
	@echo "borealtc: skipped (BOREALTC=DIR: the BorealTC dataset's folder, with ASPHALT/ and SANDY_LOAM/)"
endif

# Calibration on real data (docs/calibrate.md): per terrain, the FMU's parameters fitted on the training
# runs of calibrations/<terrain>.toml (shipped BorealTC runs, data/borealtc) and scored with the kinematic
# baselines on its held-out runs: out/calibrate/<terrain>/ (params.toml, report.html), and the README's
# table, out/calibrate/table.md. Each terrain is its own target (`make out/calibrate/ice/params.toml`).
CALIBRATIONS := $(wildcard calibrations/*.toml)
CALIBRATED   := $(patsubst calibrations/%.toml,$(OUT)/calibrate/%/params.toml,$(CALIBRATIONS))
CAL_TABLE    := $(OUT)/calibrate/table.md
OUTPUTS += $(CALIBRATED) $(CAL_TABLE)
calibrate: $(CAL_TABLE)
$(OUT)/calibrate/%/params.toml: calibrations/%.toml $(RUN) $(wildcard data/borealtc/*)
	$(PY) -m tvharness calibrate $< --fmu $(FMU) --out $(@D) --no-progress
$(CAL_TABLE): $(CALIBRATED)
	$(PY) -m tvharness calibrate-table $(OUT)/calibrate --out $@

# Path tracking (docs/track.md): the LTV MPC (Model Exchange derivatives, OSQP) against pure pursuit on
# the four shipped paths, plant = the Co-Simulation FMU; and the linearisation at a steady turn.
TRACK_PATHS := paths/line_offset.toml paths/circle.toml paths/lane_change.toml paths/figure_eight.toml
TRACK_REPORT := $(OUT)/track/report.md
LINEARIZATION := $(OUT)/linearize/linearization.md
OUTPUTS += $(TRACK_REPORT) $(LINEARIZATION)
track: $(TRACK_REPORT) $(LINEARIZATION)
$(TRACK_REPORT): $(RUN) $(TRACK_PATHS)
	$(PY) -m tvharness track $(TRACK_PATHS) --fmu $(FMU) --out $(@D)
$(LINEARIZATION): $(RUN)
	$(PY) -m tvharness linearize --fmu $(FMU) --steady omega_L=4,omega_R=3 --dt 0.1 --out $(@D) > /dev/null

# Re-generate the shipped synthetic experiments (deterministic, seeded).
experiments: $(FMU) venv
	$(PY) -m tvharness generate --fmu $(FMU) --out experiments

# Long studies, not in `make` (their figures are quoted in the README): targets of their own, which
# fragments add to (`long-studies: <target>`).
long-studies:

# --- tests -----------------------------------------------------------------
test: sysdeps win64-sysdeps test-platforms test-rust test-python sanitize test-win64

# Every platform whose toolchain make test could install goes into the FMU before the tests run
# (tests/test_fmu_win64.py checks the win64 binary inside it; test-win64 runs it under Wine).
test-platforms: win64-sysdeps
	@$(MAKE) --no-print-directory dist-win64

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
	if [ $$rc = 3 ]; then echo "win64: SKIPPED: the Windows toolchain cannot be installed here (linux64 only)"; exit 0; fi; \
	exit $$rc

# The win64 binary under Wine against the linux64 binary of the same FMU
# (tests/wine/): the paper's manoeuvres and stop-and-go with both solvers,
# FMU states, Reset, misuse and resource URIs; about 10 s after the builds.
test-win64: win64-sysdeps
	@if [ "$(WIN64)" != no ] && tools/win64/install-toolchain.sh --check >/dev/null; then \
	  $(MAKE) --no-print-directory dist-win64 && \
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
# a fragment may add prerequisites to all, test and dist, and files to OUTPUTS.

-include mk/*.mk
