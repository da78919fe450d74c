#!/usr/bin/env bash
# Instruction counts (callgrind Ir) per iteration of a benchmark's cases: each
# case runs N1 and N2 times under valgrind's callgrind; the difference divided
# by N2 - N1 is the cost of one iteration without the set-up. Repeatable on a
# shared machine, unlike wall time.
#
# Usage (after `make fmu`):
#   fmu/benches/callgrind.sh [case ...]                       the c_api cases
#   BENCH=lateral_cost fmu/benches/callgrind.sh [case ...]    ns -> Ir per simulated ms
#     (cases <law>_<solver>_<manoeuvre>, e.g. law1_rb23_4_2, wheels_rb23_4_2; one iteration is
#     a 10-s run of 10,000 1-ms steps: the figure printed is per 1-ms step)
# TV_FMU=<file> measures another FMU.
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v valgrind >/dev/null || { echo "valgrind not installed" >&2; exit 1; }
CARGO=${CARGO:-cargo}
BENCH=${BENCH:-c_api}
bin=$($CARGO bench --locked -p tracked_vehicle --bench "$BENCH" --no-run --message-format=json 2>/dev/null |
      sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -1)
[ -n "$bin" ] || { echo "could not build the $BENCH benchmark" >&2; exit 1; }
if [ "$BENCH" = lateral_cost ]; then
  default="law0_bs3_4_2 law1_bs3_4_2 law0_rb23_4_2 law1_rb23_4_2"
  N1=${N1:-1}; N2=${N2:-2}; per=10000
else
  default="rust_step_1ms_bs3 c_step_1ms_bs3 rust_loop_1ms_bs3 c_loop_1ms_bs3 trivial_loop_1ms"
  N1=${N1:-2000}; N2=${N2:-12000}; per=1
fi
cases=${*:-$default}
mkdir -p target/callgrind
ir() {
  local out=target/callgrind/$BENCH-$1-$2.out
  TV_CALLGRIND=$1:$2 valgrind --tool=callgrind --callgrind-out-file="$out" "$bin" >/dev/null 2>&1
  sed -n 's/^summary: *\([0-9]*\).*/\1/p' "$out"
}
printf '| case | Ir per %s |\n| --- | ---: |\n' "$([ $per = 1 ] && echo iteration || echo 'simulated ms')"
for c in $cases; do
  a=$(ir "$c" "$N1"); b=$(ir "$c" "$N2")
  printf '| %s | %d |\n' "$c" $(( (b - a) / (N2 - N1) / per ))
done
