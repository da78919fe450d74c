# The FMI Compliance Checker (FMI 1.0/2.0; the checker the FMI cross-check rules name) on the
# FMI 2.0 FMU, as Co-Simulation and as Model Exchange (tests/test_compliance_checker.py):
# 0 warnings and 0 errors in both, the Model Exchange run (explicit Euler) at rest at the end.
# Its source is not part of this repository: $(CHECKER_SRC) holds the source tarball and the
# build.sh of the checker (by default in ../shared, the folder beside the repository; SHARED=DIR
# or CHECKER_SRC=DIR name another). Without it `make test` says SKIPPED and passes.
#   make checker       target/checker/fmuCheck.linux64 (about 30 s on 2 cores, 75 s at load 10)
#   make test-checker  the checker's runs and their assertions (a few seconds)
# CMake: 3.31.6 from PyPI in its own venv (tools/checker/requirements.txt says why not 4.x).

SHARED        ?= ../shared
CHECKER_SRC   ?= $(SHARED)/tools/fmu-compliance-checker
CHECKER       := target/checker/fmuCheck.linux64
CHECKER_VENV  := target/checker-cmake
CHECKER_CMAKE := $(CHECKER_VENV)/bin/cmake

.PHONY: checker test-checker
test: test-checker

ifneq ($(wildcard $(CHECKER_SRC)/build.sh),)
checker: $(CHECKER)
$(CHECKER_CMAKE): tools/checker/requirements.txt
	test -x $(CHECKER_VENV)/bin/python || $(PYTHON3) -m venv $(CHECKER_VENV)
	$(CHECKER_VENV)/bin/python -m pip install -q --disable-pip-version-check -r tools/checker/requirements.txt
	@touch $@
$(CHECKER): $(CHECKER_SRC)/fmuchecker-src.tar.gz $(CHECKER_SRC)/build.sh $(CHECKER_CMAKE)
	@echo "checker: building the FMI Compliance Checker from $(CHECKER_SRC)"
	PATH="$(abspath $(CHECKER_VENV)/bin):$$PATH" $(CHECKER_SRC)/build.sh $(@D)
	@touch $@
test-checker: $(CHECKER) $(FMU) venv
	TV_FMU=$(abspath $(FMU)) TV_CHECKER=$(abspath $(CHECKER)) $(PY) -m pytest -q -rs tests/test_compliance_checker.py
else
checker test-checker:
	@echo "$@: SKIPPED (no FMI Compliance Checker source at $(CHECKER_SRC): SHARED=DIR or CHECKER_SRC=DIR names its folder)"
endif
