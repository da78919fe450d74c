#!/usr/bin/env bash
# Builds the win64 FMU binary (crate tracked_vehicle, cdylib; with the argument
# `fmi3`: the FMI 3.0 binary, crate tracked_vehicle_fmi3, for
# binaries/x86_64-windows of dist/fmi3/TrackedVehicle.fmu) here on Linux:
# Debian's Rust 1.96 (/usr/bin/cargo, /usr/bin/rustc) with -Zbuild-std for
# x86_64-pc-windows-gnu, linked by mingw-w64; a target directory of its own
# (target/win64), so neither rustup's toolchain nor target/ is disturbed.
# Needs tools/win64/install-toolchain.sh. Crates come from Cargo.lock
# (--locked); std's own dependencies from the crate registry.
#
# Then checks the DLL as Windows will see it: it exports exactly the FMI 2.0
# functions of the FMU's two interfaces (the 34 of Co-Simulation and the 10
# of Model Exchange), and imports only DLLs that every Windows 10+ has
# (no mingw runtime DLLs such as libgcc_s_seh-1.dll or libwinpthread-1.dll).
# Prints the path, the build time and the size.
set -euo pipefail
cd "$(dirname "$0")/../.."

TARGET=x86_64-pc-windows-gnu
export CARGO_TARGET_DIR=target/win64
CRATE=tracked_vehicle
WHAT="the 44 FMI 2.0 CS + ME functions"
if [ "${1:-}" = fmi3 ]; then CRATE=tracked_vehicle_fmi3; WHAT="the 75 FMI 3.0 functions"; fi
DLL=$CARGO_TARGET_DIR/$TARGET/release/$CRATE.dll

if ! tools/win64/install-toolchain.sh --check >/dev/null; then
  tools/win64/install-toolchain.sh --check >&2
  echo "build-dll: run tools/win64/install-toolchain.sh (or make win64-toolchain) first" >&2
  exit 1
fi
start=$(date +%s%N)
# RUSTC_BOOTSTRAP: -Zbuild-std is unstable; Debian ships no prebuilt std for
# this target. The rest of the environment (rustup's RUSTUP_TOOLCHAIN, a
# CARGO from an outer cargo) must not leak into Debian's cargo.
env -u RUSTUP_TOOLCHAIN -u CARGO -u RUSTC_WRAPPER \
  RUSTC_BOOTSTRAP=1 RUSTC=/usr/bin/rustc RUSTDOC=/usr/bin/rustdoc \
  CARGO_TARGET_X86_64_PC_WINDOWS_GNU_LINKER=x86_64-w64-mingw32-gcc-posix \
  /usr/bin/cargo build --release --locked -q -p $CRATE \
    -Zbuild-std=std,panic_unwind --target $TARGET
ms=$(( ($(date +%s%N) - start) / 1000000 ))

dump=$(x86_64-w64-mingw32-objdump -p "$DLL")
exports=$(printf '%s\n' "$dump" | sed -n '/^\[Ordinal\/Name Pointer\] Table/,/^$/p' | awk '/^\t\[/ {print $NF}' | sort)
# The 34 functions of FMI 2.0 Co-Simulation and the 10 of Model Exchange.
want=$(printf '%s\n' fmi2GetTypesPlatform fmi2GetVersion fmi2SetDebugLogging fmi2Instantiate fmi2FreeInstance \
  fmi2SetupExperiment fmi2EnterInitializationMode fmi2ExitInitializationMode fmi2Terminate fmi2Reset \
  fmi2GetReal fmi2GetInteger fmi2GetBoolean fmi2GetString fmi2SetReal fmi2SetInteger fmi2SetBoolean fmi2SetString \
  fmi2GetFMUstate fmi2SetFMUstate fmi2FreeFMUstate fmi2SerializedFMUstateSize fmi2SerializeFMUstate \
  fmi2DeSerializeFMUstate fmi2GetDirectionalDerivative fmi2SetRealInputDerivatives fmi2GetRealOutputDerivatives \
  fmi2DoStep fmi2CancelStep fmi2GetStatus fmi2GetRealStatus fmi2GetIntegerStatus fmi2GetBooleanStatus \
  fmi2GetStringStatus \
  fmi2EnterEventMode fmi2NewDiscreteStates fmi2EnterContinuousTimeMode fmi2CompletedIntegratorStep fmi2SetTime \
  fmi2SetContinuousStates fmi2GetDerivatives fmi2GetEventIndicators fmi2GetContinuousStates \
  fmi2GetNominalsOfContinuousStates | sort)
