//! Correctness of the fast kernels: against PyTorch (tests/fixtures/kernels.safetensors, made by
//! tests/fixtures/make_kernel_fixtures.py), against finite differences (f64, every element of every input),
//! against naive loops on sizes that span several im2col chunks, and bitwise against themselves on one thread.
#![allow(clippy::unwrap_used)]

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::layers::batch_norm;
use crate::ops::conv::{
    conv, conv_forward_and_weight_grad, ConvGeom, ConvKind, ConvSpec, Job, Kernel, CHUNK_ELEMS,
};
use crate::ops::pool::max_pool;

fn fixtures() -> HashMap<String, Tensor> {
    let p =
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/kernels.safetensors");
    candle_core::safetensors::load(p, &Device::Cpu).unwrap()
}

/// max |a − b| / max |b|.
fn rel(a: &Tensor, b: &Tensor) -> f64 {
    assert_eq!(a.dims(), b.dims());
    let a = a.to_dtype(DType::F64).unwrap();
    let b = b.to_dtype(DType::F64).unwrap();
    let d = (&a - &b)
        .unwrap()
        .abs()
        .unwrap()
        .max_all()
        .unwrap()
        .to_scalar::<f64>()
        .unwrap();
    let s = b
        .abs()
        .unwrap()
        .max_all()
        .unwrap()
        .to_scalar::<f64>()
        .unwrap();
    d / s.max(1e-30)
}

fn rand_tensor(shape: &[usize], seed: u64) -> Tensor {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n: usize = shape.iter().product();
    let v: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect();
    Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
}

/// Checks the gradients of the scalar `f(inputs)` with respect to every element of every input (f64) against
/// central differences; relative tolerance `tol`.
fn check_grads(inputs: &[Tensor], f: &dyn Fn(&[Tensor]) -> Tensor, tol: f64) {
    let vars: Vec<Var> = inputs
        .iter()
        .map(|t| Var::from_tensor(t).unwrap())
        .collect();
    let ts: Vec<Tensor> = vars.iter().map(|v| v.as_tensor().clone()).collect();
    let grads = f(&ts).backward().unwrap();
    let h = 1e-6;
    for (k, v) in vars.iter().enumerate() {
        let base: Vec<f64> = inputs[k].flatten_all().unwrap().to_vec1().unwrap();
        // An input the output does not depend on has no gradient: zero.
        let g: Vec<f64> = match grads.get(v.as_tensor()) {
            Some(g) => g.flatten_all().unwrap().to_vec1().unwrap(),
            None => vec![0.0; base.len()],
        };
        let mut worst: f64 = 0.0;
        for i in 0..base.len() {
            let eval = |d: f64| {
                let mut b = base.clone();
                b[i] += d;
                let mut xs = inputs.to_vec();
                xs[k] = Tensor::from_vec(b, inputs[k].dims(), &Device::Cpu).unwrap();
                f(&xs).to_scalar::<f64>().unwrap()
            };
            let fd = (eval(h) - eval(-h)) / (2.0 * h);
            let err = (fd - g[i]).abs();
            if err > 1e-7 {
                worst = worst.max(err / (1e-6 + fd.abs().max(g[i].abs())));
            }
        }
        assert!(
            worst < tol,
            "input {k}: worst relative gradient error {worst}"
        );
    }
}

fn weighted_sum(y: &Tensor, seed: u64) -> Tensor {
    let w = rand_tensor(y.dims(), seed).to_dtype(y.dtype()).unwrap();
    (y * w).unwrap().sum_all().unwrap()
}

