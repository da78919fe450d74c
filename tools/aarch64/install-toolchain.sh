#!/usr/bin/env bash
# The aarch64-linux toolchain, from Debian's own packages only:
#   rustc-web, cargo-web         Debian's Rust 1.96 (/usr/bin/rustc, /usr/bin/cargo)
#   libstd-rust-web-dev:arm64    its standard library prebuilt for
#                                aarch64-unknown-linux-gnu (needs the arm64
#                                architecture: dpkg --add-architecture arm64)
#   gcc-aarch64-linux-gnu        the linker, the test host's C compiler, and
#                                aarch64-linux-gnu-nm/-readelf (binutils)
#   libc6-dev-arm64-cross        glibc's start files and libraries to link
#                                against (a recommendation of the gcc package)
#   qemu-user                    qemu-aarch64: runs the aarch64 test host
# rustup's toolchain on PATH is not touched (it stays the one `make` uses).
# Installing libstd-rust-web-dev:arm64 brings libc6:arm64 (Multi-Arch: same,
# so apt may bring the amd64 libc6 to the same Debian revision).
#
#   tools/aarch64/install-toolchain.sh          install what is missing (root + apt)
#   tools/aarch64/install-toolchain.sh --check  only say whether it is all there
#
# Exit codes: 0 present (or installed), 1 the install failed,
# 3 missing and cannot be installed here (not root, no apt-get, or the
# packages are not in this system's archive): callers skip with a message.
set -uo pipefail

TARGET=aarch64-unknown-linux-gnu
PACKAGES="rustc-web cargo-web gcc-aarch64-linux-gnu libc6-dev-arm64-cross qemu-user libstd-rust-web-dev:arm64"

# The std of the aarch64 target must be the one of /usr/bin/rustc (same
# version, or rustc refuses it: "compiled by an incompatible version").
std_ok() {
  [ -x /usr/bin/rustc ] || return 1
  local sysroot
  sysroot=$(/usr/bin/rustc --print sysroot 2>/dev/null) || return 1
  compgen -G "$sysroot/lib/rustlib/$TARGET/lib/libstd-*.rlib" >/dev/null || return 1
  [ "$(dpkg-query -W -f='${Version}' libstd-rust-web-dev:arm64 2>/dev/null)" = \
    "$(dpkg-query -W -f='${Version}' rustc-web 2>/dev/null)" ]
}

missing() {
  local m=""
  [ -x /usr/bin/cargo ] && [ -x /usr/bin/rustc ] || m="$m rustc-web/cargo-web"
  std_ok || m="$m libstd-rust-web-dev:arm64"
  for t in aarch64-linux-gnu-gcc aarch64-linux-gnu-nm aarch64-linux-gnu-readelf; do
    command -v $t >/dev/null || { m="$m gcc-aarch64-linux-gnu"; break; }
  done
  [ -f /usr/aarch64-linux-gnu/lib/crti.o ] || m="$m libc6-dev-arm64-cross"
  command -v qemu-aarch64 >/dev/null || m="$m qemu-user"
  # the aarch64 dynamic loader and libc the test host runs with under qemu
  [ -e /lib/ld-linux-aarch64.so.1 ] || [ -e /usr/aarch64-linux-gnu/lib/ld-linux-aarch64.so.1 ] || m="$m libc6:arm64"
  echo "${m# }"
}

need=$(missing)
if [ "${1:-}" = "--check" ]; then
  if [ -z "$need" ]; then echo "aarch64 toolchain: present"; exit 0; fi
  echo "aarch64 toolchain: missing $need"; exit 1
fi
if [ -z "$need" ]; then
  echo "aarch64 toolchain: present ($(/usr/bin/rustc --version), aarch64-linux-gnu-gcc $(aarch64-linux-gnu-gcc -dumpversion)," \
       "$(qemu-aarch64 --version | head -1))"
  exit 0
fi
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null || ! command -v dpkg >/dev/null; then
  echo "aarch64 toolchain: missing $need; cannot install it here (needs root, dpkg and apt-get):" \
       "sudo dpkg --add-architecture arm64 && sudo apt-get update &&" \
       "sudo apt-get install --no-install-recommends $PACKAGES"
  exit 3
fi
start=$(date +%s)
export DEBIAN_FRONTEND=noninteractive
if ! dpkg --print-foreign-architectures | grep -qx arm64; then
  echo "aarch64 toolchain: adding the arm64 architecture to dpkg (dpkg --add-architecture arm64)"
  dpkg --add-architecture arm64 || { echo "aarch64 toolchain: dpkg --add-architecture arm64 failed"; exit 1; }
fi
# A fresh machine may have no package lists yet, no arm64 lists (just
# added), or old ones (rustc-web and its arm64 std must be the same version).
if ! apt-cache show rustc-web >/dev/null 2>&1 || ! apt-cache show libstd-rust-web-dev:arm64 >/dev/null 2>&1; then
  apt-get update -qq || { echo "aarch64 toolchain: apt-get update failed"; exit 1; }
fi
for p in $PACKAGES; do
  if ! apt-cache show "$p" >/dev/null 2>&1; then
    echo "aarch64 toolchain: package $p is not in this system's archive (Debian 12 has it); cannot install"
    exit 3
  fi
done
echo "aarch64 toolchain: installing $PACKAGES (about 275 MB download, 1.2 GB on disk) ..."
log=/tmp/aarch64-toolchain-apt.log
if ! apt-get install -y -qq --no-install-recommends $PACKAGES >$log 2>&1 &&
   ! { echo "aarch64 toolchain: install failed; retrying after apt-get update"; apt-get update -qq &&
       apt-get install -y -qq --no-install-recommends $PACKAGES >$log 2>&1; }; then
  tail -20 $log
  echo "aarch64 toolchain: apt-get install failed (log: $log)"
  exit 1
fi
need=$(missing)
if [ -n "$need" ]; then echo "aarch64 toolchain: still missing $need after the install"; exit 1; fi
echo "aarch64 toolchain: installed in $(( $(date +%s) - start )) s ($(/usr/bin/rustc --version))"
