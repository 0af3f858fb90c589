#!/usr/bin/env bash
# Install, from Debian's packages, the external tools the make targets use, where they are missing.
#
#   install-verify-tools.sh                  # everything `make verify` uses
#   install-verify-tools.sh TOOL...          # only these (e.g. arm-none-eabi-gcc valgrind)
#   install-verify-tools.sh --check TOOL...  # install nothing: exit 1 with one line if any is missing
#
# A tool counts as present only with the files it needs besides its command: arm-none-eabi-gcc
# with newlib, clang with libFuzzer's runtime, avr-gcc with avr-libc. When a tool is missing and
# cannot be installed here (not root, no apt-get, or the install failed), the script stops with
# one line naming the tool and the command that installs it, and a non-zero status.
# PZC_SYSROOT (default empty) prefixes the library files looked for, for the tests.
set -euo pipefail
declare -A need=(
  [powerpc-linux-gnu-gcc]="gcc-powerpc-linux-gnu libc6-dev-powerpc-cross"
  [arm-linux-gnueabihf-gcc]="gcc-arm-linux-gnueabihf libc6-dev-armhf-cross"
  [qemu-ppc-static]="qemu-user-static"
  [clang]="clang libclang-rt-14-dev"
  [frama-c]="frama-c-base"
  [cppcheck]="cppcheck"
  [arm-none-eabi-gcc]="gcc-arm-none-eabi libnewlib-arm-none-eabi"
  [qemu-system-arm]="qemu-system-arm"
  [avr-gcc]="gcc-avr avr-libc"
  [simavr]="simavr"
  [valgrind]="valgrind"
)
VERIFY=(powerpc-linux-gnu-gcc arm-linux-gnueabihf-gcc qemu-ppc-static clang frama-c cppcheck
        arm-none-eabi-gcc qemu-system-arm avr-gcc simavr)
SELF="bash firmware_c/tools/install-verify-tools.sh"
root="${PZC_SYSROOT:-}"

check_only=0
if [ "${1:-}" = "--check" ]; then check_only=1; shift; fi
tools=("$@")
[ ${#tools[@]} -gt 0 ] || tools=("${VERIFY[@]}")
for tool in "${tools[@]}"; do
  [ -n "${need[$tool]+x}" ] || { echo "install-verify-tools.sh: unknown tool $tool (known: ${!need[*]})" >&2; exit 2; }
done

# present TOOL: its command is on PATH and the files it needs besides are there.
present() {
  command -v "$1" >/dev/null || return 1
  case "$1" in
    # libFuzzer's runtime comes with libclang-rt-14-dev, which clang alone does not pull in.
    clang) compgen -G "$root/usr/lib/llvm-14/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a" >/dev/null ;;
    # The C libraries of the bare-metal targets come apart from their compilers.
    arm-none-eabi-gcc) [ -e "$root/usr/lib/arm-none-eabi/newlib/rdimon.specs" ] ;;
    avr-gcc) [ -e "$root/usr/lib/avr/include/avr/io.h" ] ;;
  esac
}

missing_tools() {
  local tool out=()
  for tool in "${tools[@]}"; do present "$tool" || out+=("$tool"); done
  echo "${out[@]}"
}

# fail WHY TOOLS...: the one line, and status 1.
fail() {
  local why="$1"; shift
  local pkgs=() tool
  for tool in "$@"; do pkgs+=(${need[$tool]}); done
  echo "missing: $* ($why); install with: $SELF $* (apt-get install ${pkgs[*]})" >&2
  exit 1
}

read -r -a missing <<< "$(missing_tools)"
[ ${#missing[@]} -gt 0 ] || exit 0
[ $check_only = 0 ] || fail "not installed" "${missing[@]}"
command -v apt-get >/dev/null || fail "no apt-get here to install it" "${missing[@]}"
[ "$(id -u)" = 0 ] || fail "installing needs root" "${missing[@]}"
packages=()
for tool in "${missing[@]}"; do packages+=(${need[$tool]}); done
echo "install-verify-tools.sh: installing ${packages[*]} (for ${missing[*]})"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq || fail "apt-get update failed" "${missing[@]}"
apt-get install -y -qq "${packages[@]}" || fail "apt-get install failed" "${missing[@]}"
read -r -a still <<< "$(missing_tools)"
[ ${#still[@]} -eq 0 ] || fail "still missing after apt-get install" "${still[@]}"
