#!/usr/bin/env bash
# Regenerates docs/results-synthetic.md: runs the README's main command on a fresh synthetic dataset and copies
# its report here (figures under docs/results-synthetic/), so no number in the page is typed by hand. Run it
# from a clean, committed checkout: the report names the commit and the machine it came from.
#
# `docs/make_results.sh --calibrate [REPORT_DIR]` regenerates docs/results-calibrated.md instead: the same command
# with --calibrate (the test-time calibration rows). With REPORT_DIR (the folder of an earlier run of the README
# command, same commit of the training code) the dataset and checkpoints there are reused (--resume).
set -euo pipefail
cd "$(dirname "$0")/.."
name=results-synthetic
extra=()
out=$(mktemp -d)/report
if [[ "${1:-}" == "--calibrate" ]]; then
    name=results-calibrated
    extra=(--calibrate)
    if [[ -n "${2:-}" ]]; then
        out=$2
        extra+=(--resume)
    fi
fi
cargo run --release -- compare --synth --kinematic-noise 0,2,5,10 "${extra[@]}" --out "$out"
rm -rf "docs/$name"
mkdir -p "docs/$name/plots" "docs/$name/overlays"
cp "$out"/plots/*.svg "docs/$name/plots/"
cp "$out"/overlays/*.png "docs/$name/overlays/"
cp "$out"/report.json "$out"/report.csv "$out"/kinematic_noise.csv "docs/$name/"
sed -e "s#](plots/#]($name/plots/#g" -e "s#](overlays/#]($name/overlays/#g" \
    "$out"/report.md > "docs/$name.md"
echo "wrote docs/$name.md from $out"
