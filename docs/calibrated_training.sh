#!/usr/bin/env bash
# Regenerates docs/calibrated-training.md and docs/calibrated-training/{summary,recorded-summary}.json (the run with
# calibrated training kinematics, and the baseline's): does the dual network learn to use its mask better when its
# training masks are drawn from kinematics calibrated to the training labels?
#
# The README command trains on masks drawn from the recorded kinematics, which place the tools a few millimetres
# off, and the recipe misaligns them further: the network never sees a mask that is right, and it gains nothing
# from a right one at test time (docs/results-calibrated.md: test-time calibration brings the masks close to the
# oracle, and dual-vgg's scores stay where they were).
# A user with labelled training videos can correct their kinematics first (`kinseg calibrate --target
# ground-truth`, which reads only the training videos' labels). This study does that for the training split of the
# README command's dataset (14 videos × 40 frames, seed 0), draws the training videos' simulated masks again from the
# corrected rigs (`kinseg render`, the renderer the dataset's masks come from), and runs the README command's
# comparison (seeds 0, 1, 2, noise levels 0, 2, 5, 10 mm) on that dataset. The validation and test videos keep their
# recorded kinematics, as a user's new recordings would: the validation frames (the recipe's selection criterion)
# see masks as wrong as the test frames do.
#
# The rule, fixed before this study was first run: the README command would train on calibrated kinematics if
# dual-vgg's selection criterion (its best mean validation IoU over the clean and corrupted validation frames) is
# higher with the calibrated training kinematics than with the recorded ones in each of the three seeds. The test
# rows are scored after the rule is applied and only reported. The same comparison also runs on the dataset as it
# is, on the same machine, as the baseline. The image-only networks read no mask, so they must come out the same in
# both runs (checked below).
#
# Usage: docs/calibrated_training.sh [WORK]: WORK keeps the run (a finished run is reused, an interrupted one
# resumed). Takes about 35 to 60 minutes on 2 cores (the CPU's vector unit decides), build apart.
set -euo pipefail
cd "$(dirname "$0")/.."
. docs/study.sh
study_setup "$@"
data=$work/calibrated-data
if [ ! -f "$data/manifest.toml" ]; then
    rm -rf "$data.tmp" "$work/cal"
    cp -r "$work/data" "$data.tmp"
    "$bin" calibrate --data "$data.tmp" --target ground-truth --split train --out "$work/cal" > "$work/cal.log" 2>&1 ||
        { tail -n 20 "$work/cal.log" >&2; exit 1; }
    for dir in "$work"/cal/video*/; do
        v=$(basename "$dir")
        vd=$data.tmp/$v
        cp "$dir/rig.toml" "$vd/rig.toml"
        rm -rf "$vd/simulation"
        "$bin" render --psm1 "$vd/kinematics/psm1.txt" --psm2 "$vd/kinematics/psm2.txt" \
            --ecm "$vd/kinematics/ecm.txt" --rig "$vd/rig.toml" --camera "$vd/camera.toml" \
            --layout joints-by-rows --out "$vd/simulation" >> "$work/cal.log"
    done
    mv "$data.tmp" "$data"
fi
# Both arms run here, on one machine: across CPUs with different vector units training gives other weights
# (docs/results-synthetic.md), so the README command's own numbers are the baseline only on a machine like its own.
for arm in run:$data recorded-run:$work/data; do
    out=$work/${arm%%:*}
    if [ ! -f "$out/summary.json" ]; then
        "$bin" compare --data "${arm#*:}" --seeds 0,1,2 --kinematic-noise 0,2,5,10 --resume --out "$out" \
            > "$out.log" 2>&1 || { tail -n 20 "$out.log" >&2; exit 1; }
    fi
done
# Test-time calibration as well (`kinseg compare --calibrate`: each test video's kinematics corrected from the
# predictions of the image-only network best on validation, never the ground truth), on copies of both runs with
# their checkpoints reused (--resume trains no further), at the noise levels 0 and 10 mm. Reported only.
for arm in run:$data recorded-run:$work/data; do
    src=$work/${arm%%:*}
    out=$src-testcal
    if [ ! -f "$out/summary.json" ]; then
        [ -d "$out.tmp" ] || cp -r "$src" "$out.tmp"
        "$bin" compare --data "${arm#*:}" --seeds 0,1,2 --kinematic-noise 0,10 --calibrate --resume --out "$out.tmp" \
            > "$out.log" 2>&1 || { tail -n 20 "$out.log" >&2; exit 1; }
        mv "$out.tmp" "$out"
    fi