/// (name, transposed, n, cin, cout, k, stride, pad, (h, w), relu): as in make_kernel_fixtures.py.
type ConvCase = (
    &'static str,
    bool,
    usize,
    usize,
    usize,
    usize,
    usize,
    usize,
    (usize, usize),
    bool,
);
const CONVS: &[ConvCase] = &[
    ("conv3x3s2_8x9", false, 2, 3, 4, 3, 2, 1, (8, 9), false),
    ("conv3x3s1_7x5_relu", false, 2, 3, 5, 3, 1, 1, (7, 5), true),
    ("conv7x7s2p3_11x9", false, 2, 2, 3, 7, 2, 3, (11, 9), false),
    ("conv1x1s2_7x9", false, 1, 4, 3, 1, 2, 0, (7, 9), false),
    ("conv1x1s1_5x6", false, 2, 4, 3, 1, 1, 0, (5, 6), false),
    ("conv2x2p1_6x7", false, 2, 3, 2, 2, 1, 1, (6, 7), false),
    ("conv3x3p0_6x9_relu", false, 1, 2, 3, 3, 1, 0, (6, 9), true),
    ("convT4s2p1_3x5_relu", true, 2, 4, 3, 4, 2, 1, (3, 5), true),
    ("convT3s2p0_4x3", true, 2, 3, 2, 3, 2, 0, (4, 3), false),
];

fn spec_of(c: &ConvCase) -> ConvSpec {
    ConvSpec {
        kind: if c.1 {
            ConvKind::Transposed
        } else {
            ConvKind::Conv
        },
        k: c.5,
        stride: c.6,
        pad: c.7,
        relu: c.9,
    }
}

#[test]
fn conv_forward_and_gradients_match_pytorch() {
    let fx = fixtures();
    for c in CONVS {
        let get = |k: &str| fx[&format!("{}.{k}", c.0)].clone();
        for dt in [DType::F32, DType::F64] {
            let x = Var::from_tensor(&get("x").to_dtype(dt).unwrap()).unwrap();
            let w = Var::from_tensor(&get("w").to_dtype(dt).unwrap()).unwrap();
            let b = Var::from_tensor(&get("b").to_dtype(dt).unwrap()).unwrap();
            let y = conv(
                x.as_tensor(),
                w.as_tensor(),
                Some(b.as_tensor()),
                spec_of(c),
            )
            .unwrap();
            let dy = get("dy").to_dtype(dt).unwrap();
            let g = (&y * &dy).unwrap().sum_all().unwrap().backward().unwrap();
            // The reference is f64 rounded to f32: f32 kernels agree to ~1e-6, f64 ones to f32 rounding.
            let tol = if dt == DType::F32 { 1e-5 } else { 1e-6 };
            for (what, got) in [
                ("y", y.clone()),
                ("dx", g.get(x.as_tensor()).unwrap().clone()),
                ("dw", g.get(w.as_tensor()).unwrap().clone()),
                ("db", g.get(b.as_tensor()).unwrap().clone()),
            ] {
                let r = rel(&got, &get(what));
                assert!(r < tol, "{} {what} {dt:?}: relative error {r:e}", c.0);
            }
        }
    }
}

#[test]
fn conv_gradients_match_finite_differences() {
    for (i, c) in CONVS.iter().enumerate() {
        let (n, cin, cout, k, (h, w)) = (c.2, c.3, c.4, c.5, c.8);
        let wshape = if c.1 {
            [cin, cout, k, k]
        } else {
            [cout, cin, k, k]
        };
        let seed = 100 + 10 * i as u64;
        let inputs = [
            rand_tensor(&[n, cin, h, w], seed),
            rand_tensor(&wshape, seed + 1),
            rand_tensor(&[cout], seed + 2),
        ];
        let spec = spec_of(c);
        check_grads(
            &inputs,
            &|t| weighted_sum(&conv(&t[0], &t[1], Some(&t[2]), spec).unwrap(), seed + 3),
            1e-5,
        );
        // Without bias, too (the two-input op).
        check_grads(
            &inputs[..2],
            &|t| weighted_sum(&conv(&t[0], &t[1], None, spec).unwrap(), seed + 4),
            1e-5,
        );
    }
}

