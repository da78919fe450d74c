# Calibration studies beyond `make calibrate` (docs/calibrate.md): long, not in `make`; their figures
# are quoted in docs/calibrate.md (and the README's real-data table is made from `make crossval`'s).
#
#   make crossval          leave-one-run-out cross-validation of each calibrations/<terrain>.toml:
#                          out/crossval/<terrain>/ (report.html, summary.json, folds.csv) and
#                          out/crossval/table.md (every terrain's folds, per terrain and pooled)
#   make calibrate-multi   the five shipped terrains in one calibration, one Husky (I shared):
#                          out/calibrate-multi/husky/ (a params.toml per terrain, the combined report)
#   make crossval-multi    leave-one-run-out of that multi-terrain definition (each fold a joint fit of
#                          the five terrains): out/crossval-multi/husky/, out/crossval-multi/table.md
.PHONY: calibrate-multi crossval crossval-multi
MULTI_DEF        ?= calibrations/multi/husky.toml
MULTI_NAME       := $(basename $(notdir $(MULTI_DEF)))
CROSSVALS        := $(patsubst calibrations/%.toml,$(OUT)/crossval/%/summary.json,$(CALIBRATIONS))
CROSSVAL_TABLE   := $(OUT)/crossval/table.md

crossval: $(CROSSVAL_TABLE)
$(OUT)/crossval/%/summary.json: calibrations/%.toml $(RUN) $(wildcard data/borealtc/*)
	$(PY) -m tvharness crossval $< --fmu $(FMU) --out $(@D)
$(CROSSVAL_TABLE): $(CROSSVALS)
	$(PY) -m tvharness crossval-table $(OUT)/crossval --out $@

calibrate-multi: $(OUT)/calibrate-multi/$(MULTI_NAME)/summary.json
$(OUT)/calibrate-multi/$(MULTI_NAME)/summary.json: $(MULTI_DEF) $(RUN) $(wildcard data/borealtc/*)
	$(PY) -m tvharness calibrate $< --fmu $(FMU) --out $(@D) --no-progress

crossval-multi: $(OUT)/crossval-multi/table.md
$(OUT)/crossval-multi/$(MULTI_NAME)/summary.json: $(MULTI_DEF) $(RUN) $(wildcard data/borealtc/*)
	$(PY) -m tvharness crossval $< --fmu $(FMU) --out $(@D)
$(OUT)/crossval-multi/table.md: $(OUT)/crossval-multi/$(MULTI_NAME)/summary.json
	$(PY) -m tvharness crossval-table $(OUT)/crossval-multi --out $@

long-studies: crossval calibrate-multi crossval-multi

# The README's cross-validated table: all 22 BorealTC runs from ../shared (about 1 h; SKIPPED without it)
.PHONY: crossval-borealtc
crossval-borealtc: $(RUN)
	tools/crossval_borealtc.sh $(SHARED)/data/borealtc $(OUT)/crossval-borealtc
