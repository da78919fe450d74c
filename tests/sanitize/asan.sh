#!/usr/bin/env bash
# AddressSanitizer (with LeakSanitizer) on the conformance tests that drive
# the exported FMI 2.0 C functions. Needs the nightly toolchain
# (-Zsanitizer=address); builds into target/asan so the normal build is kept.
set -euo pipefail
cd "$(dirname "$0")/../.."
export TV_FUZZ_CASES=${TV_FUZZ_CASES:-200}
TARGET=${TARGET:-x86_64-unknown-linux-gnu}
export RUSTFLAGS="-Zsanitizer=address"
export RUSTDOCFLAGS="-Zsanitizer=address"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=1}
start=$(date +%s)
cargo +nightly test -p tracked_vehicle --target "$TARGET" --target-dir target/asan \
    --test conformance_fuzz --test conformance_ffi --test conformance_policy -- --test-threads=2
echo "asan: clean ($(( $(date +%s) - start )) s)"