/// Direct loops: y = conv(x, w), and the gradients of ⟨dy, y⟩.
fn naive(g: &ConvGeom, x: &[f64], w: &[f64], dy: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let (mut y, mut dx, mut dw) = (
        vec![0.0; g.n * g.cout * g.ho * g.wo],
        vec![0.0; x.len()],
        vec![0.0; w.len()],
    );
    for n in 0..g.n {
        for co in 0..g.cout {
            for oy in 0..g.ho {
                for ox in 0..g.wo {
                    let yi = ((n * g.cout + co) * g.ho + oy) * g.wo + ox;
                    for ci in 0..g.cin {
                        for ky in 0..g.k {
                            for kx in 0..g.k {
                                let iy = (oy * g.stride + ky) as isize - g.pad as isize;
                                let ix = (ox * g.stride + kx) as isize - g.pad as isize;
                                if iy < 0 || ix < 0 || iy as usize >= g.h || ix as usize >= g.w {
                                    continue;
                                }
                                let xi = ((n * g.cin + ci) * g.h + iy as usize) * g.w + ix as usize;
                                let wi = ((co * g.cin + ci) * g.k + ky) * g.k + kx;
                                y[yi] += x[xi] * w[wi];
                                dx[xi] += w[wi] * dy[yi];
                                dw[wi] += x[xi] * dy[yi];
                            }
                        }
                    }
                }
            }
        }
    }
    (y, dx, dw)
}

#[test]
fn chunked_kernels_match_naive_loops_and_are_thread_count_independent() {
    // Both sizes need two im2col chunks (more than CHUNK_ELEMS patch elements per image).
    for (i, &(cin, cout, k, s, p, h, w)) in [(16, 4, 3, 1, 1, 130, 64), (32, 3, 3, 2, 1, 150, 130)]
        .iter()
        .enumerate()
    {
        let g = ConvGeom::new(2, cin, h, w, cout, k, s, p).unwrap();
        assert!(
            cin * k * k * g.wo * g.ho > CHUNK_ELEMS,
            "case {i} must span chunks"
        );
        let seed = 300 + 10 * i as u64;
        let x = rand_tensor(&[2, cin, h, w], seed);
        let wt = rand_tensor(&[cout, cin, k, k], seed + 1);
        let dy = rand_tensor(&[2, cout, g.ho, g.wo], seed + 2);
        let v = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f64>().unwrap();
        let (y0, dx0, dw0) = naive(&g, &v(&x), &v(&wt), &v(&dy));
        let kern = |job| Kernel { job, geom: g };
        let run = |x: &Tensor, wt: &Tensor, dy: &Tensor| {
            (
                x.apply_op2_no_bwd(wt, &kern(Job::Forward)).unwrap(),
                dy.apply_op2_no_bwd(wt, &kern(Job::BackwardInput)).unwrap(),
                x.apply_op2_no_bwd(dy, &kern(Job::BackwardWeight)).unwrap(),
            )
        };
        let (y, dx, dw) = run(&x, &wt, &dy);
        let close = |got: &Tensor, want: Vec<f64>| {
            let want = Tensor::from_vec(want, got.dims(), &Device::Cpu).unwrap();
            rel(got, &want)
        };
        assert!(close(&y, y0) < 1e-12);
        assert!(close(&dx, dx0) < 1e-12);
        assert!(close(&dw, dw0) < 1e-12);
        // f32 on one thread and on the global pool: bitwise equal.
        let f = |t: &Tensor| t.to_dtype(DType::F32).unwrap();
        let (x, wt, dy) = (f(&x), f(&wt), f(&dy));
        let many = run(&x, &wt, &dy);
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| run(&x, &wt, &dy));
        let bits = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(bits(&many.0), bits(&one.0));
        assert_eq!(bits(&many.1), bits(&one.1));
        assert_eq!(bits(&many.2), bits(&one.2));
    }
}

