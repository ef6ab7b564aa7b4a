#!/usr/bin/env bash
# Prints the MCU table: builds the firmware, runs it under QEMU (mps2-an386, Cortex-M4F,
# -icount shift=0) and formats its JSON lines as a Markdown table. With --host, adds the host's
# x86-64 instruction counts per call (valgrind --tool=callgrind, benches/mcu/host-callgrind.sh,
# mean per call; Debian package valgrind).
#   bash benches/mcu/mcu-table.sh [--host]
set -euo pipefail
cd "$(dirname "$0")"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
status=0
cargo build --release --bins -q
cargo run --release -q >"$out/mcu.jsonl" 2>"$out/mcu.stderr" || status=$?
if [ "${1:-}" = "--host" ]; then
    bash host-callgrind.sh >"$out/host.jsonl"
else
    : >"$out/host.jsonl"
fi
python3 - "$out/mcu.jsonl" "$out/host.jsonl" <<'PY'
import json, sys
mcu, host = [], {}
for line in open(sys.argv[1]):
    line = line.strip()
    if line.startswith("{"):
        try:
            mcu.append(json.loads(line))
        except ValueError:
            pass
for line in open(sys.argv[2]):
    if line.startswith("{"):
        d = json.loads(line)
        host[d["item"]] = d
cal = next((d for d in mcu if d["item"] == "calibration"), None)
if cal:
    print(f"QEMU mps2-an386 (Cortex-M4F), -icount shift=0: {cal['block_instructions']} nops = "
          f"{cal['block_ticks']} SysTick ticks -> {cal['instructions_per_tick']} instructions per tick "
          f"(resolution), overhead {cal['overhead_ticks']} ticks. QEMU is not cycle-accurate: "
          "these are instructions, not cycles.\n")
for d in mcu:
    if d["item"] in ("host_equality", "host_equality_multirate"):
        what = "host equality" if d["item"] == "host_equality" else "host equality, multi-rate option on,"
        print(f"{what} {d['variant']}: {d['compared']} words, {d['bit_identical']} bit-identical, "
              f"{d['failed']} outside tolerance, max |diff| {d['max_abs_diff']}: {'PASS' if d['pass'] else 'FAIL'}")
    elif d["item"] == "host_equality_estimator":
        print(f"host equality estimator: {d['steps']} realistic and {d['stressed_steps']} stressed steps, "
              f"hashes of every estimate's bits equal: {d['all_steps_hash_equal']} / {d['stressed_hash_equal']}; "
              f"{d['compared']} words compared (every 10th step), {d['bit_identical']} bit-identical, "
              f"max |diff| {d['max_abs_diff']}: {'PASS' if d['pass'] else 'FAIL'}")
    elif d["item"] == "host_equality_rotor_decision":
        print(f"host equality rotor decision {d['variant']} ({d.get('measured_as', '')}): {d['episodes']} rotor-loss episodes of "
              f"{d['steps_per_episode']} steps, the monitor decided in {d['decided']} "
              f"({d['decision_steps_after_stop_sum']} steps after the stops in all), hash of every "
              f"command's bits equal to the host's: {d['hash'] == d['host_hash']}: "
              f"{'PASS' if d['pass'] else 'FAIL'}")
    elif d["item"] == "trig_accuracy":
        print(f"sin/cos accuracy {d['implementation']} (8001 angles in [-4, 4] rad, against f64): "
              f"max |error| {d['max_abs_error']}, max ulp {d['max_ulp']} (where |value| > 1e-3)")
    elif d["item"] in ("memory", "stack"):
        print(d["item"] + ": " + ", ".join(f"{k} {v}" for k, v in d.items() if k != "item"))
print()
hdr = "| item | min | median | max | calls | 168 MHz @ 1 kHz budget (median / max) | notes |"
if host:
    hdr = hdr[:-1] + " host x86-64 instructions per call (callgrind) |"
print(hdr)
print("|" + "---|" * (hdr.count("|") - 1))
for d in mcu:
    if "instructions" not in d:
        continue
    i = d["instructions"]
    notes = ", ".join(f"{k} {v}" for k, v in d.items() if k not in ("item", "instructions", "steps"))
    pct = f"{100 * i['median'] / 168000:.2f} % / {100 * i['max'] / 168000:.2f} %"
    row = f"| {d['item']} | {i['min']} | {i['median']} | {i['max']} | {d['steps']} | {pct} | {notes} |"
    if host:
        h = host.get(d["item"], {})
        x = h.get("host_instructions")
        if x and "median" in x:
            row += " %d / %d / %d (min / median / max) |" % (x["min"], x["median"], x["max"])
        elif x:
            row += " %d (mean) |" % x["mean"]
        else:
            row += " |"
    print(row)
PY
echo
echo "Sizes and panic-path check (run.sh, llvm-size / llvm-nm / llvm-objdump):"
sed -n '/^== section sizes/,$p' "$out/mcu.stderr" | grep -v -E '^ *Running|^ *Finished|^\{' || true
if [ "$status" != 0 ]; then
    echo "firmware run failed (exit $status); its stderr:" >&2
    cat "$out/mcu.stderr" >&2
fi
exit "$status"
