#!/usr/bin/env bash
# Profiles one closed-loop PIL step with m4-profile (executed instructions per function of that
# step's Controller::step): builds the PIL firmware with M4_WINDOW_STEP=STEP (the markers of
# src/m4_window.rs around that step only), runs the given `mmuav-sim run ... --pil` command with
# a qemu-system-arm wrapper first on PATH that adds m4-profile's plugin, and prints the report.
#   bash benches/mcu/pil-profile.sh STEP [--top N] [--json OUT] -- MMUAV-SIM-BINARY run SCENARIO -c V -o DIR --pil
# The firmware is built in target/profile (the default PIL ELF is left as it is) and passed with
# --pil-elf. The wrapper runs QEMU as its child (not exec), so the PIL host's kill at the end
# leaves QEMU to finish the firmware's semihosting exit, when the plugin writes its counts; a
# QEMU still running after that is stopped by its pid.
set -euo pipefail
usage() { sed -n '2,11p' "$0" >&2; exit 2; }
[ $# -ge 1 ] || usage
step=$1; shift
[[ $step =~ ^[0-9]+$ ]] || { echo "pil-profile: STEP must be a step number, got '$step'" >&2; exit 2; }
top=25 json=
while [ $# -gt 0 ] && [ "$1" != "--" ]; do
    case $1 in
        --top) top=$2; shift 2;;
        --json) json=$2; shift 2;;
        *) usage;;
    esac
done
[ "${1:-}" = "--" ] || usage
shift
[ $# -ge 1 ] || usage
tool=${M4_PROFILE_DIR:-/work/shared/tools/m4-profile}
[ -x "$tool/m4-profile" ] || { echo "pil-profile: no m4-profile in $tool (set M4_PROFILE_DIR)" >&2; exit 2; }
here=$(cd "$(dirname "$0")" && pwd)
work=$(mktemp -d -t pil-profile.XXXXXX)
trap 'rm -rf "$work"' EXIT

(cd "$here" && M4_WINDOW_STEP=$step cargo build --release --bin pil -q --target-dir target/profile)
elf=$work/pil.elf
cp "$here/target/profile/thumbv7em-none-eabihf/release/pil" "$elf"
# m4-profile builds its plugin on first use; a one-second run of any ELF does that.
so=$(ls "${M4_PROFILE_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/m4-profile}"/m4prof-*.so 2>/dev/null | head -1 || true)
if [ -z "$so" ]; then
    "$tool/m4-profile" "$elf" --timeout 1 -q >/dev/null 2>&1 || true
    so=$(ls "${M4_PROFILE_CACHE:-${XDG_CACHE_HOME:-$HOME/.cache}/m4-profile}"/m4prof-*.so | head -1)
fi
args=$(python3 "$tool/m4-attrib.py" prepare "$elf" "$work" --window m4_window_start,m4_window_end)
real=$(command -v qemu-system-arm)
mkdir -p "$work/bin"
cat >"$work/bin/qemu-system-arm" <<EOF
#!/usr/bin/env bash
"$real" "\$@" -plugin "$so,out=$work/counts,funcs=$work/funcs.txt$args" 0<&0 &
echo \$! >"$work/qemu.pid"
wait \$!
EOF
chmod +x "$work/bin/qemu-system-arm"
status=0
PATH=$work/bin:$PATH "$@" --pil-elf "$elf" || status=$?
# QEMU finishes the firmware's exit on its own; give it a moment, then stop it by its pid.
if [ -s "$work/qemu.pid" ]; then
    pid=$(cat "$work/qemu.pid")
    for _ in 1 2 3 4 5 6 7 8 9 10; do kill -0 "$pid" 2>/dev/null || break; sleep 1; done
    if kill -0 "$pid" 2>/dev/null; then kill "$pid"; echo "pil-profile: stopped QEMU $pid" >&2; fi
fi
[ "$status" = 0 ] || { echo "pil-profile: the run failed (exit $status)" >&2; exit "$status"; }
[ -s "$work/counts" ] || { echo "pil-profile: QEMU wrote no profile" >&2; exit 1; }
python3 "$tool/m4-attrib.py" report "$elf" "$work/counts" --top "$top" --exit-status 0 \
    --window m4_window_start,m4_window_end ${json:+--json "$json"}
