#!/usr/bin/env bash
# Regenerates docs/results-synthetic.md: runs the README's main command on a fresh synthetic dataset and copies
# its report here (figures under docs/results-synthetic/), so no number in the page is typed by hand. Run it
# from a clean, committed checkout: the report names the commit and the machine it came from.
set -euo pipefail
cd "$(dirname "$0")/.."
out=$(mktemp -d)/report
cargo run --release -- compare --synth --kinematic-noise 0,2,5,10 --out "$out"
rm -rf docs/results-synthetic
mkdir -p docs/results-synthetic/plots docs/results-synthetic/overlays
cp "$out"/plots/*.svg docs/results-synthetic/plots/
cp "$out"/overlays/*.png docs/results-synthetic/overlays/
cp "$out"/report.json "$out"/report.csv "$out"/kinematic_noise.csv docs/results-synthetic/
sed -e 's#](plots/#](results-synthetic/plots/#g' -e 's#](overlays/#](results-synthetic/overlays/#g' \
    "$out"/report.md > docs/results-synthetic.md
echo "wrote docs/results-synthetic.md from $out"
