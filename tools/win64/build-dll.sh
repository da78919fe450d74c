#!/usr/bin/env bash
# Builds the win64 FMU binary (crate tracked_vehicle, cdylib) here on Linux:
# Debian's Rust 1.96 (/usr/bin/cargo, /usr/bin/rustc) with -Zbuild-std for
# x86_64-pc-windows-gnu, linked by mingw-w64; a target directory of its own
# (target/win64), so neither rustup's toolchain nor target/ is disturbed.
# Needs tools/win64/install-toolchain.sh. Crates come from Cargo.lock
# (--locked); std's own dependencies from the crate registry.
#
# Then checks the DLL as Windows will see it: it exports exactly the FMI 2.0
# Co-Simulation functions, and imports only DLLs that every Windows 10+ has
# (no mingw runtime DLLs such as libgcc_s_seh-1.dll or libwinpthread-1.dll).
# Prints the path, the build time and the size.
set -euo pipefail
cd "$(dirname "$0")/../.."

TARGET=x86_64-pc-windows-gnu
export CARGO_TARGET_DIR=target/win64
DLL=$CARGO_TARGET_DIR/$TARGET/release/tracked_vehicle.dll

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
  /usr/bin/cargo build --release --locked -q -p tracked_vehicle \
    -Zbuild-std=std,panic_unwind --target $TARGET
ms=$(( ($(date +%s%N) - start) / 1000000 ))

dump=$(x86_64-w64-mingw32-objdump -p "$DLL")
exports=$(printf '%s\n' "$dump" | sed -n '/^\[Ordinal\/Name Pointer\] Table/,/^$/p' | awk '/^\t\[/ {print $NF}' | sort)
n=$(printf '%s\n' "$exports" | grep -c '^fmi2' || true)
other=$(printf '%s\n' "$exports" | grep -v '^fmi2' | grep -v '^$' || true)
if [ "$n" != 34 ] || [ -n "$other" ]; then
  echo "build-dll: $DLL exports $n fmi2 functions (want the 34 of FMI 2.0 CS) and: ${other:-nothing else}" >&2
  exit 1
fi
imports=$(printf '%s\n' "$dump" | awk '/DLL Name:/ {print $3}' | sort -u | paste -sd' ')
for d in $imports; do
  case "${d,,}" in
    kernel32.dll|ntdll.dll|msvcrt.dll|userenv.dll|ws2_32.dll|advapi32.dll|bcrypt.dll|bcryptprimitives.dll|api-ms-win-*.dll) ;;
    *) echo "build-dll: $DLL imports $d, which Windows does not ship (link it statically)" >&2; exit 1 ;;
  esac
done
printf 'build-dll: %s (%s bytes, built in %d.%d s; exports the 34 FMI 2.0 CS functions; imports %s)\n' \
  "$DLL" "$(stat -c %s "$DLL")" $((ms / 1000)) $((ms % 1000 / 100)) "$imports"
