#!/usr/bin/env bash
# Memcheck the native FMU code: the Rust conformance tests call the exported
# FMI 2.0 C functions (fuzzed call sequences, instantiate/free cycles, state
# blobs, the policy cases: stale instance pointers, discards, edited state
# blobs; Model Exchange: the fuzzer's ME state machine and the ME sequences
# of model_exchange.rs, an Euler run with events, FMU states of ME
# instances; and the FMI 3.0 binary's conformance tests and fuzzer) in small test binaries, run here under valgrind. Zero errors and no
# definite/indirect leaks, or exit 1.
#
# Usage: tests/sanitize/valgrind.sh            (CI size)
#        TV_FUZZ_CASES=500 tests/sanitize/valgrind.sh   (longer)
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v valgrind >/dev/null || { echo "valgrind not installed (apt-get install valgrind)" >&2; exit 1; }
CARGO=${CARGO:-cargo}
export TV_FUZZ_CASES=${TV_FUZZ_CASES:-40}
export TV_CYCLES=${TV_CYCLES:-200}
bins=$($CARGO test --locked -p tracked_vehicle --test conformance_fuzz --test conformance_ffi --test conformance_policy --test model_exchange --no-run \
        --message-format=json 2>/dev/null |
       sed -n 's/.*"executable":"\([^"]*\)".*/\1/p')
# The FMI 3.0 binary's C API too (crate tracked_vehicle_fmi3: conformance and its state-machine fuzzer).
bins="$bins $($CARGO test --locked -p tracked_vehicle_fmi3 --test conformance --test fuzz --no-run \
        --message-format=json 2>/dev/null | sed -n 's/.*"executable":"\([^"]*\)".*/\1/p')"
[ -n "$bins" ] || { echo "could not build the conformance test binaries" >&2; exit 1; }
mkdir -p target/sanitize
status=0
for bin in $bins; do
  name=$(basename "$bin")
  log=target/sanitize/valgrind-$name.log
  start=$(date +%s)
  # enormous_and_vanishing_steps_return runs watchdog threads with 60 s
  # timeouts: too slow under valgrind, and it allocates nothing new. The
  # derivative and dependency checks of model_exchange.rs are numerics
  # (thousands of evaluations of the paths the ME sequences already cover).
  if valgrind --tool=memcheck --leak-check=full --show-leak-kinds=definite,indirect \
       --errors-for-leak-kinds=definite,indirect --error-exitcode=99 --num-callers=30 \
       --log-file="$log" "$bin" --test-threads=1 --skip enormous_and_vanishing_steps_return \
       --skip directional_derivatives_through --skip declared_ >"$log.out" 2>&1; then
    :
  else
    status=1
  fi
  end=$(date +%s)
  echo "valgrind $name: $(grep -E 'ERROR SUMMARY' "$log" | sed 's/==[0-9]*== //') ($((end - start)) s)"
  grep -E 'definitely lost|indirectly lost' "$log" | sed 's/==[0-9]*== /  /' || true
  grep -E '^test result' "$log.out" || true
done
exit $status
