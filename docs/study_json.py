"""Imported by the study scripts' page generators in docs/ (seed_spread.sh, calibrated_training.sh,
jitter_selection.sh, mask_keep_selection.sh): reading a run's JSON files and comparing two runs' numbers."""
import json


def load(path):
    """A JSON file's value."""
    with open(path) as f:
        return json.load(f)


def median_iou(path):
    """The overall median IoU, in %, of a `kinseg eval` JSON file."""
    return 100.0 * load(path)["overall"]["iou"]["median"]


def leaves(v, path=()):
    """Every number in a JSON value, by its path."""
    if isinstance(v, dict):
        for k, x in v.items():
            yield from leaves(x, path + (k,))
    elif isinstance(v, list):
        for i, x in enumerate(v):
            yield from leaves(x, path + (i,))
    elif isinstance(v, (int, float)) and not isinstance(v, bool):
        yield path, float(v)


def same(a, b, tol=1e-9):
    """Whether two JSON values hold the same numbers at the same paths, each within `tol`."""
    la, lb = dict(leaves(a)), dict(leaves(b))
    return la.keys() == lb.keys() and all(abs(la[k] - lb[k]) < tol for k in la)


def print_demoted(path):
    """A markdown file, printed with every heading one level down (a run's report inside a study's page)."""
    with open(path) as f:
        for line in f:
            print(("#" + line) if line.startswith("#") else line, end="")


def by_seed(summary):
    """A `kinseg compare` summary's per-seed entries, by training seed."""
    return {row["seed"]: row for row in summary["per_seed"]}