#[test]
fn the_transposed_backward_pass_gives_the_bits_of_the_two_kernels() {
    // (n, cin, cout, k, stride, pad, (h, w)) of the underlying convolution: several im2col chunks, the
    // transposed convolutions' k4/s2/p1 with batches of 3 and 1, and a 1×1 convolution.
    let cases = [
        (2, 16, 4, 3, 1, 1, (130, 64)),
        (3, 4, 8, 4, 2, 1, (16, 20)),
        (1, 8, 3, 4, 2, 1, (12, 10)),
        (2, 3, 4, 1, 1, 0, (5, 6)),
    ];
    for (i, &(n, cin, cout, k, s, p, (h, w))) in cases.iter().enumerate() {
        let g = ConvGeom::new(n, cin, h, w, cout, k, s, p).unwrap();
        if i == 0 {
            assert!(
                cin * k * k * g.wo * g.ho > CHUNK_ELEMS,
                "case 0 must span chunks"
            );
        }
        let seed = 800 + 10 * i as u64;
        let f = |t: Tensor| t.to_dtype(DType::F32).unwrap();
        let x = f(rand_tensor(&[n, cin, h, w], seed));
        let wt = f(rand_tensor(&[cout, cin, k, k], seed + 1));
        let dy = f(rand_tensor(&[n, cout, g.ho, g.wo], seed + 2));
        let bits = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let kern = |job| Kernel { job, geom: g };
        let want_y = bits(&x.apply_op2_no_bwd(&wt, &kern(Job::Forward)).unwrap());
        let want_dw = bits(&x.apply_op2_no_bwd(&dy, &kern(Job::BackwardWeight)).unwrap());
        let (xs, ws, dys) = (bits(&x), bits(&wt), bits(&dy));
        let fused = || {
            let (mut y, mut dw) = (vec![f32::NAN; want_y.len()], vec![f32::NAN; want_dw.len()]);
            conv_forward_and_weight_grad(&g, &xs, &ws, &dys, &mut y, &mut dw);
            (y, dw)
        };
        let (y, dw) = fused();
        assert_eq!(y, want_y, "case {i}: input gradient");
        assert_eq!(dw, want_dw, "case {i}: weight gradient");
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(fused);
        assert_eq!(one, (y, dw), "case {i}: one thread");
    }
}

#[test]
fn strided_views_are_read_as_candle_lays_them_out() {
    // The kernels read non-contiguous inputs (a channel slice of a concatenation's gradient, a transpose,
    // a broadcast) through `elems`; candle's own `contiguous` is the reference.
    let t = rand_tensor(&[3, 5, 4, 6], 41).to_dtype(DType::F32).unwrap();
    let views = [
        t.narrow(1, 1, 3).unwrap(),
        t.narrow(1, 4, 1).unwrap(),
        t.narrow(3, 2, 3).unwrap(),
        t.narrow(0, 1, 2).unwrap().narrow(1, 2, 2).unwrap(),
        t.transpose(1, 2).unwrap(),
        t.transpose(0, 3).unwrap(),
        t.narrow(2, 1, 1)
            .unwrap()
            .broadcast_as((3, 5, 7, 6))
            .unwrap(),
        t.get(1)
            .unwrap()
            .unsqueeze(1)
            .unwrap()
            .narrow(2, 1, 2)
            .unwrap(),
    ];
    for (i, v) in views.iter().enumerate() {
        assert!(!v.is_contiguous(), "view {i} should be strided");
        let got = crate::ops::with_cpu_elems::<f32, _>(v, |e| e.to_vec()).unwrap();
        let want = v
            .contiguous()
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1::<f32>()
            .unwrap();
        assert_eq!(got, want, "view {i}");
    }
}

#[test]
fn geometry_errors_are_reported() {
    let x = Tensor::zeros((1, 2, 3, 3), DType::F32, &Device::Cpu).unwrap();
    let w = Tensor::zeros((4, 3, 3, 3), DType::F32, &Device::Cpu).unwrap();
    let spec = ConvSpec {
        kind: ConvKind::Conv,
        k: 3,
        stride: 1,
        pad: 0,
        relu: false,
    };
    assert!(conv(&x, &w, None, spec).is_err(), "channel mismatch");
    let w = Tensor::zeros((4, 2, 5, 5), DType::F32, &Device::Cpu).unwrap();
    assert!(
        conv(&x, &w, None, ConvSpec { k: 5, ..spec }).is_err(),
        "kernel larger than input"
    );
}

