#!/bin/bash
# Runs every fuzz target for SECONDS (default 60) each, one after another, and prints one line per target:
# executions, seconds, and whether it crashed (the input lands in fuzz/artifacts/<target>/).
# Usage: fuzz/run_all.sh [SECONDS] [TARGET...]   after `cargo +nightly fuzz build -a` (runs the built binaries)
set -u
cd "$(dirname "$0")"
secs=${1:-60}
shift || true
targets=("$@")
if [ ${#targets[@]} -eq 0 ]; then
    targets=(matrix csv bag rosmsg ros2_mcap ros2_db3 dvrk_json toml_configs manifest mesh png urdf checkpoint camera_files
             rig_files)
fi
mkdir -p logs
for t in "${targets[@]}"; do
    mkdir -p "corpus/$t" "artifacts/$t"
    ASAN_OPTIONS=detect_odr_violation=0 target/x86_64-unknown-linux-gnu/release/"$t" "corpus/$t" "seeds/$t" \
        -max_total_time="$secs" -print_final_stats=1 -rss_limit_mb=2048 -max_len=65536 -timeout=20 -artifact_prefix="artifacts/$t/" \
        > "logs/$t.log" 2>&1
    rc=$?
    execs=$(grep -o 'stat::number_of_executed_units: *[0-9]*' "logs/$t.log" | grep -o '[0-9]*$' | tail -1)
    time=$(grep -o 'stat::total_time_s\?: *[0-9]*\|Done [0-9]* runs in [0-9]* second' "logs/$t.log" | tail -1)
    echo "$t: rc=$rc executions=${execs:-?} ${time} $(grep -m1 -o 'ERROR: libFuzzer: [a-z-]*\|panicked at [^,]*' "logs/$t.log")"
done
