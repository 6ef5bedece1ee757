#!/usr/bin/env bash
# Regenerates docs/training-budget.md: do the README command's checks of the claim change when the networks train
# longer or wider than its CPU preset (12 epochs at width 0.125)? A study: the README command keeps its preset (its
# three seeds must fit in 30 minutes on 2 cores), and nothing here chooses a setting.
# It synthesises the README command's dataset (14 videos × 40 frames, seed 0) and trains its three networks
# (TernausNet-11, RASNet, dual-vgg) with its training settings (width 0.125, 128×160, batch 4, the recipe) for
# training seeds 0, 1 and 2 to 12 epochs, then resumes each run to 24 and to 36 epochs (`kinseg train --resume`
# continues a run exactly as the uninterrupted one: one seeded stream per epoch, the optimiser's state restored, a
# constant learning rate); and it trains each network and seed at width 0.25 for 12 epochs. After each length it
# scores the best checkpoint so far (chosen as always on the clean and corrupted validation frames) with `kinseg
# predict` and `kinseg eval` on the clean validation frames and on the test videos clean and with the README
# command's smoke (seed 0, α 0.5), and dual-vgg also with smoke on masks rendered again with 10 mm of added base
# error (`--base-error-mm 10 --base-error-seed 0`, the noise study's directions for the data seed 0). At 12 epochs
# and width 0.125 these are the README command's networks; the page checks its rows against
# docs/results-synthetic/summary.json.
# Usage: docs/training_budget.sh [WORK]: WORK keeps the runs, and a stage already there is kept.
# Takes about 90 minutes on 2 cores, build apart (longer: 2786 s of training here; wider: see the page).
set -euo pipefail
cd "$(dirname "$0")/.."
. docs/study.sh
study_setup "$@"
lengths=(12 24 36)
wide=0.25
models=(ternausnet11 rasnet dual-vgg)
score() { # STAGE NAME SPLIT EXTRA…: the stage's best checkpoint scored (study_score)
    local stage=$1
    shift
    study_score "$stage/best.safetensors" "$stage/log" "$stage" "$@"
}
stage_run() { # MODEL SEED WIDTH EPOCHS RUN: train (resuming RUN's run if it has one) to EPOCHS, then score
    local model=$1 seed=$2 width=$3 epochs=$4 run=$5
    local stage=$run/e$epochs
    # A run whose first stage has no record was interrupted in it: it starts again, so its recorded time is whole.
    # A later stage interrupted resumes (exactly), and its time counts from the resume.
    [ -f "$run/e${lengths[0]}/train.json" ] || rm -rf "$run"
    if [ ! -f "$stage/train.json" ]; then
        echo "seed $seed: $model at width $width to $epochs epochs" >&2
        local resume=()
        if [ -f "$run/train/last.safetensors" ]; then
            resume=(--resume)
        fi
        mkdir -p "$stage"
        local start_ms took_ms
        start_ms=$(($(date +%s%N) / 1000000))
        "$bin" train --data "$work/data" --model "$model" --width "$width" --size 128x160 --epochs "$epochs" \
            --batch 4 --seed "$seed" "${resume[@]}" --out "$run/train" 2> "$stage/log" > "$stage/train.json.tmp"
        took_ms=$(($(date +%s%N) / 1000000 - start_ms))
        printf '%d.%03d\n' $((took_ms / 1000)) $((took_ms % 1000)) > "$stage/seconds"
        cp "$run/train/best.safetensors" "$run/train/best.json" "$stage/"
        mv "$stage/train.json.tmp" "$stage/train.json"
    fi
    score "$stage" val-clean val
    score "$stage" test-clean test
    score "$stage" test-smoke test "${study_smoke[@]}"
    if [ "$model" = dual-vgg ]; then
        score "$stage" test-smoke-10mm test "${study_smoke[@]}" "${study_noise[@]}"
    fi
}
for seed in 0 1 2; do
    for model in "${models[@]}"; do
        for epochs in "${lengths[@]}"; do
            stage_run "$model" "$seed" 0.125 "$epochs" "$work/$model-$seed"
        done
    done
