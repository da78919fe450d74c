# Calibration studies beyond `make calibrate` (docs/calibrate.md): long, not in `make`; their figures
# are quoted in the README and docs/calibrate.md.
#
#   make calibrate-multi   the four shipped terrains in one calibration, one Husky (I shared):
#                          out/calibrate-multi/husky/ (a params.toml per terrain, the combined report)
#   make crossval          leave-one-run-out cross-validation of the same definition:
#                          out/crossval/husky/ (report.html, summary.json, folds.csv) and
#                          out/crossval/table.md, the README's real-data table
#
# CROSSVAL_DEF chooses another definition (a calibrations/<terrain>.toml cross-validates one terrain).
.PHONY: calibrate-multi crossval
CALIBRATE_MULTI_DEF ?= calibrations/multi/husky.toml
CROSSVAL_DEF        ?= calibrations/multi/husky.toml
CALIBRATE_MULTI     := $(OUT)/calibrate-multi/$(basename $(notdir $(CALIBRATE_MULTI_DEF)))/summary.json
CROSSVAL_SUMMARY    := $(OUT)/crossval/$(basename $(notdir $(CROSSVAL_DEF)))/summary.json
CROSSVAL_TABLE      := $(OUT)/crossval/table.md

calibrate-multi: $(CALIBRATE_MULTI)
$(CALIBRATE_MULTI): $(CALIBRATE_MULTI_DEF) $(RUN) $(wildcard data/borealtc/*)
	$(PY) -m tvharness calibrate $< --fmu $(FMU) --out $(@D) --no-progress

crossval: $(CROSSVAL_TABLE)
$(CROSSVAL_SUMMARY): $(CROSSVAL_DEF) $(RUN) $(wildcard data/borealtc/*)
	$(PY) -m tvharness crossval $< --fmu $(FMU) --out $(@D)
$(CROSSVAL_TABLE): $(CROSSVAL_SUMMARY)
	cp $(<D)/table.md $@

long-studies: calibrate-multi crossval
