# The formats the field uses (docs/formats.md): the FMU in the FMI cross-check layout, and each
# terrain's calibration as an SSP 1.0 package (the FMU with its params.ssv bound to it).

.PHONY: crosscheck ssp

# fmus/<version>/<cs|me>/<platform>/<tool>/<version>/TrackedVehicle/ for the FMI 2.0 FMU, and for the
# FMI 3.0 one when dist/fmi3/TrackedVehicle.fmu exists (checked: python -m fmpy.cross_check.validate_vendor_repo)
CROSSCHECK := $(OUT)/crosscheck/README.md
OUTPUTS += $(CROSSCHECK)
crosscheck: $(CROSSCHECK)
$(CROSSCHECK): $(RUN) $(wildcard dist/fmi3/TrackedVehicle.fmu)
	$(PY) -m tvharness crosscheck --fmu $(FMU) --out $(@D)

SSP_PACKAGES := $(patsubst calibrations/%.toml,$(OUT)/ssp/%.ssp,$(CALIBRATIONS))
OUTPUTS += $(SSP_PACKAGES)
ssp: $(SSP_PACKAGES)
$(OUT)/ssp/%.ssp: $(OUT)/calibrate/%/params.toml $(RUN)
	@mkdir -p $(@D)
	$(PY) -m tvharness export-ssp --params $(OUT)/calibrate/$*/params.ssv --fmu $(FMU) --out $@

all: crosscheck ssp
