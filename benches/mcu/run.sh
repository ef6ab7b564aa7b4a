#!/usr/bin/env bash
# Cargo runner of the MCU firmware (see .cargo/config.toml). To stderr: the ELF's section sizes,
# the core's footprint (if the footprint bins are built: `cargo build --release --bins`) and the
# panic-path check of the ELF it runs (and of the footprint bin, if built): a panic path linked
# into either is a failure (exit 1, QEMU not started); without the llvm tools the check is
# skipped with a warning. Then runs the firmware under QEMU's mps2-an386 (Cortex-M4F) with
# -icount shift=0 (1 instruction = 1 ns of virtual time, so SysTick counts instructions);
# the firmware's JSON lines go to stdout, and its semihosting exit status is this script's.
set -euo pipefail
elf=$1
shift
here=$(cd "$(dirname "$0")" && pwd)
dir=$(dirname "$elf")
{
    echo "== section sizes of $elf (llvm-size -A)"
    if command -v llvm-size >/dev/null 2>&1; then
        llvm-size -A "$elf" | grep -v -E '^\.(debug|comment|ARM)'
        if [ -x "$dir/footprint" ] && [ -x "$dir/footprint_baseline" ]; then
            echo "== the core alone: footprint minus footprint_baseline (llvm-size, bytes)"
            read -r ft fd fb _ < <(llvm-size "$dir/footprint" | tail -1)
            read -r bt bd bb _ < <(llvm-size "$dir/footprint_baseline" | tail -1)
            echo "core flash (text+data) $((ft + fd - bt - bd)), core static RAM (data+bss) $((fd + fb - bd - bb))"
        fi
    else
        echo "llvm-size not found (Debian package llvm)"
    fi
} >&2
# check-panics.sh: 0 = no panic path, 1 = some linked (listed), 2 = no llvm tools.
panic_check() {
    local st=0
    bash "$here/check-panics.sh" "$1" >&2 || st=$?
    case $st in
        0) ;;
        2) echo "panic check skipped for $1 (no llvm tools)" >&2 ;;
        *) echo "FAIL: a panic path is linked into $1 (listed above)" >&2; exit 1 ;;
    esac
}
echo "== panic-path check" >&2
panic_check "$elf"
if [ -x "$dir/footprint" ] && [ "$elf" != "$dir/footprint" ]; then panic_check "$dir/footprint"; fi
exec qemu-system-arm -cpu cortex-m4 -machine mps2-an386 -nographic \
    -semihosting-config enable=on,target=native -icount shift=0 -kernel "$elf" "$@"
