#!/usr/bin/env bash
# Instruction counts (callgrind Ir) per iteration of the c_api benchmark's
# cases: each case runs N1 and N2 times under valgrind's callgrind; the
# difference divided by N2 - N1 is the cost of one iteration without the
# set-up. Repeatable on a shared machine, unlike wall time.
#
# Usage: fmu/benches/callgrind.sh [case ...]   (after `make fmu`)
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v valgrind >/dev/null || { echo "valgrind not installed" >&2; exit 1; }
CARGO=${CARGO:-cargo}
bin=$($CARGO bench --locked -p tracked_vehicle --bench c_api --no-run --message-format=json 2>/dev/null |
      sed -n 's/.*"executable":"\([^"]*\)".*/\1/p' | tail -1)
[ -n "$bin" ] || { echo "could not build the c_api benchmark" >&2; exit 1; }
cases=${*:-rust_step_1ms_bs3 c_step_1ms_bs3 rust_loop_1ms_bs3 c_loop_1ms_bs3 trivial_loop_1ms}
N1=${N1:-2000}
N2=${N2:-12000}
mkdir -p target/callgrind
ir() {
  local out=target/callgrind/$1-$2.out
  TV_CALLGRIND=$1:$2 valgrind --tool=callgrind --callgrind-out-file="$out" "$bin" >/dev/null 2>&1
  sed -n 's/^summary: *\([0-9]*\).*/\1/p' "$out"
}
printf '| case | Ir per iteration |\n| --- | ---: |\n'
for c in $cases; do
  a=$(ir "$c" "$N1"); b=$(ir "$c" "$N2")
  printf '| %s | %d |\n' "$c" $(( (b - a) / (N2 - N1) ))
done
