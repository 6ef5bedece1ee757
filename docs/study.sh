# Sourced by the study scripts in docs/ that keep their runs in a WORK folder (jitter_selection.sh,
# mask_keep_selection.sh, smoke_ablation.sh, dual_selection.sh, training_budget.sh, seed_spread.sh,
# calibrated_training.sh): the README command's test conditions, the release build, the WORK folder holding its
# dataset, a training run, and a checkpoint's score. Their page generators read the runs' JSON files with
# docs/study_json.py.

# The README command's test conditions, as `kinseg predict` options: its fBm smoke (seed 0, α 0.5), and its noise
# study's +10 mm of added base error (the directions it draws for the data seed 0).
study_smoke=(--smoke 0 --alpha 0.5)
study_noise=(--base-error-mm 10 --base-error-seed 0)

# study_setup [WORK]: builds the release binary (sets `bin`) and sets `work` to WORK (created; what it holds is kept)
# or to a temporary folder removed on exit; synthesises the README command's dataset (14 videos × 40 frames, seed
# 0) into `$work/data` unless it is there.
study_setup() {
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
}

# study_train DIR MODEL SEED [TRAIN OPTION…]: `kinseg train` of MODEL on the dataset with the README command's
# training settings (width 0.125, 128×160, 12 epochs, batch 4, the recipe) and training seed SEED into DIR/train,
# its summary line into DIR.json (written last, by a rename), its progress into DIR.log, unless DIR.json is there.
study_train() {
    local dir=$1 model=$2 seed=$3
    shift 3
    [ -f "$dir.json" ] && return
    echo "seed $seed: $model $*" >&2
    rm -rf "$dir/train"
    "$bin" train --data "$work/data" --model "$model" --width 0.125 --size 128x160 --epochs 12 --batch 4 \
        --seed "$seed" "$@" --out "$dir/train" 2> "$dir.log" > "$dir.json.tmp"
    mv "$dir.json.tmp" "$dir.json"
}

# study_candidates OPTION TAG CANDIDATE…: for training seeds 0, 1 and 2, TernausNet-11 (the README command's best
# image-only network, which no mask option touches) into $work/ternausnet11-SEED, and dual-vgg with `OPTION
# CANDIDATE` per candidate into $work/dual-vgg-T-SEED, T being TAG (a printf format) applied to the candidate; each
# trained by study_train, and each best checkpoint scored on the validation and test videos, clean and with the
# smoke (SPLIT-clean, SPLIT-smoke), dual-vgg also with +10 mm of base error (SPLIT-clean-10mm, SPLIT-smoke-10mm).
study_candidates() {
    local option=$1 tag=$2 seed c dir split run
    shift 2
    for seed in 0 1 2; do
        for c in "" "$@"; do
            if [ -z "$c" ]; then
                dir=$work/ternausnet11-$seed
                study_train "$dir" ternausnet11 "$seed"
            else
                # shellcheck disable=SC2059 # the tag is the format
                dir=$work/dual-vgg-$(printf "$tag" "$c")-$seed
                study_train "$dir" dual-vgg "$seed" "$option" "$c"
            fi
            run=("$dir/train/best.safetensors" "$dir.log" "$dir")
            for split in val test; do
                study_score "${run[@]}" "$split-clean" "$split"
                study_score "${run[@]}" "$split-smoke" "$split" "${study_smoke[@]}"
                if [ -n "$c" ]; then
                    study_score "${run[@]}" "$split-clean-10mm" "$split" "${study_noise[@]}"
                    study_score "${run[@]}" "$split-smoke-10mm" "$split" "${study_smoke[@]}" "${study_noise[@]}"
                fi
            done
        done
    done
}

# study_score CHECKPOINT LOG DIR NAME SPLIT [PREDICT OPTION…]: `kinseg predict` of CHECKPOINT on SPLIT of the
# dataset (with the options given) and `kinseg eval` against its ground truth, into DIR/NAME.json, unless that file
# is there (it is written last, by a rename). The predictions are removed afterwards; predict's output goes to LOG.
study_score() {
    local checkpoint=$1 log=$2 dir=$3 name=$4 split=$5
    shift 5
    [ -f "$dir/$name.json" ] && return
    "$bin" predict --checkpoint "$checkpoint" --data "$work/data" --split "$split" "$@" \
        --out "$dir/pred-$name" --gt-out "$work/gt-$split" >> "$log" 2>&1
    "$bin" eval --pred "$dir/pred-$name" --gt "$work/gt-$split" --json "$dir/$name.json.tmp" > /dev/null
    mv "$dir/$name.json.tmp" "$dir/$name.json"
    rm -rf "$dir/pred-$name"
}
