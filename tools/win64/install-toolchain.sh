#!/usr/bin/env bash
# The Windows (win64) toolchain, from Debian's own packages only:
#   rustc-web, cargo-web, rust-web-src   Rust 1.96 and its standard library's
#                                        source (for -Zbuild-std), in /usr/bin
#   gcc-mingw-w64-x86-64-posix           the linker (and the Wine test's C compiler)
#   wine64                               runs the Wine test (tests/wine/)
# rustup's toolchain on PATH is not touched (it stays the one `make` uses).
#
#   tools/win64/install-toolchain.sh          install what is missing (root + apt)
#   tools/win64/install-toolchain.sh --check  only say whether it is all there
#
# Exit codes: 0 present (or installed), 1 the install failed,
# 3 missing and cannot be installed here (not root, no apt-get, or the
# packages are not in this system's archive): callers skip with a message.
set -uo pipefail

PACKAGES="rustc-web cargo-web rust-web-src gcc-mingw-w64-x86-64-posix wine64"

missing() {
  local m=""
  [ -x /usr/bin/cargo ] && [ -x /usr/bin/rustc ] || m="$m rustc-web/cargo-web"
  # the std source must be for the same rustc (-Zbuild-std builds it)
  [ -f /usr/lib/rustlib/src/rust/library/std/Cargo.toml ] || m="$m rust-web-src"
  command -v x86_64-w64-mingw32-gcc-posix >/dev/null || m="$m gcc-mingw-w64-x86-64-posix"
  [ -x /usr/lib/wine/wine64 ] || command -v wine64 >/dev/null || m="$m wine64"
  echo "${m# }"
}

need=$(missing)
if [ "${1:-}" = "--check" ]; then
  if [ -z "$need" ]; then echo "win64 toolchain: present"; exit 0; fi
  echo "win64 toolchain: missing $need"; exit 1
fi
if [ -z "$need" ]; then
  echo "win64 toolchain: present ($(/usr/bin/rustc --version), $(x86_64-w64-mingw32-gcc-posix -dumpversion) mingw-w64)"
  exit 0
fi
if [ "$(id -u)" != 0 ] || ! command -v apt-get >/dev/null; then
  echo "win64 toolchain: missing $need; cannot install it here (needs root and apt-get):" \
       "sudo apt-get install --no-install-recommends $PACKAGES"
  exit 3
fi
start=$(date +%s)
export DEBIAN_FRONTEND=noninteractive
# A fresh machine may have no package lists yet, or old ones.
if ! apt-cache show rustc-web >/dev/null 2>&1 || ! apt-cache show rust-web-src >/dev/null 2>&1; then
  apt-get update -qq || { echo "win64 toolchain: apt-get update failed"; exit 1; }
fi
for p in $PACKAGES; do
  if ! apt-cache show "$p" >/dev/null 2>&1; then
    echo "win64 toolchain: package $p is not in this system's archive (Debian 12 has it); cannot install"
    exit 3
  fi
done
echo "win64 toolchain: installing $PACKAGES (about 300 MB download) ..."
if ! apt-get install -y -qq --no-install-recommends $PACKAGES >/tmp/win64-toolchain-apt.log 2>&1 &&
   ! { echo "win64 toolchain: install failed; retrying after apt-get update"; apt-get update -qq &&
       apt-get install -y -qq --no-install-recommends $PACKAGES >/tmp/win64-toolchain-apt.log 2>&1; }; then
  tail -20 /tmp/win64-toolchain-apt.log
  echo "win64 toolchain: apt-get install failed (log: /tmp/win64-toolchain-apt.log)"
  exit 1
fi
need=$(missing)
if [ -n "$need" ]; then echo "win64 toolchain: still missing $need after the install"; exit 1; fi
echo "win64 toolchain: installed in $(( $(date +%s) - start )) s ($(/usr/bin/rustc --version))"
