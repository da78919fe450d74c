# The FMI 3.0 FMU (issue 17, docs/fmi3.md): dist/fmi3/TrackedVehicle.fmu, from the same
# declaration and model code as dist/TrackedVehicle.fmu (crate tracked_vehicle_fmi3 on the
# generic layer fmi3), with the reference results (FMI-LS-REF) in both FMUs.
#
#   make          dist/fmi3/TrackedVehicle.fmu with binaries/x86_64-linux
#   make dist     the same FMU with every platform there is: x86_64-windows when the Windows
#                 toolchain is installed (tools/win64, WIN64=no skips it), and the prebuilt
#                 binaries of FMI3_DIST_BINARIES (PLATFORM=PATH; the aarch64 build adds
#                 aarch64-linux=<its libtracked_vehicle_fmi3.so>, with the file as a prerequisite
#                 of fmi3-dist)
#
# A second `make` after `make dist` keeps the multi-platform FMU (it is up to date); after a
# source change `make` rebuilds the x86_64-linux part only, `make dist` all of it.

FMI3_FMU      := dist/fmi3/TrackedVehicle.fmu
FMI3_SOURCES  := $(shell find fmi3 fmu3 -name '*.rs' -o -name Cargo.toml)
FMI3_WIN64_DLL := target/win64/x86_64-pc-windows-gnu/release/tracked_vehicle_fmi3.dll
FMI3_PACKAGE  := $(CARGO) run --locked -q -p fmu-tools --bin package-fmu -- --fmi-version 3 --references --out $(FMI3_FMU)
FMI3_DIST_BINARIES ?=

.PHONY: fmi3 fmi3-dist dist
all: fmi3
fmi3: $(FMI3_FMU)

$(FMI3_FMU): $(RUST_SOURCES) $(FMI3_SOURCES)
	$(FMI3_PACKAGE)

dist: fmi3-dist
fmi3-dist: $(RUST_SOURCES) $(FMI3_SOURCES)
	@extra=""; \
	if [ "$(WIN64)" != no ] && tools/win64/install-toolchain.sh --check >/dev/null; then \
	  tools/win64/build-dll.sh fmi3 && extra="--binary x86_64-windows=$(FMI3_WIN64_DLL)" || exit 1; \
	else echo "fmi3-dist: no x86_64-windows ($(if $(filter no,$(WIN64)),WIN64=no,no Windows toolchain: make win64-toolchain))"; fi; \
	for b in $(FMI3_DIST_BINARIES); do extra="$$extra --binary $$b"; done; \
	echo "$(FMI3_PACKAGE) $$extra"; $(FMI3_PACKAGE) $$extra

# The Python tests (tests/test_fmi3_*.py) run the FMI 3.0 FMU.
test-python: $(FMI3_FMU)

# Only the FMI 3.0 tests (all of them are also in make test).
.PHONY: test-fmi3
test-fmi3: $(FMI3_FMU) venv
	$(CARGO) test --locked -p fmi3 -p tracked_vehicle_fmi3
	TV_FMU=$(abspath $(FMU)) $(PY) -m pytest -q -rs tests/test_fmi3_*.py

# The x86_64-windows binary of the FMI 3.0 FMU under Wine against x86_64-linux
# (tests/wine/run_wine_fmi3.py: the paper's manoeuvres and a stop-and-go with both
# solvers, Model Exchange with events, FMU states, adjoint, misuse; about 15 s after
# `make dist`). Not in `make test` (the second -Zbuild-std DLL build costs 2-8 min here);
# `test-win64: test-fmi3-win64` in a fragment would add it.
.PHONY: test-fmi3-win64
test-fmi3-win64: fmi3-dist
	$(PYTHON3) tests/wine/run_wine_fmi3.py --fmu $(FMI3_FMU) --work target/win64/wine-test-fmi3
