#!/usr/bin/env bash
# Regenerates docs/results-synthetic.md: runs the README's main command (three training seeds) on a fresh
# synthetic dataset and copies its report here (summary.json, report.json, each seed's report and figures under
# docs/results-synthetic/), so no number in the page is typed by hand; docs/results-synthetic-tried.md (prose
# without numbers: what was tried for the checks that fail) follows the report. `docs/make_results.sh --from DIR` copies
# the report of a finished run of the README command in DIR instead of running it. Run it
# from a clean, committed checkout: the report names the commit and the machine it came from.
#
# `docs/make_results.sh --calibrate [REPORT_DIR]` regenerates docs/results-calibrated.md instead: the same command
# with --calibrate (the test-time calibration rows). With REPORT_DIR (the folder of an earlier run of the README
# command, same commit of the training code) the dataset and checkpoints there are reused (--resume); its report
# files are replaced by the calibrated run's, so pass a copy (for the README command, a copy of its seed0/).
set -euo pipefail
cd "$(dirname "$0")/.."
name=results-synthetic
extra=()
out=$(mktemp -d)/report
run=1
if [[ "${1:-}" == "--from" ]]; then
    out=${2:?--from needs the folder of a finished run of the README command}
    [[ -f "$out/summary.json" && -d "$out/seed0" ]] || { echo "$out: not a finished run of the README command" >&2; exit 2; }
    run=0
fi
if [[ "${1:-}" == "--calibrate" ]]; then
    name=results-calibrated
    extra=(--calibrate)
    if [[ -n "${2:-}" ]]; then
        out=$2
        extra+=(--resume)
    fi
fi
if [[ "$name" == results-synthetic ]]; then
    # The README's main command: three training seeds. The page is the run's report over seeds; each seed's own
    # report (tables, reliance, noise study) follows it as docs/results-synthetic/seed<N>.md, with its plots, and
    # seed 0's overlay figures.
    if [[ $run == 1 ]]; then
        cargo run --release -- compare --synth --seeds 0,1,2 --kinematic-noise 0,2,5,10 --out "$out"
    fi
    rm -rf "docs/$name"
    mkdir -p "docs/$name/overlays"
    cp "$out"/report.json "$out"/summary.json "docs/$name/"
    cp "$out"/seed0/overlays/*.png "docs/$name/overlays/"
    {
        cat "$out"/report.md
        echo
        echo "Each seed's full report: $(for d in "$out"/seed*/; do n=$(basename "$d"); printf '[%s](%s/%s.md) ' "$n" "$name" "$n"; done)"
        # What was tried for the checks that fail: prose without numbers, kept beside this script.
        if [[ -f "docs/$name-tried.md" ]]; then
            echo
            cat "docs/$name-tried.md"
        fi
    } > "docs/$name.md"
    for d in "$out"/seed*/; do
        n=$(basename "$d")
        mkdir -p "docs/$name/$n/plots"
        cp "$d"/plots/*.svg "docs/$name/$n/plots/"
        cp "$d"/report.csv "$d"/kinematic_noise.csv "docs/$name/$n/"
        overlays="$n/overlays/"
        [[ "$n" == seed0 ]] && overlays="overlays/"
        sed -e "s#](plots/#]($n/plots/#g" -e "s#](overlays/#](${overlays}#g" "$d"/report.md > "docs/$name/$n.md"
    done
    echo "wrote docs/$name.md from $out"
    exit 0
fi
cargo run --release -- compare --synth --kinematic-noise 0,2,5,10 "${extra[@]}" --out "$out"
rm -rf "docs/$name"
mkdir -p "docs/$name/plots" "docs/$name/overlays"
cp "$out"/plots/*.svg "docs/$name/plots/"
cp "$out"/overlays/*.png "docs/$name/overlays/"
cp "$out"/report.json "$out"/summary.json "$out"/report.csv "$out"/kinematic_noise.csv "docs/$name/"
sed -e "s#](plots/#]($name/plots/#g" -e "s#](overlays/#]($name/overlays/#g" \
    "$out"/report.md > "docs/$name.md"
echo "wrote docs/$name.md from $out"