done
python3 - "$work" "$(git rev-parse --short HEAD)" "$(date -u +%Y-%m-%d)" > docs/calibrated-training.md.tmp <<'EOF'
import csv, statistics, sys
sys.path.insert(0, "docs")
from study_json import by_seed, load, print_demoted, same  # noqa: E402
work, commit, day = sys.argv[1:4]
ours, base = load(f"{work}/run/summary.json"), load(f"{work}/recorded-run/summary.json")
ours_r, base_r = load(f"{work}/run/report.json"), load(f"{work}/recorded-run/report.json")
docs = load("docs/results-synthetic/summary.json")
docs_r = load("docs/results-synthetic/report.json")
assert ours["seeds"] == base["seeds"], f"seeds {ours['seeds']}, the baseline's {base['seeds']}"
seeds = ours["seeds"]
ref = ours["reference"]
assert ref == base["reference"] == docs["reference"], f"proposed method {ref}, the README command's {docs['reference']}"
with open(f"{work}/cal/summary.csv") as f:
    cal = list(csv.DictReader(f))
o, r = by_seed(ours), by_seed(base)
image_only = sorted(m for m in o[seeds[0]]["clean"] if m not in (ref, "sim-only", "oracle"))
unit = lambda rep: sorted({x["provenance"]["vector_unit"] for x in rep["per_seed"].values()})
val_iou = lambda rep, s, m: rep["per_seed"][str(s)]["training"][m]["best_val_iou"]
def same_image_only(s):
    for m in image_only:
        for cond in ("clean", "smoke", "occluded"):
            if abs(o[s][cond][m] - r[s][cond][m]) > 1e-9:
                return False
        if abs(val_iou(ours_r, s, m) - val_iou(base_r, s, m)) > 1e-9:
            return False
    return True
crit = {s: (val_iou(base_r, s, ref), val_iou(ours_r, s, ref)) for s in seeds}
adopt = all(c > b for b, c in crit.values())
print("# Training on calibrated kinematics: a study")
print()
print(f"Generated by `docs/calibrated_training.sh` at commit `{commit}` on {day}. The README command's comparison (seeds")
print(f"{', '.join(map(str, seeds))}, its settings, test conditions and noise levels) on its dataset with one change: the")
print("training videos' kinematics are corrected first by `kinseg calibrate --target ground-truth` (their labels only),")
print("and their simulated masks drawn again from the corrected rigs. The validation and test videos keep their recorded")
print("kinematics. The same comparison on the dataset as it is, run on the same machine, is the baseline (\"recorded\").")
print("The rule, fixed in the script before it was first run: the README command would train on calibrated")
print(f"kinematics if {ref}'s selection criterion is higher with them in each seed; the test rows are only reported.")
print()
print(f"Both runs were made here (vector unit {', '.join(unit(ours_r))}; the README command's run: "
      f"{', '.join(unit(docs_r))}). The run on the dataset as it is equals the README command's "
      "(`docs/results-synthetic/summary.json`, every number of each seed to 1e-9): "
      + ("yes." if same(base["per_seed"], docs["per_seed"]) else
         "no: training on another vector unit gives other weights, so the comparison below is between the two runs "
         "made here."))
print()
print("## The training videos' calibration")
print()
print("Median IoU of the simulated masks with the ground truth at full resolution, before and after, and the corrected")
print("bases' distance from the true ones (`rig_true.toml`, evaluation only), per arm.")
print()
print("| video | mask IoU, recorded | mask IoU, calibrated | PSM1 error (mm), before → after | PSM2 error (mm), before → after |")
print("|---|---:|---:|---|---|")
for row in cal:
    print(f"| {row['video']} | {float(row['median_iou_before']):.3f} | {float(row['median_iou_after']):.3f} "
          f"| {float(row['psm1_error_before_mm']):.2f} → {float(row['psm1_error_mm']):.2f} "
          f"| {float(row['psm2_error_before_mm']):.2f} → {float(row['psm2_error_mm']):.2f} |")
print()
print(f"## The rule: {ref}'s selection criterion")
print()
print("Best mean validation IoU over the clean and the corrupted validation frames (the same frames and corruption in")
print("both runs).")
print()
print("| seed | recorded training kinematics | calibrated training kinematics | higher |")
print("|---:|---:|---:|---|")
for s in seeds:
    b, c = crit[s]
    print(f"| {s} | {b:.4f} | {c:.4f} | {'calibrated' if c > b else 'recorded'} |")
print()
print(f"Higher with calibrated training kinematics in every seed: **{'yes' if adopt else 'no'}**, so the README command "
      f"{'would train on calibrated kinematics' if adopt else 'keeps its recorded kinematics'}.")
print()
print(f"The image-only networks ({', '.join(image_only)}) read no mask: their selection criteria and test medians are the")
print(f"same in both runs in every seed (to 1e-9): {'yes' if all(same_image_only(s) for s in seeds) else '**no**'}.")
print()
print("## Test rows, after the rule")
print()
print(f"Median IoU (%) of {ref} per seed; the margins are over the best image-only network of the seed, the costs are")
print("the recorded masks' score minus the zeroed masks' (with smoke), and the +10 mm drop is with smoke.")
print()
def best(row, cond):
    """The best image-only network's median in a seed's row."""
    return max(row[cond][m] for m in image_only)
def margin(row, cond, method=ref):
    return row[cond][method] - best(row, cond)
