#!/usr/bin/env bash
# Runs one AFL++ target for SECONDS (default 600): ./run.sh model|analysis|shader [SECONDS]
# Build first: cargo afl build --release (from this folder). Findings land in out/TARGET/.
set -euo pipefail
mkdir -p "$(dirname "$0")/out"
cd "$(dirname "$0")"
target=$1
secs=${2:-600}
export AFL_NO_UI=1 AFL_SKIP_CPUFREQ=1 AFL_I_DONT_CARE_ABOUT_MISSING_CRASHES=1 AFL_AUTORESUME=1
exec cargo afl fuzz -V "$secs" -t 5000 -i "corpus/$target" -o "out/$target" "target/release/$target"