/// The layer (VarMap under "bn") with γ, β and the running statistics set from the fixture.
fn bn_layer(
    fx: &HashMap<String, Tensor>,
    name: &str,
    dt: DType,
) -> (VarMap, crate::layers::BatchNorm2d) {
    let vm = VarMap::new();
    let vb = VarBuilder::from_varmap(&vm, dt, &Device::Cpu);
    let c = fx[&format!("{name}.gamma")].dim(0).unwrap();
    let bn = batch_norm(c, vb.pp("bn")).unwrap();
    {
        let data = vm.data().lock().unwrap();
        for (key, fkey) in [
            ("weight", "gamma"),
            ("bias", "beta"),
            ("running_mean", "rm0"),
            ("running_var", "rv0"),
        ] {
            data[&format!("bn.{key}")]
                .set(&fx[&format!("{name}.{fkey}")].to_dtype(dt).unwrap())
                .unwrap();
        }
    }
    (vm, bn)
}

#[test]
fn batch_norm_matches_pytorch() {
    let fx = fixtures();
    // (name, residual, relu, train)
    for &(name, residual, relu, train) in &[
        ("bn_train_add_relu", true, true, true),
        ("bn_train", false, false, true),
        ("bn_train_pooled", false, false, true),
        ("bn_eval_relu", false, true, false),
    ] {
        for dt in [DType::F32, DType::F64] {
            let get = |k: &str| fx[&format!("{name}.{k}")].to_dtype(dt).unwrap();
            let (vm, bn) = bn_layer(&fx, name, dt);
            let x = Var::from_tensor(&get("x")).unwrap();
            let r = Var::from_tensor(&get("res")).unwrap();
            let y = bn
                .forward_fused(
                    x.as_tensor(),
                    residual.then_some(r.as_tensor()),
                    relu,
                    train,
                )
                .unwrap();
            let g = (&y * &get("dy"))
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            let data = vm.data().lock().unwrap();
            let mut checks = vec![
                ("y", y.clone()),
                ("dx", g.get(x.as_tensor()).unwrap().clone()),
                (
                    "dgamma",
                    g.get(data["bn.weight"].as_tensor()).unwrap().clone(),
                ),
                ("dbeta", g.get(data["bn.bias"].as_tensor()).unwrap().clone()),
                ("running_mean", data["bn.running_mean"].as_tensor().clone()),
                ("running_var", data["bn.running_var"].as_tensor().clone()),
            ];
            if residual {
                checks.push(("dres", g.get(r.as_tensor()).unwrap().clone()));
            }
            let tol = if dt == DType::F32 { 2e-5 } else { 1e-6 };
            let dy_scale = get("dy")
                .abs()
                .unwrap()
                .max_all()
                .unwrap()
                .to_dtype(DType::F64)
                .unwrap();
            let dy_scale = dy_scale.to_scalar::<f64>().unwrap();
            for (what, got) in checks {
                let mut e = rel(&got, &get(what));
                if name == "bn_train_pooled" && what == "dx" && dt == DType::F32 {
                    // Two values per channel: x̂ = ±(1 − O(ε)), dx is a cancellation ~1e-4·|dy| that f32
                    // cannot resolve (PyTorch's own f32 result is off by 4e-3 relative too); measure the
                    // error against the gradient's natural scale |dy| instead.
                    let scale = get(what)
                        .abs()
                        .unwrap()
                        .max_all()
                        .unwrap()
                        .to_dtype(DType::F64)
                        .unwrap();
                    e *= scale.to_scalar::<f64>().unwrap() / dy_scale;
                }
                assert!(e < tol, "{name} {what} {dt:?}: relative error {e:e}");
            }
        }
    }
}

