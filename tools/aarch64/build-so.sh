#!/usr/bin/env bash
# Cross-builds an FMU binary for aarch64-linux (the robot's onboard computer:
# Jetson, Raspberry Pi 4/5, most ROS robots) here on x86-64 Linux: a cdylib
# crate of the workspace, with Debian's Rust 1.96 (/usr/bin/cargo,
# /usr/bin/rustc) and its prebuilt aarch64 standard library
# (libstd-rust-web-dev:arm64), linked by aarch64-linux-gnu-gcc; the release
# profile of the workspace (what the FMU ships); a target directory of its
# own (target/aarch64), so neither rustup's toolchain nor target/ is disturbed.
# Needs tools/aarch64/install-toolchain.sh. Crates come from Cargo.lock.
#
#   tools/aarch64/build-so.sh [CRATE [FMI]]
#     CRATE  a cdylib package of the workspace (default tracked_vehicle)
#     FMI    2 or 3: which FMI functions it must export (default 2; 3 for a
#            crate whose name starts with fmi3 or ends in _fmi3)
#
# Then checks the library with the cross binutils: an ELF64 shared object
# for AArch64; its dynamic symbol table exports exactly the FMI functions
# (FMI 2.0: the 34 of Co-Simulation and the 10 of Model Exchange; FMI 3.0:
# every function of fmi3Functions.h) and nothing else; it needs only
# libc.so.6, libm.so.6, libgcc_s.so.1 and ld-linux-aarch64.so.1. Prints the
# path, size, build time and the newest glibc symbol version it needs.
set -euo pipefail
cd "$(dirname "$0")/../.."

CRATE=${1:-tracked_vehicle}
case "$CRATE" in fmi3*|*_fmi3|*-fmi3) FMI_DEFAULT=3 ;; *) FMI_DEFAULT=2 ;; esac
FMI=${2:-$FMI_DEFAULT}
if [ "$#" -gt 2 ] || { [ "$FMI" != 2 ] && [ "$FMI" != 3 ]; }; then
  echo "usage: tools/aarch64/build-so.sh [CRATE [2|3]]" >&2
  exit 2
fi
TARGET=aarch64-unknown-linux-gnu
export CARGO_TARGET_DIR=target/aarch64

if ! tools/aarch64/install-toolchain.sh --check >/dev/null; then
  tools/aarch64/install-toolchain.sh --check >&2
  echo "build-so: run tools/aarch64/install-toolchain.sh (or make aarch64-toolchain) first" >&2
  exit 1
