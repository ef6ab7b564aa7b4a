#!/usr/bin/env bash
# Cargo runner of the MCU firmware (see .cargo/config.toml): prints the ELF's section sizes and
# the panic-path check to stderr, then runs the firmware under QEMU's mps2-an386 (Cortex-M4F)
# with -icount shift=0 (1 instruction = 1 ns of virtual time, so SysTick counts instructions).
# The firmware's exit status (semihosting) is this script's.
set -euo pipefail
elf=$1
shift
{
    echo "== section sizes of $elf (llvm-size -A)"
    if command -v llvm-size >/dev/null 2>&1; then llvm-size -A "$elf"; else echo "llvm-size not found"; fi
    echo "== panic-path check"
    bash "$(dirname "$0")/check-panics.sh" "$elf" || true
} >&2
exec qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
    -semihosting-config enable=on,target=native -icount shift=0 -kernel "$elf" "$@"
