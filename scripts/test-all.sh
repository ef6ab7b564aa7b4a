#!/usr/bin/env bash
# Runs every test of mmuav, doing its own set-up first, on a fresh machine of this kind.
# Idempotent: a second run skips the set-up that is already there.
#
#   bash scripts/test-all.sh
#
# Set-up: the thumbv7em-none-eabihf target, Debian's qemu-system-arm (the MCU firmware runs
# under QEMU's mps2-an386), slurm-wlm and munge (a real one-node Slurm for the campaign recipe of
# docs/cluster.md), and a Python venv (default .venv, or $MMUAV_VENV) with the PyPI
# clients the end-to-end tests drive (tests/python/requirements.txt).
set -euo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

step() { printf '\n=== %s\n' "$*"; }

step "set-up: Rust target thumbv7em-none-eabihf"
if ! rustup target list --installed | grep -qx thumbv7em-none-eabihf; then
    rustup target add thumbv7em-none-eabihf
fi

step "set-up: Debian packages"
need=()
command -v qemu-system-arm >/dev/null 2>&1 || need+=(qemu-system-arm)
# llvm-size / llvm-nm / llvm-objdump: the MCU firmware's size and panic-path report (run.sh).
command -v llvm-objdump >/dev/null 2>&1 || need+=(llvm)
# A real one-node Slurm for the cluster recipe's end-to-end test (tests/slurm/slurm-e2e.sh).
command -v slurmctld >/dev/null 2>&1 || need+=(slurm-wlm)
command -v munged >/dev/null 2>&1 || need+=(munge)
if ((${#need[@]})); then
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    apt-get install -y -qq "${need[@]}"
fi

step "set-up: Python venv"
venv=${MMUAV_VENV:-$root/.venv}
[ -x "$venv/bin/python" ] || python3 -m venv "$venv"
stamp="$venv/.mmuav-requirements"
if ! cmp -s tests/python/requirements.txt "$stamp"; then
    "$venv/bin/pip" install -q --disable-pip-version-check -r tests/python/requirements.txt
    cp tests/python/requirements.txt "$stamp"
fi

step "hygiene: cargo fmt, clippy, doc"
cargo fmt --all --check
cargo clippy --workspace --all-targets -- -D warnings
RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps --quiet

step "mmuav-core builds for the flight MCU (thumbv7em-none-eabihf)"
cargo build -p mmuav-core --target thumbv7em-none-eabihf --release

step "Rust tests (unit, property, end-to-end), profile ci = release + debug assertions"
# The property tests (proptest) draw their cases from a fixed seed here, so the test command
# runs the same cases on every machine and a failure is reproducible (the seed is printed);
# plain `cargo test` draws a fresh seed each run, which is how new cases are explored
# (docs/reliability.md, "Property tests"). Committed regressions (proptest-regressions/) run first
# either way.
export PROPTEST_RNG_SEED=${PROPTEST_RNG_SEED:-20261218}
echo "PROPTEST_RNG_SEED=$PROPTEST_RNG_SEED"
cargo test --workspace --profile ci --no-fail-fast

step "Python client tests (PyIT2FLS oracle, pymavlink, MAVSDK, MAVProxy)"
cargo build --workspace --profile ci --bins
export MMUAV_BIN_DIR="$root/target/ci"
"$venv/bin/python" -m pytest tests/python -q

step "Slurm: the job-array recipe of docs/cluster.md on a real one-node Slurm (slurm-wlm, munge)"
bash tests/slurm/slurm-e2e.sh

step "Fuzz targets: seeded short runs, at most ${MMUAV_FUZZ_SECONDS:-15} s of each (cargo-fuzz + libFuzzer; stable with RUSTC_BOOTSTRAP=1)"
# A fixed libFuzzer seed (MMUAV_FUZZ_SEED) and a fixed run count per target make the test
# command's fuzz step repeatable: the same inputs on every machine. Exploration (random seeds,
# long runs) is the documented long-run command in docs/reliability.md; open findings wait in
# fuzz/findings/ until fixed.
# fuzz/ is outside the workspace; its targets, seeds and the long runs are in docs/reliability.md.
command -v cargo-fuzz >/dev/null 2>&1 || cargo install cargo-fuzz --locked
(
    cd fuzz
    export RUSTC_BOOTSTRAP=1
    cargo fuzz build -O
    for spec in step:30000 gateway:10000 scenario_toml:15000 json_lines:300000; do
        t=${spec%%:*}
        runs=${spec#*:}
        mkdir -p "corpus/$t"
        seeds="seeds/$t"
        [ "$t" = scenario_toml ] && seeds=../scenarios
        cargo fuzz run -O "$t" "corpus/$t" "$seeds" -- \
            -seed="${MMUAV_FUZZ_SEED:-1}" -runs="$runs" \
            -max_total_time="${MMUAV_FUZZ_SECONDS:-15}" -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
    done
)

if [ -f benches/mcu/Cargo.toml ]; then
    step "MCU firmware under QEMU (mps2-an386, Cortex-M4F)"
    (cd benches/mcu && cargo build --release --bins && cargo run --release)
    step "Processor in the loop: the PIL firmware under QEMU flies Scenario 2 (host-sim/tests/pil.rs, #[ignore]d without QEMU)"
    cargo test -p mmuav-sim --profile ci --test pil -- --ignored
    cargo test -p mmuav-gateway --profile ci --test pil_sitl -- --ignored
fi

step "all tests passed"