if [ "$CRATE" = tracked_vehicle_fmi3 ]; then
  # fmi3Functions.h (FMI 3.0.2), the list tools/src/fmi3.rs checks on Linux.
  want=$(printf '%s\n' fmi3GetVersion fmi3SetDebugLogging fmi3InstantiateModelExchange fmi3InstantiateCoSimulation \
    fmi3InstantiateScheduledExecution fmi3FreeInstance fmi3EnterInitializationMode fmi3ExitInitializationMode \
    fmi3EnterEventMode fmi3Terminate fmi3Reset fmi3GetFloat32 fmi3GetFloat64 fmi3GetInt8 fmi3GetUInt8 fmi3GetInt16 \
    fmi3GetUInt16 fmi3GetInt32 fmi3GetUInt32 fmi3GetInt64 fmi3GetUInt64 fmi3GetBoolean fmi3GetString fmi3GetBinary \
    fmi3GetClock fmi3SetFloat32 fmi3SetFloat64 fmi3SetInt8 fmi3SetUInt8 fmi3SetInt16 fmi3SetUInt16 fmi3SetInt32 \
    fmi3SetUInt32 fmi3SetInt64 fmi3SetUInt64 fmi3SetBoolean fmi3SetString fmi3SetBinary fmi3SetClock \
    fmi3GetNumberOfVariableDependencies fmi3GetVariableDependencies fmi3GetFMUState fmi3SetFMUState \
    fmi3FreeFMUState fmi3SerializedFMUStateSize fmi3SerializeFMUState fmi3DeserializeFMUState \
    fmi3GetDirectionalDerivative fmi3GetAdjointDerivative fmi3EnterConfigurationMode fmi3ExitConfigurationMode \
    fmi3GetIntervalDecimal fmi3GetIntervalFraction fmi3GetShiftDecimal fmi3GetShiftFraction fmi3SetIntervalDecimal \
    fmi3SetIntervalFraction fmi3SetShiftDecimal fmi3SetShiftFraction fmi3EvaluateDiscreteStates \
    fmi3UpdateDiscreteStates fmi3EnterContinuousTimeMode fmi3CompletedIntegratorStep fmi3SetTime \
    fmi3SetContinuousStates fmi3GetContinuousStateDerivatives fmi3GetEventIndicators fmi3GetContinuousStates \
    fmi3GetNominalsOfContinuousStates fmi3GetNumberOfEventIndicators fmi3GetNumberOfContinuousStates \
    fmi3EnterStepMode fmi3GetOutputDerivatives fmi3DoStep fmi3ActivateModelPartition | sort)
fi
got=$(printf '%s\n' "$exports" | grep -v '^$' || true)
if [ "$got" != "$want" ]; then
  echo "build-dll: $DLL does not export exactly $WHAT:" >&2
  diff <(printf '%s\n' "$want") <(printf '%s\n' "$got") | sed 's/^</  missing:/; s/^>/  extra:/' | grep -E 'missing|extra' >&2 || true
  exit 1
fi
imports=$(printf '%s\n' "$dump" | awk '/DLL Name:/ {print $3}' | sort -u | paste -sd' ')
for d in $imports; do
  case "${d,,}" in
    kernel32.dll|ntdll.dll|msvcrt.dll|userenv.dll|ws2_32.dll|advapi32.dll|bcrypt.dll|bcryptprimitives.dll|api-ms-win-*.dll) ;;
    *) echo "build-dll: $DLL imports $d, which Windows does not ship (link it statically)" >&2; exit 1 ;;
  esac
done
printf 'build-dll: %s (%s bytes, built in %d.%d s; exports %s; imports %s)\n' \
  "$DLL" "$(stat -c %s "$DLL")" $((ms / 1000)) $((ms % 1000 / 100)) "$WHAT" "$imports"