fi
# The library's file name: lib<lib name>.so, the lib name from cargo metadata
# (a [lib] name = ..., or the package name with - as _).
LIBNAME=$(env -u RUSTUP_TOOLCHAIN -u CARGO RUSTC=/usr/bin/rustc /usr/bin/cargo metadata --locked \
  --format-version 1 --no-deps 2>/dev/null | python3 -c '
import json, sys
crate = sys.argv[1]
for p in json.load(sys.stdin)["packages"]:
    if p["name"] == crate:
        for t in p["targets"]:
            if "cdylib" in t["kind"]:
                print(t["name"].replace("-", "_")); sys.exit(0)
        sys.exit(f"build-so: package {crate} has no cdylib target")
sys.exit(f"build-so: no package {crate} in the workspace")' "$CRATE") || exit 2
SO=$CARGO_TARGET_DIR/$TARGET/release/lib$LIBNAME.so

start=$(date +%s%N)
# The rest of the environment (rustup's RUSTUP_TOOLCHAIN, a CARGO from an
# outer cargo, a wrapper) must not leak into Debian's cargo. The std of
# this target is prebuilt (no -Zbuild-std): the release profile's
# panic = "unwind" matches it.
env -u RUSTUP_TOOLCHAIN -u CARGO -u RUSTC_WRAPPER -u RUSTFLAGS \
  RUSTC=/usr/bin/rustc RUSTDOC=/usr/bin/rustdoc \
  CARGO_TARGET_AARCH64_UNKNOWN_LINUX_GNU_LINKER=aarch64-linux-gnu-gcc \
  /usr/bin/cargo build --release --locked -q -p "$CRATE" --lib --target $TARGET
ms=$(( ($(date +%s%N) - start) / 1000000 ))

fail() { echo "build-so: $SO: $*" >&2; exit 1; }
[ -f "$SO" ] || fail "not built"
header=$(aarch64-linux-gnu-readelf -h "$SO")
grep -q 'Class:[[:space:]]*ELF64' <<<"$header" || fail "not ELF64"
grep -q 'Type:[[:space:]]*DYN' <<<"$header" || fail "not a shared object"
grep -q 'Machine:[[:space:]]*AArch64' <<<"$header" || fail "not AArch64: $(grep Machine <<<"$header")"

if [ "$FMI" = 2 ]; then
  # The 34 functions of FMI 2.0 Co-Simulation and the 10 of Model Exchange.
  want="fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance
    fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate fmi2Reset
    fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean
    fmi2SetString fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize
    fmi2SerializeFMUstate fmi2DeSerializeFMUstate fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives
    fmi2GetRealOutputDerivatives fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus
    fmi2GetIntegerStatus fmi2GetBooleanStatus fmi2GetStringStatus
    fmi2EnterEventMode fmi2NewDiscreteStates fmi2EnterContinuousTimeMode fmi2CompletedIntegratorStep
    fmi2SetTime fmi2SetContinuousStates fmi2GetDerivatives fmi2GetEventIndicators fmi2GetContinuousStates
    fmi2GetNominalsOfContinuousStates"
  what="the 44 FMI 2.0 CS + ME functions"
else
  # Every function of FMI 3.0's fmi3Functions.h (3.0.1): common, getters and
  # setters of every type, Model Exchange, Co-Simulation and Scheduled Execution.
  want="fmi3GetVersion fmi3SetDebugLogging fmi3InstantiateModelExchange fmi3InstantiateCoSimulation
    fmi3InstantiateScheduledExecution fmi3FreeInstance fmi3EnterInitializationMode
    fmi3ExitInitializationMode fmi3EnterEventMode fmi3Terminate fmi3Reset
    fmi3GetFloat32 fmi3GetFloat64 fmi3GetInt8 fmi3GetUInt8 fmi3GetInt16 fmi3GetUInt16 fmi3GetInt32
    fmi3GetUInt32 fmi3GetInt64 fmi3GetUInt64 fmi3GetBoolean fmi3GetString fmi3GetBinary fmi3GetClock
    fmi3SetFloat32 fmi3SetFloat64 fmi3SetInt8 fmi3SetUInt8 fmi3SetInt16 fmi3SetUInt16 fmi3SetInt32
    fmi3SetUInt32 fmi3SetInt64 fmi3SetUInt64 fmi3SetBoolean fmi3SetString fmi3SetBinary fmi3SetClock
    fmi3GetNumberOfVariableDependencies fmi3GetVariableDependencies
    fmi3GetFMUState fmi3SetFMUState fmi3FreeFMUState fmi3SerializedFMUStateSize fmi3SerializeFMUState
    fmi3DeserializeFMUState fmi3GetDirectionalDerivative fmi3GetAdjointDerivative
    fmi3EnterConfigurationMode fmi3ExitConfigurationMode
    fmi3GetIntervalDecimal fmi3GetIntervalFraction fmi3GetShiftDecimal fmi3GetShiftFraction
    fmi3SetIntervalDecimal fmi3SetIntervalFraction fmi3SetShiftDecimal fmi3SetShiftFraction
    fmi3EvaluateDiscreteStates fmi3UpdateDiscreteStates
    fmi3EnterContinuousTimeMode fmi3CompletedIntegratorStep fmi3SetTime fmi3SetContinuousStates
    fmi3GetContinuousStateDerivatives fmi3GetEventIndicators fmi3GetContinuousStates
    fmi3GetNominalsOfContinuousStates fmi3GetNumberOfEventIndicators fmi3GetNumberOfContinuousStates
    fmi3EnterStepMode fmi3GetOutputDerivatives fmi3DoStep fmi3ActivateModelPartition"
  what="the FMI 3.0 functions of fmi3Functions.h"
fi
want=$(tr -s ' \n' '\n\n' <<<"$want" | grep -v '^$' | sort)
n_want=$(wc -l <<<"$want")
# Defined (not U), global or weak symbols of the dynamic symbol table, without
# their version suffix.
got=$(aarch64-linux-gnu-nm -D --defined-only "$SO" | awk '$2 ~ /^[TDBRVWiu]$/ {sub(/@.*/, "", $3); print $3}' | sort -u)
if [ "$got" != "$want" ]; then
  echo "build-so: $SO does not export exactly $what ($n_want):" >&2
  diff <(printf '%s\n' "$want") <(printf '%s\n' "$got") | sed 's/^</  missing:/; s/^>/  extra:/' | grep -E 'missing|extra' >&2 || true
  exit 1
fi
needed=$(aarch64-linux-gnu-readelf -d "$SO" | sed -n 's/.*(NEEDED).*\[\(.*\)\]/\1/p' | sort | paste -sd' ')
for d in $needed; do
  case "$d" in
    libc.so.6|libm.so.6|libgcc_s.so.1|ld-linux-aarch64.so.1) ;;
    *) fail "needs $d (only libc, libm, libgcc_s and ld-linux-aarch64 may be assumed on the robot)" ;;
  esac
done
glibc=$(aarch64-linux-gnu-readelf -V "$SO" | grep -o 'GLIBC_[0-9.]*' | sort -uV | tail -1)
printf 'build-so: %s (%s bytes, built in %d.%d s; AArch64 ELF64; exports %s; needs %s; newest symbol version %s)\n' \
  "$SO" "$(stat -c %s "$SO")" $((ms / 1000)) $((ms % 1000 / 100)) "$what ($n_want)" "$needed" "$glibc"
