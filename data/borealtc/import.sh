#!/bin/sh
# Re-makes the BorealTC runs in this folder from the dataset (CC0; see SOURCE.md here):
#   data/borealtc/import.sh [BOREALTC_DIR]     (default ../shared/data/borealtc from the repository root)
# Each line is one `tvharness import borealtc --copy`: the converted copy of one run (or of a window of
# it), its metadata with the estimated time offset and the provenance of every change.
set -eu
here=$(cd "$(dirname "$0")" && pwd)
root=$(cd "$here/../.." && pwd)
src=${1:-$root/../shared/data/borealtc}
py=${PYTHON:-$root/.venv/bin/python}
imp() {  # terrain run name [T0 T1] [note]
  t=$1; i=$2; n=$3; shift 3
  if [ $# -ge 2 ]; then w="--window $1 $2"; shift 2; else w=""; fi
  # shellcheck disable=SC2086
  "$py" -m tvharness import borealtc "$src/$t/imu_$i.csv" "$src/$t/pro_$i.csv" --out "$here/$n.json" \
    --copy --force $w ${1:+--note "$1"}
}
# ICE: train 11 (pivots both ways and moving turns), 09 (moving turns); held out 06 (a slow pivot), 00 (turns)
imp ICE 11 ice_11
imp ICE 09 ice_09
imp ICE 06 ice_06 0 45 "Window 0-45 s of the 91-s pivot (the second half repeats it)."
imp ICE 00 ice_00 80 200 "Window 80-200 s of the 244-s run: moving turns and a reversal."
# ASPHALT: the one pivot episode (run 05, 46-73 s) is split: 05a (moving turns, a stop, the pivot's first
# 13 s) trains with 00 (moving turns); 05b (the pivot's last 13 s) and 01's turning part are held out
imp ASPHALT 00 asphalt_00
imp ASPHALT 05 asphalt_05a 0 60 "Window 0-60 s: moving turns, a stop, the first 13 s of a pivot turn."
imp ASPHALT 05 asphalt_05b 60 73.05 "Window 60-73 s: the last 13 s of the pivot turn of 05a."
imp ASPHALT 01 asphalt_01 135 256.29 "Window 135-256 s of the 256-s run: its turning part."
# SNOW: train 05 (a pivot that stalls, then moving turns), 00 (moving turns, a stop); held out 06 (turns, a
# stalling pivot; its logs are 1.03 s apart), 13 (pivots and turns; -1.16 s), 17 (a pivot that turns)
imp SNOW 05 snow_05
imp SNOW 00 snow_00
imp SNOW 06 snow_06
imp SNOW 13 snow_13
imp SNOW 17 snow_17 0 35 "Window 0-35 s of the 68-s pivot (the rest repeats it)."
# SANDY_LOAM: train 03 (pivot at 0.09 m/s) and the first half of 09 (a moving turn); held out 02 (pivot at
# 0.06 m/s), 13 (pivot at 0.2 m/s) and the second half of 09
imp SANDY_LOAM 03 sandy_loam_03
imp SANDY_LOAM 09 sandy_loam_09a 0 11 "Window 0-11 s: the first half of a steady moving turn."
imp SANDY_LOAM 09 sandy_loam_09b 11 21.37 "Window 11-21.4 s: the second half of the moving turn of 09a."
imp SANDY_LOAM 02 sandy_loam_02 0 25 "Window 0-25 s of the 41-s pivot."
imp SANDY_LOAM 13 sandy_loam_13 0 30 "Window 0-30 s of the 58-s pivot."
# FLOORING: train 00 0-120 s (moving turns) and 02 (turns, a pivot); held out 09 (turns; its wheel clock drifts
# by 1 s against the IMU's over the run: the time map)
imp FLOORING 00 flooring_00 0 120 "Window 0-120 s of the 259-s run (the rest repeats its turns)."
imp FLOORING 02 flooring_02
imp FLOORING 09 flooring_09
