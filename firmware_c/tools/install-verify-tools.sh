#!/usr/bin/env bash
# Install, from Debian's packages, the toolchains `make verify` uses, where they are missing.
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
)
missing=()
for tool in "${!need[@]}"; do
  command -v "$tool" >/dev/null || missing+=(${need[$tool]})
done
# libFuzzer's runtime comes with libclang-rt-14-dev, which clang alone does not pull in.
[ -e /usr/lib/llvm-14/lib/clang/14.0.6/lib/linux/libclang_rt.fuzzer-x86_64.a ] || \
  ls /usr/lib/llvm-14/lib/clang/*/lib/linux/libclang_rt.fuzzer-x86_64.a >/dev/null 2>&1 || missing+=(libclang-rt-14-dev)
# The C libraries of the bare-metal targets come apart from their compilers.
[ -e /usr/lib/arm-none-eabi/newlib/rdimon.specs ] || missing+=(libnewlib-arm-none-eabi)
[ -e /usr/lib/avr/include/avr/io.h ] || missing+=(avr-libc)
if [ ${#missing[@]} -gt 0 ]; then
  export DEBIAN_FRONTEND=noninteractive
  apt-get update -qq
  apt-get install -y -qq "${missing[@]}"
fi
