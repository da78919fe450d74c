#!/bin/sh
# The README's cross-validated real-data table (docs/calibrate.md, "Leave one run out over all 22
# BorealTC runs"): every run of the BorealTC dataset imported whole (time maps, the Husky's wheel
# contact and drivetrain; the IMU at 20 Hz), then per terrain `tvharness crossval` of the one-line
# default definition `experiments = [the terrain's runs]`, and the pooled table.
#   tools/crossval_borealtc.sh [BOREALTC_DIR] [OUT]   (defaults ../shared/data/borealtc, out/crossval-borealtc)
# About 1 h on this shared 2-core machine (snow's 7 folds alone 12-25 min). `make crossval-borealtc`.
set -eu
root=$(cd "$(dirname "$0")/.." && pwd)
src=${1:-$root/../shared/data/borealtc}
out=${2:-$root/out/crossval-borealtc}
py=${PYTHON:-$root/.venv/bin/python}
fmu=${FMU:-$root/dist/TrackedVehicle.fmu}
[ -d "$src/ICE" ] || { echo "crossval-borealtc: SKIPPED: no BorealTC dataset at $src"; exit 0; }
mkdir -p "$out/runs"
for d in ASPHALT FLOORING ICE SANDY_LOAM SNOW; do
  t=$(echo "$d" | tr A-Z a-z)
  for f in "$src/$d"/imu_*.csv; do
    i=$(basename "$f" .csv | sed 's/^imu_//')
    "$py" -m tvharness import borealtc "$f" "$src/$d/pro_$i.csv" --out "$out/runs/${t}_$i.json" \
      --copy --imu-decimate 5 --force > /dev/null
  done
  runs=$(ls "$out/runs/${t}"_*.json | sed 's/.*/"&"/' | paste -sd, -)
  printf 'experiments = [%s]\n' "$runs" > "$out/runs/$t.toml"
  "$py" -m tvharness crossval "$out/runs/$t.toml" --fmu "$fmu" --out "$out/studies/$t"
done
"$py" -m tvharness crossval-table "$out/studies" --out "$out/table.md"
cat "$out/table.md"