#[test]
fn batch_norm_gradients_match_finite_differences() {
    for &(residual, relu, train) in &[
        (true, true, true),
        (false, false, true),
        (false, true, false),
    ] {
        let vm = VarMap::new();
        let vb = VarBuilder::from_varmap(&vm, DType::F64, &Device::Cpu);
        let bn = batch_norm(3, vb.pp("bn")).unwrap();
        let inputs = [
            rand_tensor(&[2, 3, 3, 4], 41),
            (rand_tensor(&[3], 42) + 1.5).unwrap(),
            rand_tensor(&[3], 43),
            rand_tensor(&[2, 3, 3, 4], 44),
        ];
        // γ and β enter through the layer's variables; set them from the inputs on every evaluation.
        let f = |t: &[Tensor]| {
            let data = vm.data().lock().unwrap();
            let (gv, bv) = (&data["bn.weight"], &data["bn.bias"]);
            gv.set(&t[1]).unwrap();
            bv.set(&t[2]).unwrap();
            let y = bn
                .forward_fused(&t[0], residual.then_some(&t[3]), relu, train)
                .unwrap();
            weighted_sum(&y, 45)
        };
        // x and the residual by finite differences directly.
        check_grads(
            &[inputs[0].clone(), inputs[3].clone()],
            &|t| {
                f(&[
                    t[0].clone(),
                    inputs[1].clone(),
                    inputs[2].clone(),
                    t[1].clone(),
                ])
            },
            1e-5,
        );
        // γ and β: analytic gradient through the variables against differences of the same function.
        let s = f(&inputs);
        let grads = s.backward().unwrap();
        let data = vm.data().lock().unwrap();
        let analytic = [
            grads
                .get(data["bn.weight"].as_tensor())
                .unwrap()
                .to_vec1::<f64>()
                .unwrap(),
            grads
                .get(data["bn.bias"].as_tensor())
                .unwrap()
                .to_vec1::<f64>()
                .unwrap(),
        ];
        drop(data);
        for (k, an) in analytic.iter().enumerate() {
            for (i, &a) in an.iter().enumerate() {
                let eval = |d: f64| {
                    let mut t = inputs.to_vec();
                    let mut v: Vec<f64> = t[k + 1].to_vec1().unwrap();
                    v[i] += d;
                    t[k + 1] = Tensor::new(v, &Device::Cpu).unwrap();
                    f(&t).to_scalar::<f64>().unwrap()
                };
                let fd = (eval(1e-6) - eval(-1e-6)) / 2e-6;
                assert!(
                    (fd - a).abs() <= 1e-6 * (1.0 + fd.abs()),
                    "param {k}[{i}]: {a} vs {fd}"
                );
            }
        }
    }
}

#[test]
fn max_pool_matches_pytorch() {
    let fx = fixtures();
    for &(name, k, s, p) in &[
        ("pool2x2", 2, 2, 0),
        ("pool3x3s2p1", 3, 2, 1),
        ("pool3x3s2p1_odd", 3, 2, 1),
    ] {
        let get = |key: &str| fx[&format!("{name}.{key}")].clone();
        for dt in [DType::F32, DType::F64] {
            let x = Var::from_tensor(&get("x").to_dtype(dt).unwrap()).unwrap();
            let y = max_pool(x.as_tensor(), k, s, p).unwrap();
            let g = (&y * &get("dy").to_dtype(dt).unwrap())
                .unwrap()
                .sum_all()
                .unwrap()
                .backward()
                .unwrap();
            assert_eq!(rel(&y, &get("y")), 0.0, "{name} y");
            let e = rel(g.get(x.as_tensor()).unwrap(), &get("dx"));
            assert!(e < 1e-6, "{name} dx: {e:e}");
        }
    }
}

#[test]
fn max_pool_gradients_match_finite_differences() {
    for &(k, s, p, h, w) in &[(2, 2, 0, 4, 6), (3, 2, 1, 7, 9), (3, 2, 1, 8, 10)] {
        let x = rand_tensor(&[2, 2, h, w], 50 + h as u64);
        check_grads(
            &[x],
            &|t| weighted_sum(&max_pool(&t[0], k, s, p).unwrap(), 51),
            1e-5,
        );
    }
}
