#!/usr/bin/env bash
# Regenerates docs/training-length.md: do the README command's checks of the claim change when the networks train
# longer than its CPU preset's 12 epochs? A study: the README command keeps 12 epochs (its three seeds must fit in
# 30 minutes on 2 cores), and nothing here chooses a setting.
# It synthesises the README command's dataset (14 videos × 40 frames, seed 0) and trains its three networks
# (TernausNet-11, RASNet, dual-vgg) with its training settings (width 0.125, 128×160, batch 4, the recipe) for
# training seeds 0, 1 and 2 to 12 epochs, then resumes each run to 24 and to 36 epochs (`kinseg train --resume`
# continues a run exactly as the uninterrupted one: one seeded stream per epoch, the optimiser's state restored, a
# constant learning rate). After each length it scores the best checkpoint so far (chosen as always on the clean
# and corrupted validation frames) with `kinseg predict` and `kinseg eval` on the clean validation frames and on
# the test videos clean and with the README command's smoke (seed 0, α 0.5), and dual-vgg also with smoke on masks
# rendered again with 10 mm of added base error (`--base-error-mm 10 --base-error-seed 0`, the noise study's
# directions for the data seed 0). At 12 epochs these are the README command's networks; the page checks its rows
# against docs/results-synthetic/summary.json.
# Usage: docs/training_length.sh [WORK]: WORK keeps the runs, and a stage already there is kept.
# Takes about 45 minutes on 2 cores, build apart (its training alone took 2786 s here).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --quiet
bin=$PWD/target/release/kinseg
if [ $# -ge 1 ]; then
    work=$1
    mkdir -p "$work"
else
    work=$(mktemp -d)
    trap 'rm -rf "$work"' EXIT
fi
[ -f "$work/data/manifest.toml" ] || "$bin" synth --out "$work/data" --videos 14 --frames 40 --seed 0 > /dev/null
lengths=(12 24 36)
models=(ternausnet11 rasnet dual-vgg)
score() { # STAGE NAME SPLIT EXTRA…: predict + eval of the stage's best checkpoint, unless already scored
    local stage=$1 name=$2 split=$3
    shift 3
    [ -f "$stage/$name.json" ] && return
    "$bin" predict --checkpoint "$stage/best.safetensors" --data "$work/data" --split "$split" "$@" \
        --out "$stage/pred-$name" --gt-out "$work/gt-$split" >> "$stage/log" 2>&1
    "$bin" eval --pred "$stage/pred-$name" --gt "$work/gt-$split" --json "$stage/$name.json.tmp" > /dev/null
    mv "$stage/$name.json.tmp" "$stage/$name.json"
    rm -rf "$stage/pred-$name"
}
smoke=(--smoke 0 --alpha 0.5)
noise=(--base-error-mm 10 --base-error-seed 0)
for seed in 0 1 2; do
    for model in "${models[@]}"; do
        run=$work/$model-$seed
        for epochs in "${lengths[@]}"; do
            stage=$run/e$epochs
            if [ ! -f "$stage/train.json" ]; then
                echo "seed $seed: $model to $epochs epochs" >&2
                resume=()
                if [ "$epochs" != "${lengths[0]}" ]; then
                    resume=(--resume)
                else
                    rm -rf "$run"
                fi
                mkdir -p "$stage"
                start=$(date +%s.%N)
                "$bin" train --data "$work/data" --model "$model" --width 0.125 --size 128x160 --epochs "$epochs" \
                    --batch 4 --seed "$seed" "${resume[@]}" --out "$run/train" 2> "$stage/log" > "$stage/train.json.tmp"
                end=$(date +%s.%N)
                python3 -c "import sys; print(float(sys.argv[2]) - float(sys.argv[1]))" "$start" "$end" > "$stage/seconds"
                cp "$run/train/best.safetensors" "$run/train/best.json" "$stage/"
                mv "$stage/train.json.tmp" "$stage/train.json"
            fi
            score "$stage" val-clean val
            score "$stage" test-clean test
            score "$stage" test-smoke test "${smoke[@]}"
            if [ "$model" = dual-vgg ]; then
                score "$stage" test-smoke-10mm test "${smoke[@]}" "${noise[@]}"
            fi
        done
    done
done
python3 - "$work" "$(git rev-parse --short HEAD)" "$(date -u +%Y-%m-%d)" "${lengths[@]}" \
    > docs/training-length.md.tmp <<'EOF'
import json, statistics, sys
work, commit, day = sys.argv[1:4]
lengths = [int(e) for e in sys.argv[4:]]
seeds = [0, 1, 2]
image_only = ["ternausnet11", "rasnet"]
models = image_only + ["dual-vgg"]
def load(path):
    with open(path) as f:
        return json.load(f)
def iou(model, seed, epochs, name):
    return 100.0 * load(f"{work}/{model}-{seed}/e{epochs}/{name}.json")["overall"]["iou"]["median"]
def meta(model, seed, epochs):
    return load(f"{work}/{model}-{seed}/e{epochs}/best.json")
def seconds(model, seed, epochs):
    with open(f"{work}/{model}-{seed}/e{epochs}/seconds") as f:
        return float(f.read())
def best_image_only(seed, epochs, name):
    return max(iou(m, seed, epochs, name) for m in image_only)
def fmt(xs):
    return ", ".join(f"{x:+.2f}" for x in xs)
yes = lambda b: "yes" if b else "**no**"
summary = load("docs/results-synthetic/summary.json")
readme = []
for s in seeds:
    row = next(r for r in summary["per_seed"] if r["seed"] == s)
    for m in models:
        for cond in ["clean", "smoke"]:
            readme.append(abs(row[cond][m] - iou(m, s, lengths[0], f"test-{cond}")) < 1e-9)
    readme.append(abs(row["noise_mm"]["10"]["smoke"]["dual-vgg"] - iou("dual-vgg", s, lengths[0], "test-smoke-10mm")) < 1e-9)
print("# Training longer than the CPU preset: a study")
print()
print(f"Generated by `docs/training_length.sh` at commit `{commit}` on {day}. The README command trains every network")
print(f"for {lengths[0]} epochs at width 0.125 and 128×160 (its three training seeds must fit in 30 minutes on 2 cores);")
print("the paper trains at full width. Here its three networks are trained with its dataset and settings (batch 4, the")
print("recipe) for training seeds 0, 1, 2, and each run is resumed to " + " and to ".join(str(e) for e in lengths[1:])
      + " epochs. After each")
print("length, the best checkpoint so far (chosen as always on the clean and corrupted validation frames) is scored")
print("by `kinseg predict` and `kinseg eval` (threshold 0.3): median IoU (%) on the 80 clean validation frames and on")
print("the 160 test frames, clean and with the README command's fBm smoke (seed 0, α 0.5); dual-vgg also with smoke on")
print("masks rendered again with 10 mm of added base error (the noise study's directions). A study: nothing on this")
print("page chose a setting, and the README command keeps its 12 epochs.")
print()
print(f"At {lengths[0]} epochs these are the README command's networks: their test rows equal those of")
print(f"`docs/results-synthetic/summary.json` (clean, smoke and smoke at +10 mm, to 1e-9): {yes(all(readme))}.")
print()
print("## Every run")
print()
print("Columns: the epoch whose weights are the best checkpoint; the selection criterion (mean validation IoU over the")
print("clean and the corrupted validation frames); median IoU (%) on the clean validation frames; on the test frames")
print("clean, with smoke, and (dual-vgg) with smoke at +10 mm; the run's training time on this machine to that length.")
print()
print("| network | seed | epochs | best epoch | selection criterion | validation, clean | test, clean | test, smoke | test, smoke, +10 mm | training time (s) |")
print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for m in models:
    for s in seeds:
        for e in lengths:
            b = meta(m, s, e)
            noisy = f"{iou(m, s, e, 'test-smoke-10mm'):.2f}" if m == "dual-vgg" else ""
            total = sum(seconds(m, s, x) for x in lengths if x <= e)
            print(f"| {m} | {s} | {e} | {b['epoch'] + 1} | {b['best_val_iou']:.4f} | {iou(m, s, e, 'val-clean'):.2f} "
                  f"| {iou(m, s, e, 'test-clean'):.2f} | {iou(m, s, e, 'test-smoke'):.2f} | {noisy} | {total:.0f} |")
print()
print("## The README command's checks at each length")
print()
print("Per seed, dual-vgg against the best image-only network (TernausNet-11 or RASNet) trained to the same length with")
print("the same seed. The paired Wilcoxon checks are not repeated here.")
print()
print("| epochs | clean margin (≥ +2) | smoke margin (≥ +5) | smoke − clean margin (≥ 0) | +10 mm, smoke − best image-only (≥ −1) | own drop at +10 mm, smoke (≥ 2) | checks holding in every seed |")
print("|---:|---|---|---|---|---|---:|")
for e in lengths:
    mc = [iou("dual-vgg", s, e, "test-clean") - best_image_only(s, e, "test-clean") for s in seeds]
    ms = [iou("dual-vgg", s, e, "test-smoke") - best_image_only(s, e, "test-smoke") for s in seeds]
    d = [b - a for a, b in zip(mc, ms)]
    n10 = [iou("dual-vgg", s, e, "test-smoke-10mm") - best_image_only(s, e, "test-smoke") for s in seeds]
    drop = [iou("dual-vgg", s, e, "test-smoke") - iou("dual-vgg", s, e, "test-smoke-10mm") for s in seeds]
    held = [all(x >= 2 for x in mc), all(x >= 5 for x in ms), all(x >= 0 for x in d), all(x >= -1 for x in n10),
            all(x >= 2 for x in drop)]
    print(f"| {e} | {fmt(mc)} | {fmt(ms)} | {fmt(d)} | {fmt(n10)} | {fmt(drop)} | {sum(held)} of {len(held)} |")
print()
print("Median over seeds of the test score (%), clean / smoke:")
print()
print("| epochs | " + " | ".join(models) + " |")
print("|---:|" + "---|" * len(models))
for e in lengths:
    cells = [f"{statistics.median(iou(m, s, e, 'test-clean') for s in seeds):.2f} / "
             f"{statistics.median(iou(m, s, e, 'test-smoke') for s in seeds):.2f}" for m in models]
    print(f"| {e} | " + " | ".join(cells) + " |")
print()
print("Training time on this machine, all three networks and seeds: " + "; ".join(
    f"{e} epochs {sum(seconds(m, s, x) for m in models for s in seeds for x in lengths if x <= e):.0f} s"
    for e in lengths) + ".")
EOF
mv docs/training-length.md.tmp docs/training-length.md
echo "wrote docs/training-length.md"
