#!/usr/bin/env bash
# Host instruction counts of the MCU items: valgrind --tool=callgrind on examples/mcu_items.rs
# (the same workload and trajectory as the firmware), one run per item. Callgrind dumps its
# counters on entering `mcu_measured` and `mcu_mark`, so each dump triggered by `mcu_mark` holds
# one measured call; the first 16 are empty calls, whose minimum is subtracted as overhead.
# Prints one JSON line per item (x86-64 instructions, callgrind "Ir"):
#   {"item":..,"host_instructions":{"min":..,"median":..,"max":..},"calls":..,"overhead":..}
#   bash benches/mcu/host-callgrind.sh [ITEM...]
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v valgrind >/dev/null || { echo "valgrind not found (Debian package valgrind)" >&2; exit 2; }
cargo build --release --example mcu_items -q
bin=target/release/examples/mcu_items
items=("$@")
[ ${#items[@]} -gt 0 ] || mapfile -t items < <("$bin" --list)
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for item in "${items[@]}"; do
    rm -rf "$tmp/cg" && mkdir "$tmp/cg"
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
    if "--dump-before=" in txt and "mcu_mark" in re.search(r"^desc: Trigger:.*$", txt, re.M).group(0):
        tot = int(re.search(r"^totals:\s*(\d+)", txt, re.M).group(1))
        dumps.append((int(m.group(1)), tot))
dumps.sort()
vals = [t for _, t in dumps]
n0 = info.get("overhead_calls", 16)
over = min(vals[:n0]) if len(vals) >= n0 else 0
calls = sorted(max(0, v - over) for v in vals[n0:])
if not calls:
    print(json.dumps({"item": item, "calls": 0}))
else:
    print(json.dumps({"item": item, "host_instructions": {"min": calls[0], "median": calls[len(calls) // 2],
                      "max": calls[-1], "mean": sum(calls) // len(calls)}, "calls": len(calls), "overhead": over}))
PY
done
