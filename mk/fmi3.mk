# The FMI 3.0 FMU (issue 17, docs/fmi3.md): dist/fmi3/TrackedVehicle.fmu, from the same
# declaration and model code as dist/TrackedVehicle.fmu (crate tracked_vehicle_fmi3 on the
# generic layer fmi3); both FMUs carry the reference results (FMI-LS-REF).
#
#   make          dist/fmi3/TrackedVehicle.fmu with binaries/x86_64-linux
#   make dist     the same FMU with every platform there is: x86_64-windows when the Windows
#                 toolchain is installed (tools/win64; WIN64=no skips it), and the prebuilt
#                 binaries of FMI3_DIST_BINARIES (PLATFORM=PATH: aarch64-linux from the aarch64
#                 toolchain of mk/aarch64.mk when it is installed, below; any PATH with a rule
#                 becomes a prerequisite)
#
# $(FMI3_PLATFORMS) records the platforms, as $(FMU_PLATFORMS) does for the FMI 2.0 FMU: what
# `make dist` added is kept, and a later `make` after a source change rebuilds all of it.

FMI3_FMU       := dist/fmi3/TrackedVehicle.fmu
FMI3_SOURCES   := $(shell find fmi3 fmu3 -name '*.rs' -o -name Cargo.toml)
FMI3_WIN64_DLL := target/win64/x86_64-pc-windows-gnu/release/tracked_vehicle_fmi3.dll
FMI3_PLATFORMS := target/fmi3-platforms
FMI3_PACKAGE   := $(PACKAGE_FMU) --fmi-version 3 --references --out $(FMI3_FMU)
FMI3_DIST_BINARIES ?=
# aarch64-linux: the FMI 3.0 library cross-built with mk/aarch64.mk's toolchain and script
# (read before this fragment: AARCH64_PRESENT, AARCH64_TARGET), when the toolchain is there.
ifeq ($(AARCH64_PRESENT),yes)
FMI3_AARCH64_SO := target/aarch64/$(AARCH64_TARGET)/release/libtracked_vehicle_fmi3.so
FMI3_DIST_BINARIES += aarch64-linux=$(FMI3_AARCH64_SO)
$(FMI3_AARCH64_SO): $(RUST_SOURCES) $(FMI3_SOURCES) tools/aarch64/build-so.sh
	tools/aarch64/build-so.sh tracked_vehicle_fmi3 3
	@touch $@
# The FMU of make test-aarch64's FMI 3.0 check (mk/aarch64.mk): x86_64-linux and aarch64-linux,
# without the reference results (the check does not read them).
$(AARCH64_FMI3_FMU): $(FMI3_FMU) $(FMI3_AARCH64_SO)
	@mkdir -p $(@D)
	$(PACKAGE_FMU) --fmi-version 3 --out $@ --binary aarch64-linux=$(FMI3_AARCH64_SO)
endif
# The prebuilt binaries of the platforms recorded (prerequisites), and those platforms' names.
FMI3_RECORDED  := $(shell cat $(FMI3_PLATFORMS) 2>/dev/null)
FMI3_PREBUILT  := $(foreach b,$(FMI3_DIST_BINARIES),$(if $(filter $(firstword $(subst =, ,$(b))),$(FMI3_RECORDED)),$(b)))
FMI3_DIST_PLATFORMS := $(foreach b,$(FMI3_DIST_BINARIES),$(firstword $(subst =, ,$(b))))

.PHONY: fmi3 fmi3-dist test-fmi3 test-fmi3-win64
OUTPUTS += $(FMI3_FMU)
all: $(FMI3_FMU)
fmi3: $(FMI3_FMU)

$(FMI3_FMU): $(RUST_SOURCES) $(FMI3_SOURCES) $(FMI3_PLATFORMS) $(foreach b,$(FMI3_PREBUILT),$(lastword $(subst =, ,$(b))))
	@echo "fmi3: building $@ for $$(cat $(FMI3_PLATFORMS))"
	@extra=""; \
	if grep -qw x86_64-windows $(FMI3_PLATFORMS); then \
	  tools/win64/build-dll.sh fmi3 || exit 1; extra="--binary x86_64-windows=$(FMI3_WIN64_DLL)"; fi; \
	for b in $(FMI3_PREBUILT); do extra="$$extra --binary $$b"; done; \
	$(FMI3_PACKAGE) $$extra
$(FMI3_PLATFORMS):
	@mkdir -p $(@D) && echo x86_64-linux > $@

dist: fmi3-dist
fmi3-dist: win64-sysdeps
	@p=x86_64-linux; \
	if [ "$(WIN64)" != no ] && tools/win64/install-toolchain.sh --check >/dev/null; then p="$$p x86_64-windows"; \
	else echo "fmi3-dist: no x86_64-windows ($(if $(filter no,$(WIN64)),WIN64=no,no Windows toolchain: make win64-toolchain))"; fi; \
	for q in $(FMI3_DIST_PLATFORMS); do p="$$p $$q"; done; \
	mkdir -p target; [ "$$(cat $(FMI3_PLATFORMS) 2>/dev/null)" = "$$p" ] || echo "$$p" > $(FMI3_PLATFORMS); \
	$(MAKE) --no-print-directory $(FMI3_FMU)
	@echo "dist: $(FMI3_FMU) has binaries for: $$(cat $(FMI3_PLATFORMS))"

# The Python tests (tests/test_fmi3_*.py) run the FMI 3.0 FMU; the Rust ones are in the workspace.
test-python: $(FMI3_FMU)

# Only the FMI 3.0 tests (all of them are also in make test).
test-fmi3: $(FMI3_FMU) $(FMU) venv
	$(CARGO) test --locked -p fmi3 -p tracked_vehicle_fmi3
	TV_FMU=$(abspath $(FMU)) $(PY) -m pytest -q -rs tests/test_fmi3_*.py

# The x86_64-windows binary of the FMI 3.0 FMU under Wine against x86_64-linux
# (tests/wine/run_wine_fmi3.py: the paper's manoeuvres and a stop-and-go with both solvers,
# Model Exchange with events, FMU states, the adjoint, misuse; about 15 s after the build).
# Not in `make test`: the second -Zbuild-std DLL costs 2-8 min here; `test-win64:
# test-fmi3-win64` in a fragment would add it.
test-fmi3-win64: fmi3-dist
	$(PYTHON3) tests/wine/run_wine_fmi3.py --fmu $(FMI3_FMU) --work target/win64/wine-test-fmi3
