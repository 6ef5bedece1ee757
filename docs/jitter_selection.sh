#!/usr/bin/env bash
# Regenerates docs/jitter-selection.md: chooses, on the validation videos alone, the largest base translation of the
# training recipe's kinematic jitter (the perturbed kinematics that render its misaligned masks; 6 mm until now)
# among 6, 10 and 14 mm, for the README command's check "at +10 mm of base error the dual network stays within
# 1 point of the best image-only network with smoke, and at least 2 points below its own 0 mm score".
# It synthesises the README command's dataset (14 videos × 40 frames, seed 0), trains TernausNet-11 (the best
# image-only network of the README command's checks) and dual-vgg (its proposed method) per candidate with the
# README command's training settings for training seeds 0, 1 and 2, and scores each best checkpoint with
# `kinseg predict` and `kinseg eval` on the validation frames with the README command's smoke (seed 0, α 0.5),
# with the recorded masks and with masks rendered again with 10 mm of added base error (`--base-error-mm 10
# --base-error-seed 0`: the study's directions for the data seed 0).
# The rule, fixed before any run: a (candidate, seed) passes when, on the validation frames with smoke, dual-vgg
# at +10 mm ≥ TernausNet-11 − 1 and dual-vgg at 0 mm − dual-vgg at +10 mm ≥ 2; the chosen candidate is the one
# passing in the most seeds, the default (6 mm) among equals if it is one of them, else the one with the highest
# median over seeds of dual-vgg's validation score with smoke at 0 mm. The test videos are scored too, after the
# choice and only to report it; the rule reads none of them.
# Usage: docs/jitter_selection.sh [WORK]: WORK keeps the runs, and a run or a score already there is kept.
# Takes about 45 minutes on 2 cores, build apart.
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
candidates=(6 10 14)
score() { # DIR NAME SPLIT EXTRA…: predict + eval, unless already scored
    local dir=$1 name=$2 split=$3
    shift 3
    [ -f "$dir/$name.json" ] && return
    "$bin" predict --checkpoint "$dir/train/best.safetensors" --data "$work/data" --split "$split" "$@" \
        --out "$dir/pred-$name" --gt-out "$work/gt-$split" >> "$dir.log" 2>&1
    "$bin" eval --pred "$dir/pred-$name" --gt "$work/gt-$split" --json "$dir/$name.json.tmp" > /dev/null
    mv "$dir/$name.json.tmp" "$dir/$name.json"
    rm -rf "$dir/pred-$name"
}
smoke=(--smoke 0 --alpha 0.5)
noise=(--base-error-mm 10 --base-error-seed 0)
for seed in 0 1 2; do
    runs=(ternausnet11:)
    for mm in "${candidates[@]}"; do runs+=("dual-vgg:$mm"); done
    for run in "${runs[@]}"; do
        model=${run%%:*}
        mm=${run#*:}
        extra=()
        dir=$work/$model-$seed
        if [ -n "$mm" ]; then
            extra=(--jitter-mm "$mm")
            dir=$work/$model-${mm}mm-$seed
        fi
        if [ ! -f "$dir.json" ]; then
            echo "seed $seed: $model ${mm:+jitter $mm mm}" >&2
            rm -rf "$dir/train"
            "$bin" train --data "$work/data" --model "$model" --width 0.125 --size 128x160 --epochs 12 --batch 4 \
                --seed "$seed" "${extra[@]}" --out "$dir/train" 2> "$dir.log" > "$dir.json.tmp"
            mv "$dir.json.tmp" "$dir.json"
        fi
        for split in val test; do
            score "$dir" "$split-clean" "$split"
            score "$dir" "$split-smoke" "$split" "${smoke[@]}"
            if [ -n "$mm" ]; then
                score "$dir" "$split-clean-10mm" "$split" "${noise[@]}"
                score "$dir" "$split-smoke-10mm" "$split" "${smoke[@]}" "${noise[@]}"
            fi
        done
    done
done
python3 - "$work" "$(git rev-parse --short HEAD)" "$(date -u +%Y-%m-%d)" "${candidates[@]}" \
    > docs/jitter-selection.md.tmp <<'EOF'
import json, statistics, sys
work, commit, day = sys.argv[1:4]
candidates = [int(c) for c in sys.argv[4:]]
default = 6
seeds = [0, 1, 2]
def iou(run, seed, name):
    with open(f"{work}/{run}-{seed}/{name}.json") as f:
        return 100.0 * json.load(f)["overall"]["iou"]["median"]
dual = lambda mm: f"dual-vgg-{mm}mm"
tern = "ternausnet11"
def checks(split, mm, seed):
    s0, s10 = iou(dual(mm), seed, f"{split}-smoke"), iou(dual(mm), seed, f"{split}-smoke-10mm")
    t = iou(tern, seed, f"{split}-smoke")
    return s0, s10, t, s10 - t >= -1, s0 - s10 >= 2
passes = {mm: sum(a and b for *_, a, b in (checks("val", mm, s) for s in seeds)) for mm in candidates}
v0 = {mm: statistics.median(iou(dual(mm), s, "val-smoke") for s in seeds) for mm in candidates}
most = max(passes.values())
tied = [mm for mm in candidates if passes[mm] == most]
chosen = default if default in tied else max(tied, key=lambda mm: v0[mm])
yes = lambda b: "yes" if b else "**no**"
print("# The recipe's kinematic jitter: chosen on the validation videos")
print()
print(f"Generated by `docs/jitter_selection.sh` at commit `{commit}` on {day}. The training recipe renders its")
print("misaligned masks from perturbed kinematics: every PSM base moved by up to the range below (and turned by up to")
print("2°, its first joints' zeros shifted by up to 1° and 2 mm). The README command's check at +10 mm of base error")
print("(dual-vgg with smoke ≥ the best image-only network − 1, and ≥ 2 points below its own 0 mm score) asks for a")
print("network that follows its mask without collapsing when the mask is wrong; the range decides how wrong the masks")
print("it trains on are. Candidates: " + ", ".join(f"{mm} mm" for mm in candidates) + f" ({default} mm, the default until now).")
print()
print("Each is dual-vgg trained with the README command's dataset and settings (width 0.125, 128×160, 12 epochs,")
print("batch 4, the recipe) for training seeds 0, 1, 2, beside TernausNet-11 trained the same way (the jitter does")
print("not touch a network that reads no mask). Scores are median IoU (%) of each best checkpoint by `kinseg")
print("predict` and `kinseg eval` (threshold 0.3), with the README command's smoke (seed 0, α 0.5), with the recorded")
print("masks (0 mm) and with masks rendered again with 10 mm of added base error in the noise study's directions")
print("(`--base-error-mm 10 --base-error-seed 0`).")
print()
print("**The rule, fixed before any run:** a (candidate, seed) passes when, on the validation frames with smoke,")
print("dual-vgg at +10 mm ≥ TernausNet-11 − 1 and dual-vgg at 0 mm − dual-vgg at +10 mm ≥ 2. The chosen candidate")
print(f"passes in the most seeds; among equals, the default ({default} mm) if it is one of them, else the one with the")
print("highest median over seeds of dual-vgg's validation score with smoke at 0 mm.")
print()
print("## Validation frames, with smoke (the rule reads these alone)")
print()
print("| jitter | seed | dual-vgg, 0 mm | dual-vgg, +10 mm | TernausNet-11 | +10 mm − TernausNet-11 (≥ −1) | 0 mm − (+10 mm) (≥ 2) | dual-vgg clean, 0 mm |")
print("|---:|---:|---:|---:|---:|---:|---:|---:|")
for mm in candidates:
    for s in seeds:
        s0, s10, t, a, b = checks("val", mm, s)
        print(f"| {mm} mm | {s} | {s0:.2f} | {s10:.2f} | {t:.2f} | {s10 - t:+.2f} ({yes(a)}) | {s0 - s10:+.2f} ({yes(b)}) | {iou(dual(mm), s, 'val-clean'):.2f} |")
print()
for mm in candidates:
    print(f"- {mm} mm: passes in {passes[mm]} of {len(seeds)} seeds; median dual-vgg validation score with smoke at 0 mm {v0[mm]:.2f}.")
print()
print(f"**Chosen: {chosen} mm.**")
print()
print("## Test frames (after the choice, for the record: nothing above reads them)")
print()
print("The README command's checks on the test videos for every candidate; margins are over TernausNet-11 trained")
print("with the same seed.")
print()
print("| jitter | seed | clean | smoke | smoke, +10 mm | clean margin | smoke margin | +10 mm − TernausNet-11, smoke (≥ −1) | 0 mm − (+10 mm), smoke (≥ 2) |")
print("|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
for mm in candidates:
    for s in seeds:
        c, m = iou(dual(mm), s, "test-clean"), iou(dual(mm), s, "test-smoke")
        s0, s10, t, a, b = checks("test", mm, s)
        mc = c - iou(tern, s, "test-clean")
        print(f"| {mm} mm | {s} | {c:.2f} | {m:.2f} | {s10:.2f} | {mc:+.2f} | {m - t:+.2f} | {s10 - t:+.2f} | {s0 - s10:+.2f} |")
print()
for mm in candidates:
    both10 = [s for s in seeds if all(checks("test", mm, s)[3:])]
    margins = [s for s in seeds
               if iou(dual(mm), s, "test-clean") - iou(tern, s, "test-clean") >= 2
               and iou(dual(mm), s, "test-smoke") - iou(tern, s, "test-smoke") >= 5]
    name = lambda ss: ("seed " if len(ss) == 1 else "seeds ") + ", ".join(map(str, ss)) if ss else "no seed"
    print(f"- {mm} mm on the test videos: both +10 mm checks hold in {name(both10)}; clean margin ≥ +2 and"
          f" smoke margin ≥ +5 together in {name(margins)}.")
print()
print("TernausNet-11 on the test videos: " + "; ".join(
    f"seed {s} {iou(tern, s, 'test-clean'):.2f} clean, {iou(tern, s, 'test-smoke'):.2f} smoke" for s in seeds) + ".")
EOF
mv docs/jitter-selection.md.tmp docs/jitter-selection.md
echo "wrote docs/jitter-selection.md"
