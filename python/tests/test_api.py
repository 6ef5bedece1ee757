"""The package's surface: the stubs match the compiled signatures, every public object has a docstring, and
malformed inputs of every kind raise TypeError / ValueError / OSError, never a panic."""

import ast
import inspect
from pathlib import Path

import numpy as np
import pytest

import kinseg
import kinseg._kinseg as core

STUB = Path(kinseg.__file__).with_name("_kinseg.pyi")


def stub_signatures():
    """name → (params, kw-only params, defaults) from the .pyi, for functions and methods."""
    tree = ast.parse(STUB.read_text())
    out = {}

    def params(fn):
        a = fn.args
        pos = [p.arg for p in a.posonlyargs + a.args if p.arg not in ("self", "cls")]
        kw = [p.arg for p in a.kwonlyargs]
        defaults = {}
        for p, d in zip((a.posonlyargs + a.args)[::-1], a.defaults[::-1]):
            defaults[p.arg] = ast.literal_eval(d)
        for p, d in zip(a.kwonlyargs, a.kw_defaults):
            if d is not None:
                defaults[p.arg] = ast.literal_eval(d)
        return pos, kw, defaults

    for node in tree.body:
        if isinstance(node, ast.FunctionDef):
            out[node.name] = params(node)
        elif isinstance(node, ast.ClassDef):
            for item in node.body:
                if isinstance(item, ast.FunctionDef) and not any(
                    isinstance(d, ast.Name) and d.id == "property" for d in item.decorator_list
                ):
                    out[f"{node.name}.{item.name}"] = params(item)
    return out


def runtime_signature(obj):
    sig = inspect.signature(obj)
    pos = [p.name for p in sig.parameters.values() if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD) and p.name not in ("self", "$self")]
    kw = [p.name for p in sig.parameters.values() if p.kind == p.KEYWORD_ONLY]
    defaults = {p.name: p.default for p in sig.parameters.values() if p.default is not p.empty}
    return pos, kw, defaults


def test_stubs_match_the_compiled_signatures():
    stubs = stub_signatures()
    checked = 0
    for name in kinseg.__all__:
        obj = getattr(kinseg, name)
        if inspect.isclass(obj):
            if obj.__text_signature__ is not None:
                assert runtime_signature(obj) == stubs[f"{name}.__new__"], name
                checked += 1
            for attr, member in vars(obj).items():
                if attr.startswith("__") or not callable(member):
                    continue
                fn = getattr(obj, attr)
                assert f"{name}.{attr}" in stubs, f"{name}.{attr} has no stub"
                assert runtime_signature(fn) == stubs[f"{name}.{attr}"], f"{name}.{attr}"
                checked += 1
        elif callable(obj):
            assert name in stubs, f"{name} has no stub"
            assert runtime_signature(obj) == stubs[name], name
            checked += 1
    assert checked > 40
    assert (STUB.parent / "py.typed").is_file()


def test_every_public_object_is_documented():
    for name in kinseg.__all__:
        obj = getattr(kinseg, name)
        if callable(obj):
            assert obj.__doc__ and len(obj.__doc__) > 20, name
        if inspect.isclass(obj):
            for attr, member in vars(obj).items():
                if not attr.startswith("_"):
                    assert getattr(member, "__doc__", None), f"{name}.{attr}"
    assert kinseg.__version__ == core.__version__
    from kinseg import torch as kt

    assert kt.KinsegDataset.__doc__ and kt.__doc__


ODD_ARRAYS = [
    None,
    "text",
    3,
    [],
    [[1, 2], [3]],
    np.zeros(0),
    np.zeros((0, 0, 0, 3), np.uint8),
    np.zeros((2, 3), np.uint8),
    np.zeros((2, 3, 4, 3, 1), np.uint8),
    np.zeros((4, 5, 3), np.float64),
    np.zeros((4, 5, 3), np.int16),
    np.zeros((4, 10, 3), np.uint8)[:, ::2],
    np.zeros((4, 5, 3), np.uint8)[::-1],
    np.full((2, 7), np.nan),
    np.zeros((2, 7), complex),
    np.zeros((1 << 20, 0, 3), np.uint8),
    object(),
]


@pytest.mark.parametrize("bad", ODD_ARRAYS, ids=lambda a: type(a).__name__ + str(getattr(a, "shape", "")))
def test_malformed_inputs_raise_python_errors(bad):
    cam = kinseg.Camera().resized(32, 24)
    ok_rgb = np.zeros((4, 5, 3), np.uint8)
    calls = [
        lambda: kinseg.fk("psm", bad),
        lambda: kinseg.fk("ecm", bad),
        lambda: kinseg.render_masks(bad, camera=cam),
        lambda: kinseg.render_masks(np.zeros(7), bad, camera=cam),
        lambda: kinseg.render_masks(np.zeros(7), camera=cam, ecm_q=bad),
        lambda: kinseg.render_masks(np.zeros(7), camera=cam, out=bad),
        lambda: kinseg.groundtruth(bad, ok_rgb),
        lambda: kinseg.groundtruth(ok_rgb, bad),
        lambda: kinseg.smoke(bad),
        lambda: kinseg.eval(bad, np.zeros((2, 3), np.uint8)),
        lambda: kinseg.eval(np.zeros((2, 3), np.uint8), bad),
        lambda: kinseg.summary(bad),
        lambda: kinseg.wilcoxon(bad, [1.0]),
        lambda: kinseg.write_png("/nonexistent-dir/x.png", bad),
        lambda: kinseg.Preprocess(8, 8, crop=None).frame(bad),
        lambda: kinseg.Preprocess(8, 8, crop=None).mask(bad),
        lambda: kinseg.Rig().base_in_camera("PSM1", bad),
        lambda: kinseg.Rig().with_base_offset("PSM1", bad),
        lambda: kinseg.Camera().project(bad),
    ]
    for call in calls:
        try:
            call()
        except (TypeError, ValueError, OSError, OverflowError):
            pass
        # Anything else (pyo3's PanicException derives from BaseException) fails the test.


def test_values_at_the_edges():
    assert kinseg.render_masks(np.zeros(7), camera=kinseg.Camera.from_intrinsics(10, 10, 0, 0, 1, 1)).shape == (1, 1)
    with pytest.raises(ValueError, match="camera field `width`"):
        kinseg.Camera.from_intrinsics(10, 10, 0, 0, 100_000, 1)
    with pytest.raises(OverflowError):
        kinseg.Camera.from_intrinsics(10, 10, 0, 0, -1, 1)
    with pytest.raises(ValueError, match="translation_m: inf is not a finite number"):
        kinseg.Rig().with_base_offset("PSM1", [np.inf, 0, 0])
    with pytest.raises(ValueError, match="rotation: rotation is not a rotation matrix"):
        kinseg.Rig().with_base_offset("PSM1", [0, 0, 0], rotation=np.eye(3) * 2)
    np.testing.assert_allclose(
        kinseg.Rig().with_base_offset("PSM1", [0, 0, 0], rotation=np.eye(3)).base_in_camera("PSM1"),
        kinseg.Rig().base_in_camera("PSM1"),
        atol=1e-15,
    )
