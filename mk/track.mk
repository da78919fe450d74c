# The closed-loop study (issue 16 item 7, docs/track.md "The closed-loop study"): on the calibrated FMUs
# of ice and asphalt (make calibrate), the Husky paths at 0.3, 0.6 and 1.0 m/s: the MPC on the FMU, the
# same MPC on B_eff kinematics (every B_eff candidate, the best kept) and pure pursuit; once without
# disturbances (out/track-study) and once with measurement noise and one period of input latency, which
# both MPCs compensate (out/track-study-noisy). Not part of `make` (a long study: see docs/track.md for
# its run time); `make track-study`, or `make long-studies`.
TRACK_STUDY_PATHS  := paths/husky/corners.toml paths/husky/slalom.toml
TRACK_STUDY_PLANTS := $(OUT)/calibrate/ice/params.toml $(OUT)/calibrate/asphalt/params.toml
TRACK_STUDY_ARGS    = $(TRACK_STUDY_PATHS) --fmu $(FMU) --plant ice=$(OUT)/calibrate/ice/params.toml \
                      --plant asphalt=$(OUT)/calibrate/asphalt/params.toml --speeds 0.3,0.6,1.0
TRACK_STUDY        := $(OUT)/track-study/table.md
TRACK_STUDY_NOISY  := $(OUT)/track-study-noisy/table.md

.PHONY: track-study
track-study: $(TRACK_STUDY) $(TRACK_STUDY_NOISY)
long-studies: track-study

$(TRACK_STUDY): $(RUN) $(TRACK_STUDY_PATHS) $(TRACK_STUDY_PLANTS)
	$(PY) -m tvharness track-study $(TRACK_STUDY_ARGS) --out $(@D)
$(TRACK_STUDY_NOISY): $(RUN) $(TRACK_STUDY_PATHS) $(TRACK_STUDY_PLANTS)
	$(PY) -m tvharness track-study $(TRACK_STUDY_ARGS) --noise position=0.005,heading=0.005,speed=0.01,yaw_rate=0.01 \
	  --latency 1 --seed 1 --mpc delay=1 --out $(@D)