done
for seed in 0 1 2; do
    for model in "${models[@]}"; do
        stage_run "$model" "$seed" "$wide" "${lengths[0]}" "$work/$model-w$wide-$seed"
    done
done
python3 - "$work" "$(git rev-parse --short HEAD)" "$(date -u +%Y-%m-%d)" "$wide" "${lengths[@]}" \
    > docs/training-budget.md.tmp <<'EOF'
import json, statistics, sys
work, commit, day, wide = sys.argv[1:5]
lengths = [int(e) for e in sys.argv[5:]]
base = lengths[0]
seeds = [0, 1, 2]
image_only = ["ternausnet11", "rasnet"]
models = image_only + ["dual-vgg"]
def stage(model, seed, epochs, width):
    return f"{work}/{model}-{seed}/e{epochs}" if width is None else f"{work}/{model}-w{width}-{seed}/e{epochs}"
def load(path):
    with open(path) as f:
        return json.load(f)
def iou(model, seed, epochs, name, width=None):
    return 100.0 * load(f"{stage(model, seed, epochs, width)}/{name}.json")["overall"]["iou"]["median"]
def meta(model, seed, epochs, width=None):
    return load(f"{stage(model, seed, epochs, width)}/best.json")
def seconds(model, seed, epochs, width=None):
    with open(f"{stage(model, seed, epochs, width)}/seconds") as f:
        return float(f.read())
def trained(model, seed, epochs, width=None):
    """Training time to `epochs`: a resumed run's earlier lengths included."""
    if width is not None:
        return seconds(model, seed, epochs, width)
    return sum(seconds(model, seed, x) for x in lengths if x <= epochs)
def fmt(xs):
    return ", ".join(f"{x:+.2f}" for x in xs)
yes = lambda b: "yes" if b else "**no**"
summary = load("docs/results-synthetic/summary.json")
readme = []
for s in seeds:
    row = next(r for r in summary["per_seed"] if r["seed"] == s)
    for m in models:
        for cond in ["clean", "smoke"]:
            readme.append(abs(row[cond][m] - iou(m, s, base, f"test-{cond}")) < 1e-9)
    readme.append(abs(row["noise_mm"]["10"]["smoke"]["dual-vgg"] - iou("dual-vgg", s, base, "test-smoke-10mm")) < 1e-9)
def rows(settings):
    print("| network | seed | width | epochs | best epoch | selection criterion | validation, clean | test, clean | test, smoke | test, smoke, +10 mm | training time (s) |")
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for m in models:
        for s in seeds:
            for e, w in settings:
                b = meta(m, s, e, w)
                noisy = f"{iou(m, s, e, 'test-smoke-10mm', w):.2f}" if m == "dual-vgg" else ""
                print(f"| {m} | {s} | {w or 0.125} | {e} | {b['epoch'] + 1} | {b['best_val_iou']:.4f} "
                      f"| {iou(m, s, e, 'val-clean', w):.2f} | {iou(m, s, e, 'test-clean', w):.2f} "
                      f"| {iou(m, s, e, 'test-smoke', w):.2f} | {noisy} | {trained(m, s, e, w):.0f} |")
def checks(settings):
    print("| width | epochs | clean margin (≥ +2) | smoke margin (≥ +5) | smoke − clean margin (≥ 0) | +10 mm, smoke − best image-only (≥ −1) | own drop at +10 mm, smoke (≥ 2) | checks holding in every seed |")
    print("|---:|---:|---|---|---|---|---|---:|")
    for e, w in settings:
        best = lambda s, name: max(iou(m, s, e, name, w) for m in image_only)
        dual = lambda s, name: iou("dual-vgg", s, e, name, w)
        mc = [dual(s, "test-clean") - best(s, "test-clean") for s in seeds]
        ms = [dual(s, "test-smoke") - best(s, "test-smoke") for s in seeds]
        d = [b - a for a, b in zip(mc, ms)]
        n10 = [dual(s, "test-smoke-10mm") - best(s, "test-smoke") for s in seeds]
        drop = [dual(s, "test-smoke") - dual(s, "test-smoke-10mm") for s in seeds]
        held = [all(x >= 2 for x in mc), all(x >= 5 for x in ms), all(x >= 0 for x in d), all(x >= -1 for x in n10),
                all(x >= 2 for x in drop)]
        print(f"| {w or 0.125} | {e} | {fmt(mc)} | {fmt(ms)} | {fmt(d)} | {fmt(n10)} | {fmt(drop)} | {sum(held)} of {len(held)} |")
