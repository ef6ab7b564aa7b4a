#!/usr/bin/env bash
# Is any panic path linked into the firmware ELF?  In a release build with LTO and
# --gc-sections the linker keeps the panic handler (`rust_begin_unwind`) only if some reachable
# code calls it, so its absence means no reachable panic path. If it is there, list every
# function that calls into core's panic machinery.
#   bash check-panics.sh ELF     exit 0 = no panic path, 1 = some remain (listed)
set -euo pipefail
elf=$1
nm=$(command -v llvm-nm || true)
objdump=$(command -v llvm-objdump || true)
if [ -z "$nm" ] || [ -z "$objdump" ]; then
    echo "panic check: llvm-nm/llvm-objdump not found"; exit 2
fi
pat='rust_begin_unwind|core::panicking::|core::result::unwrap_failed|core::option::(unwrap|expect)_failed|core::slice::index::|core::str::slice_error_fail|panic_bounds_check|panic_already_borrowed|core::cell::panic_'
syms=$("$nm" -C "$elf" | grep -E "$pat" || true)
if [ -z "$syms" ]; then
    echo "panic check: PASS: no panic handler and no core::panicking symbol linked"
    exit 0
fi
echo "panic check: panic machinery linked:"
echo "$syms" | sed 's/^/    /'
echo "callers (function: panic target):"
"$objdump" -d -C --no-show-raw-insn "$elf" | awk -v pat="$pat" '
    /^[0-9a-f]+ <.*>:$/ {
        name = $0; sub(/^[0-9a-f]+ </, "", name); sub(/>:$/, "", name)
        if (name !~ /^\$[adt](\.|$)/) fn = name
        next
    }
    /^ +[0-9a-f]+:/ && $0 ~ pat && $0 ~ /<[^>]*>/ {
        t = $0; sub(/^[^<]*</, "", t); sub(/>.*$/, "", t)
        if (fn !~ pat) print "    " fn "  ->  " t
    }
' | sed -E 's/::h[0-9a-f]{16}//g' | sort | uniq -c | sort -rn
exit 1
