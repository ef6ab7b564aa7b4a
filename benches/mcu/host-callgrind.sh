#!/usr/bin/env bash
# Host instruction counts of the MCU items: valgrind --tool=callgrind on examples/mcu_items.rs
# (the same workload and trajectory as the firmware), one run per item. Callgrind dumps its
# counters on entering `mcu_measured` and `mcu_mark`, so a dump triggered by `mcu_mark` right
# after one triggered by `mcu_measured` holds exactly one measured call (plus 2-3 instructions
# of the calls themselves).
# Prints one JSON line per item (x86-64 instructions, callgrind "Ir"):
#   {"item":..,"host_instructions":{"min":..,"median":..,"max":..,"mean":..},"calls":..}
# Without --per-call (default, ~20x faster) callgrind collects only inside `mcu_measured`
# (--toggle-collect) and the line carries the mean per call only:
#   {"item":..,"host_instructions":{"mean":..},"calls":..}
#   bash benches/mcu/host-callgrind.sh [--per-call] [ITEM...]
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v valgrind >/dev/null || { echo "valgrind not found (Debian package valgrind)" >&2; exit 2; }
cargo build --release --example mcu_items -q
bin=target/release/examples/mcu_items
per_call=0
if [ "${1:-}" = "--per-call" ]; then per_call=1; shift; fi
items=("$@")
[ ${#items[@]} -gt 0 ] || mapfile -t items < <("$bin" --list)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for item in "${items[@]}"; do
    rm -rf "$tmp/cg" && mkdir "$tmp/cg"
    if [ "$per_call" = 0 ]; then
        calls=$(valgrind --tool=callgrind --callgrind-out-file="$tmp/cg/out" \
            --toggle-collect='*mcu_measured*' "$bin" --item "$item" 2>/dev/null |
            sed -n 's/.*"calls":\([0-9]*\).*/\1/p')
        total=$(sed -n 's/^totals: *\([0-9]*\).*/\1/p' "$tmp/cg/out")
        if [ -n "$calls" ] && [ "$calls" != 0 ] && [ -n "$total" ]; then
            echo "{\"item\": \"$item\", \"host_instructions\": {\"mean\": $((total / calls))}, \"calls\": $calls}"
        else
            echo "{\"item\": \"$item\", \"calls\": 0}"
        fi
        continue
    fi
    valgrind --tool=callgrind --callgrind-out-file="$tmp/cg/out" \
        --dump-before='*mcu_measured*' --dump-before='*mcu_mark*' \
        "$bin" --item "$item" >"$tmp/stdout" 2>"$tmp/stderr" || {
        echo "{\"item\":\"$item\",\"error\":\"callgrind run failed\"}"; continue; }
    python3 - "$tmp/cg" "$item" "$tmp/stdout" <<'PY'
import json, os, re, sys
d, item, stdout = sys.argv[1], sys.argv[2], sys.argv[3]
info = json.loads(open(stdout).read().strip().splitlines()[-1])
dumps = []
for f in os.listdir(d):
    m = re.match(r"out\.(\d+)$", f)
    if not m:
        continue
    txt = open(os.path.join(d, f)).read()
    trig = re.search(r"^desc: Trigger:(.*)$", txt, re.M).group(1)
    tot = int(re.search(r"^totals:\s*(\d+)", txt, re.M).group(1))
    dumps.append((int(m.group(1)), "mcu_mark" in trig, "mcu_measured" in trig, tot))
dumps.sort()
# A measured call: the dump on entering mcu_mark right after the dump on entering mcu_measured.
calls = sorted(t for prev, cur in zip(dumps, dumps[1:]) if prev[2] and cur[1] for t in [cur[3]])
if len(calls) != info["calls"]:
    print(json.dumps({"item": item, "error": f"{len(calls)} dumps for {info['calls']} calls"}))
elif not calls:
    print(json.dumps({"item": item, "calls": 0}))
else:
    print(json.dumps({"item": item, "host_instructions": {"min": calls[0], "median": calls[len(calls) // 2],
                      "max": calls[-1], "mean": sum(calls) // len(calls)}, "calls": len(calls)}))
PY
done