def print_table(cols, arms, signed):
    """One row per arm and seed, then one median row per arm; `signed` columns print with their sign."""
    fmt = lambda c, v: f"{v:+.2f}" if signed(c) else f"{v:.2f}"
    print("| training kinematics | seed | " + " | ".join(c for c, _ in cols) + " |")
    print("|---|---:|" + "---:|" * len(cols))
    for label, rows in arms:
        for s in seeds:
            print(f"| {label} | {s} | " + " | ".join(fmt(c, f(rows[s])) for c, f in cols) + " |")
    for label, rows in arms:
        print(f"| {label} | median | " + " | ".join(
            fmt(c, statistics.median(f(rows[s]) for s in seeds)) for c, f in cols) + " |")
cols = [("clean", lambda x: x["clean"][ref]), ("smoke", lambda x: x["smoke"][ref]),
        ("margin clean", lambda x: margin(x, "clean")), ("margin smoke", lambda x: margin(x, "smoke")),
        ("margin occluded", lambda x: margin(x, "occluded")),
        ("zero-mask cost, smoke", lambda x: x["smoke"][ref] - x["zero_mask"]["smoke"][ref]),
        ("+10 mm − best image-only, smoke", lambda x: x["noise_mm"]["10"]["smoke"][ref] - best(x, "smoke")),
        ("+10 mm drop, smoke", lambda x: x["smoke"][ref] - x["noise_mm"]["10"]["smoke"][ref])]
print_table(cols, (("recorded", r), ("calibrated", o)), lambda c: c.startswith(("margin", "+10 mm −")))
print()
cal_o = by_seed(load(f"{work}/run-testcal/summary.json"))
cal_r = by_seed(load(f"{work}/recorded-run-testcal/summary.json"))
cref, csim = f"{ref} (calibrated)", "sim-only (calibrated)"
def resumed_same(c, base):
    """The resumed runs test the same checkpoints: their rows without calibration equal the runs' own."""
    return all(abs(c[s][cond][m] - base[s][cond][m]) < 1e-9
               for s in seeds for cond in ("clean", "smoke") for m in base[s][cond])
print("## With test-time calibration as well")
print()
print("`kinseg compare --calibrate` on copies of both runs, their checkpoints reused, noise levels 0 and 10 mm: each test")
print("video's kinematics are corrected from the predictions of the image-only network best on validation (never the")
print(f"ground truth) and the masks drawn again, for \"{csim}\" and \"{cref}\". A method that reads an image-only")
print("network's output, not the README command's; reported only. The resumed runs' rows without calibration equal the")
print(f"runs' own in every seed: {'yes' if resumed_same(cal_o, o) and resumed_same(cal_r, r) else '**no**'}. Median IoU (%); the")
print(f"margins are {cref}'s, over the seed's best image-only network and over {csim}.")
print()
ccols = [("clean", lambda x: x["clean"][cref]), ("smoke", lambda x: x["smoke"][cref]),
         (f"{csim}, clean", lambda x: x["clean"][csim]), (f"{csim}, smoke", lambda x: x["smoke"][csim]),
         ("margin clean", lambda x: margin(x, "clean", cref)), ("margin smoke", lambda x: margin(x, "smoke", cref)),
         (f"− {csim}, smoke", lambda x: x["smoke"][cref] - x["smoke"][csim]),
         ("+10 mm, smoke", lambda x: x["noise_mm"]["10"]["smoke"][cref])]
print_table(ccols, (("recorded", cal_r), ("calibrated", cal_o)), lambda c: c.startswith(("margin", "−")))
print()
print("## The baseline's checks")
print()
print("The table of checks of the run on the dataset as it is (its `report.md`); the calibrated run's own follows in its")
print("report below.")
print()
with open(f"{work}/recorded-run/report.md") as f:
    lines = f.read().split("\n")
start = lines.index("## Checks of the claim, per seed") + 2
end = next(i for i in range(start, len(lines)) if not lines[i].startswith("|"))
print("\n".join(lines[start:end]))
print()
print("The run's own report follows (`kinseg compare`'s `report.md`, headings one level down; the per-seed reports it")
print("names stay in WORK). The machine-readable summaries: [`calibrated-training/summary.json`](calibrated-training/summary.json),")
print("and the baseline's [`calibrated-training/recorded-summary.json`](calibrated-training/recorded-summary.json).")
print()
print_demoted(f"{work}/run/report.md")
EOF
mkdir -p docs/calibrated-training
cp "$work/run/summary.json" docs/calibrated-training/summary.json.tmp
cp "$work/recorded-run/summary.json" docs/calibrated-training/recorded-summary.json.tmp
mv docs/calibrated-training.md.tmp docs/calibrated-training.md
mv docs/calibrated-training/summary.json.tmp docs/calibrated-training/summary.json
mv docs/calibrated-training/recorded-summary.json.tmp docs/calibrated-training/recorded-summary.json
echo "wrote docs/calibrated-training.md"
