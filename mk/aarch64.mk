# aarch64-linux (the robot's onboard computer: Jetson, Raspberry Pi, most ROS
# robots): the FMU's library cross-built here and tested under qemu-user
# (docs/aarch64.md). The toolchain is Debian's (tools/aarch64/install-toolchain.sh):
#   make dist         installs the toolchain when it can (root, apt), then builds
#                     the library (`make` builds linux64 only, as for win64)
#   make test         the same, then the qemu test (tests/aarch64/); without a
#                     toolchain (not root, no apt): "aarch64: SKIPPED ..."
#   AARCH64=no        skips all of it; AARCH64=yes: the toolchain is required
# FMI 2.0 has no platform name for aarch64: the library goes into no FMI 2.0
# FMU (only the qemu test's unzipped copy); FMI 3.0 names it aarch64-linux.

AARCH64        ?= auto
AARCH64_TARGET := aarch64-unknown-linux-gnu
AARCH64_SO     := target/aarch64/$(AARCH64_TARGET)/release/libtracked_vehicle.so
AARCH64_CHECK  := tools/aarch64/install-toolchain.sh --check
AARCH64_TEST   := target/aarch64/qemu-test
# The FMI 3.0 check: a copy of the FMI 3.0 FMU packaged with aarch64-linux
# (its rule is in mk/fmi3.mk, beside the library's), and its scratch folder.
AARCH64_FMI3_TEST := target/aarch64/qemu-test-fmi3
AARCH64_FMI3_FMU  := $(AARCH64_FMI3_TEST)/fmu/TrackedVehicle.fmu

.PHONY: aarch64 aarch64-toolchain aarch64-sysdeps test-aarch64 dist

# Whether the toolchain is there when make starts (a few ms); when make
# itself installs it (dist, test), the build runs in a make started after.
ifneq ($(AARCH64),no)
AARCH64_PRESENT := $(shell $(AARCH64_CHECK) >/dev/null 2>&1 && echo yes)
endif

ifeq ($(AARCH64_PRESENT),yes)
aarch64: $(AARCH64_SO)
else
aarch64: aarch64-sysdeps
	@if [ "$(AARCH64)" != no ] && $(AARCH64_CHECK) >/dev/null; then \
	  $(MAKE) --no-print-directory $(AARCH64_SO); fi
endif
dist: aarch64

aarch64-toolchain:
	tools/aarch64/install-toolchain.sh

# Installs the toolchain when it is missing and can be installed; says
# SKIPPED (exit 0) when it cannot, unless AARCH64=yes.
aarch64-sysdeps:
	@if [ "$(AARCH64)" = no ]; then echo "aarch64: AARCH64=no, skipped"; exit 0; fi; \
	$(AARCH64_CHECK) >/dev/null && exit 0; \
	tools/aarch64/install-toolchain.sh; rc=$$?; \
	if [ $$rc = 3 ] && [ "$(AARCH64)" != yes ]; then \
	  echo "aarch64: SKIPPED: the aarch64 toolchain cannot be installed here (needs root and apt-get; see above)"; exit 0; fi; \
	exit $$rc

# The library (crate tracked_vehicle, FMI 2.0 CS + ME), checked by the script
# (AArch64, the 44 FMI 2.0 functions, only libc/libm/libgcc_s/ld-linux).
# Cargo leaves an up-to-date library untouched: touch, so make sees it as new.
$(AARCH64_SO): $(RUST_SOURCES) tools/aarch64/build-so.sh
	tools/aarch64/build-so.sh tracked_vehicle 2
	@touch $@

# The aarch64 library under qemu-aarch64 against the x86_64 one of $(FMU):
# the paper's three manoeuvres and stop-and-go with both solvers, FMU states,
# Reset, misuse and resource URIs (tests/aarch64/run_qemu_test.py, about 5 s
# after the builds); the same for FMI 3.0 on the FMU packaged with
# aarch64-linux (tests/aarch64/run_qemu_fmi3.py; the FMI 3.0 library is the
# cost, built in a sub-make, which sees a toolchain installed by this make);
# then the ELF checks of tests/test_aarch64.py on both.
test: test-aarch64
test-aarch64: aarch64 $(FMU) venv
	@if [ "$(AARCH64)" != no ] && $(AARCH64_CHECK) >/dev/null; then \
	  $(PYTHON3) tests/aarch64/run_qemu_test.py --fmu $(FMU) --so $(AARCH64_SO) --work $(AARCH64_TEST) && \
	  $(MAKE) --no-print-directory $(AARCH64_FMI3_FMU) && \
	  $(PYTHON3) tests/aarch64/run_qemu_fmi3.py --fmu $(AARCH64_FMI3_FMU) --work $(AARCH64_FMI3_TEST) && \
	  TV_FMU=$(abspath $(FMU)) TV_AARCH64_SO=$(abspath $(AARCH64_SO)) TV_AARCH64_FMI3_FMU=$(abspath $(AARCH64_FMI3_FMU)) \
	    $(PY) -m pytest -q -rs tests/test_aarch64.py; \
	else echo "test-aarch64: SKIPPED ($(if $(filter no,$(AARCH64)),AARCH64=no,no aarch64 toolchain: see aarch64 above))"; fi
