#!/usr/bin/env bash
# Is any panic path linked into a firmware ELF?  In a release build with LTO and --gc-sections
# the linker keeps the panic handler (`rust_begin_unwind`) only if some reachable code calls
# it, so its absence means no reachable panic path. If it is there, list every call into
# core's panic machinery: calling function, panic entry, and the source line that holds it
# (innermost frame outside the Rust standard library, from the debug line tables).
#   bash check-panics.sh ELF     exit 0 = no panic path, 1 = some remain (listed), 2 = no tools
set -euo pipefail
elf=$1
for t in llvm-nm llvm-objdump llvm-addr2line; do
    command -v "$t" >/dev/null 2>&1 || { echo "panic check: $t not found (Debian package llvm)"; exit 2; }
done
pat='rust_begin_unwind|core::panicking::|core::result::unwrap_failed|core::option::(unwrap|expect)_failed|core::slice::index::|core::str::slice_error_fail|panic_bounds_check|panic_already_borrowed|core::cell::panic_'
syms=$(llvm-nm -C "$elf" | grep -E "$pat" || true)
if [ -z "$syms" ]; then
    echo "panic check: PASS: $(basename "$elf"): no panic handler and no core::panicking symbol linked"
    exit 0
fi
echo "panic check: $(basename "$elf"): panic machinery linked:"
echo "$syms" | sed 's/^/    /'
echo "call sites (count, function -> panic entry @ source line):"
llvm-objdump -d -C --no-show-raw-insn "$elf" | awk -v pat="$pat" '
    /^[0-9a-f]+ <.*>:$/ {
        name = $0; sub(/^[0-9a-f]+ </, "", name); sub(/>:$/, "", name)
        if (name !~ /^\$[adt](\.|$)/) fn = name
        next
    }
    /^ +[0-9a-f]+:/ && $0 ~ pat && $0 ~ /<[^>]*>/ {
        t = $0; sub(/^[^<]*</, "", t); sub(/>.*$/, "", t)
        a = $1; sub(/:$/, "", a)
        if (fn !~ pat) print a "\t" fn "\t" t
    }
' | while IFS=$'\t' read -r addr fn target; do
    line=$(llvm-addr2line -e "$elf" -i "0x$addr" | grep -v -E '/rustc/|/\.cargo/|^\?' | grep -v ':0$' | head -1 || true)
    [ -n "$line" ] || line=$(llvm-addr2line -e "$elf" -i "0x$addr" | grep -v -E '/rustc/|/\.cargo/' | head -1 || true)
    line=${line#"$(cd "$(dirname "$0")/../.." && pwd)/"}
    echo "$fn -> $target @ ${line:-?}"
done | sed -E 's/::h[0-9a-f]{16}//g; s/ \(discriminator [0-9]+\)//' | sort | uniq -c | sort -k2 | sed 's/^/    /'
exit 1