def medians(settings):
    print("| width | epochs | " + " | ".join(models) + " |")
    print("|---:|---:|" + "---|" * len(models))
    for e, w in settings:
        cells = [f"{statistics.median(iou(m, s, e, 'test-clean', w) for s in seeds):.2f} / "
                 f"{statistics.median(iou(m, s, e, 'test-smoke', w) for s in seeds):.2f}" for m in models]
        print(f"| {w or 0.125} | {e} | " + " | ".join(cells) + " |")
longer = [(e, None) for e in lengths]
wider = [(base, None), (base, wide)]
print("# Training longer or wider than the CPU preset: a study")
print()
print(f"Generated by `docs/training_budget.sh` at commit `{commit}` on {day}. The README command trains every network")
print(f"for {base} epochs at width 0.125 and 128×160 (its three training seeds must fit in 30 minutes on 2 cores); the")
print("paper trains at full width. Here its three networks are trained with its dataset and settings (batch 4, the")
print("recipe) for training seeds 0, 1, 2: each run is resumed to " + " and to ".join(str(e) for e in lengths[1:])
      + " epochs, and each network is")
print(f"also trained at width {wide} for {base} epochs. The best checkpoint so far (chosen as always on the clean and")
print("corrupted validation frames) is scored by `kinseg predict` and `kinseg eval` (threshold 0.3): median IoU (%) on")
print("the 80 clean validation frames and on the 160 test frames, clean and with the README command's fBm smoke (seed")
print("0, α 0.5); dual-vgg also with smoke on masks rendered again with 10 mm of added base error (the noise study's")
print(f"directions). A study: nothing on this page chose a setting, and the README command keeps its {base} epochs at")
print("width 0.125.")
print()
print(f"At {base} epochs and width 0.125 these are the README command's networks: their test rows equal those of")
print(f"`docs/results-synthetic/summary.json` (clean, smoke and smoke at +10 mm, to 1e-9): {yes(all(readme))}.")
print()
print("Per seed, the checks compare dual-vgg with the best image-only network (TernausNet-11 or RASNet) trained the")
print("same way with the same seed; the paired Wilcoxon checks are not repeated here. Columns of the run tables: the")
print("epoch whose weights are the best checkpoint; the selection criterion (mean validation IoU over the clean and the")
print("corrupted validation frames); median IoU (%) on the clean validation frames; on the test frames clean, with")
print("smoke, and (dual-vgg) with smoke at +10 mm; the run's training time on this machine to that length.")
print()
print("## Longer")
print()
checks(longer)
print()
print("Median over seeds of the test score (%), clean / smoke:")
print()
medians(longer)
print()
rows(longer)
print()
print("## Wider")
print()
checks(wider)
print()
print("Median over seeds of the test score (%), clean / smoke:")
print()
medians(wider)
print()
rows([(base, wide)])
print()
print("Training time on this machine, all three networks and seeds: " + "; ".join(
    [f"width 0.125, {e} epochs {sum(trained(m, s, e) for m in models for s in seeds):.0f} s" for e in lengths]
    + [f"width {wide}, {base} epochs {sum(trained(m, s, base, wide) for m in models for s in seeds):.0f} s"]) + ".")
EOF
mv docs/training-budget.md.tmp docs/training-budget.md
echo "wrote docs/training-budget.md"
