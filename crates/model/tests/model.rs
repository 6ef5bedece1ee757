#![allow(clippy::unwrap_used)]
//! kinseg-model tests (one binary): gradients by finite differences, batch-norm statistics, shapes, loss,
//! checkpoints, the Segmenter trait, and a tiny network overfitting a few samples.

use candle_core::{DType, Device, Module, ModuleT, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use image::{GrayImage, Luma, Rgb, RgbImage};
use kinseg_model::layers::{self, max_pool2x2, max_pool3x3s2p1, Width};
use kinseg_model::loss::{loss, LossKind};
use kinseg_model::{ModelError, ModelKind, Network, Segmenter, SimOnly};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn rand_tensor(shape: &[usize], seed: u64) -> Tensor {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let n: usize = shape.iter().product();
    let v: Vec<f64> = (0..n).map(|_| rng.random::<f64>() * 2.0 - 1.0).collect();
    Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
}

/// Checks d f / d x by central differences on every element (f64), relative tolerance `tol`.
fn check_grad(x0: &Tensor, f: &dyn Fn(&Tensor) -> Tensor, tol: f64) {
    let x = Var::from_tensor(x0).unwrap();
    let y = f(x.as_tensor());
    let grads = y.backward().unwrap();
    let g: Vec<f64> = grads
        .get(x.as_tensor())
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    let base: Vec<f64> = x0.flatten_all().unwrap().to_vec1().unwrap();
    let h = 1e-6;
    let mut worst: f64 = 0.0;
    for i in 0..base.len() {
        let eval = |d: f64| {
            let mut v = base.clone();
            v[i] += d;
            let t = Tensor::from_vec(v, x0.dims(), &Device::Cpu).unwrap();
            f(&t).to_scalar::<f64>().unwrap()
        };
        let fd = (eval(h) - eval(-h)) / (2.0 * h);
        let err = (fd - g[i]).abs() / (1e-6 + fd.abs().max(g[i].abs()));
        worst = worst.max(if (fd - g[i]).abs() < 1e-7 { 0.0 } else { err });
    }
    assert!(worst < tol, "worst relative gradient error {worst}");
}

/// A fixed random weighting so that the scalar depends on every output element differently.
/// Channel `c` of the first image of an N×C×H×W f64 tensor, flattened.
fn plane(t: &Tensor, c: usize) -> Vec<f64> {
    t.get(0)
        .unwrap()
        .get(c)
        .unwrap()
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap()
}

fn weighted_sum(y: &Tensor, seed: u64) -> Tensor {
    let w = rand_tensor(y.dims(), seed);
    (y * w).unwrap().sum_all().unwrap()
}

#[test]
fn max_pool2x2_gradient_matches_finite_differences() {
    let x = rand_tensor(&[2, 3, 4, 6], 1);
    check_grad(&x, &|t| weighted_sum(&max_pool2x2(t).unwrap(), 2), 1e-5);
    // Values and the gradient's total: one element per window receives the window's weight.
    let y = max_pool2x2(&x).unwrap();
    assert_eq!(y.dims(), &[2, 3, 2, 3]);
}

/// Naive MaxPool2d(3, 2, padding 1) with −∞ padding.
fn naive_stem_pool(x: &[f64], h: usize, w: usize) -> Vec<f64> {
    let (ho, wo) = (h / 2, w / 2);
    let mut out = vec![f64::NEG_INFINITY; ho * wo];
    for i in 0..ho {
        for j in 0..wo {
            for di in 0..3 {
                for dj in 0..3 {
                    let (r, c) = ((2 * i + di) as isize - 1, (2 * j + dj) as isize - 1);
                    if r >= 0 && c >= 0 && (r as usize) < h && (c as usize) < w {
                        out[i * wo + j] = out[i * wo + j].max(x[r as usize * w + c as usize]);
                    }
                }
            }
        }
    }
    out
}

#[test]
fn stem_pool_matches_pytorch_definition_and_gradient() {
    // Non-negative input (after a ReLU), as in ResNet.
    let x = rand_tensor(&[1, 2, 8, 10], 3).abs().unwrap();
    let y = max_pool3x3s2p1(&x).unwrap();
    assert_eq!(y.dims(), &[1, 2, 4, 5]);
    for c in 0..2 {
        let xc = plane(&x, c);
        let yc = plane(&y, c);
        assert_eq!(yc, naive_stem_pool(&xc, 8, 10));
    }
    check_grad(&x, &|t| weighted_sum(&max_pool3x3s2p1(t).unwrap(), 4), 1e-5);
}

#[test]
fn pools_reject_odd_sizes() {
    let x = Tensor::zeros((1, 1, 5, 4), DType::F32, &Device::Cpu).unwrap();
    assert!(max_pool2x2(&x).is_err());
    assert!(max_pool3x3s2p1(&x).is_err());
}

#[test]
fn batch_norm_running_statistics_update_like_pytorch() {
    let vm = VarMap::new();
    let vb = VarBuilder::from_varmap(&vm, DType::F64, &Device::Cpu);
    let bn = layers::batch_norm(3, vb.pp("bn")).unwrap();
    let x = rand_tensor(&[4, 3, 2, 5], 5);
    let y = bn.forward_t(&x, true).unwrap();
    // Per channel: mean, unbiased variance; running = 0.9·old + 0.1·batch (old mean 0, var 1).
    let xs: Vec<Vec<f64>> = (0..3)
        .map(|c| {
            let mut v = Vec::new();
            for n in 0..4 {
                v.extend(
                    x.get(n)
                        .unwrap()
                        .get(c)
                        .unwrap()
                        .flatten_all()
                        .unwrap()
                        .to_vec1::<f64>()
                        .unwrap(),
                );
            }
            v
        })
        .collect();
    let rm: Vec<f64> = bn.running_mean().to_vec1().unwrap();
    let rv: Vec<f64> = bn.running_var().to_vec1().unwrap();
    for c in 0..3 {
        let n = xs[c].len() as f64;
        let mean = xs[c].iter().sum::<f64>() / n;
        let var_b = xs[c].iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n;
        assert!((rm[c] - 0.1 * mean).abs() < 1e-12);
        assert!((rv[c] - (0.9 + 0.1 * var_b * n / (n - 1.0))).abs() < 1e-12);
        // Output normalised with the biased batch variance (eps 1e-5).
        let y0 = plane(&y, c)[0];
        assert!((y0 - (xs[c][0] - mean) / (var_b + 1e-5).sqrt()).abs() < 1e-9);
    }
    // The running statistics live in the VarMap (they are saved with checkpoints).
    let stored: Vec<f64> = vm.data().lock().unwrap()["bn.running_mean"]
        .to_vec1()
        .unwrap();
    assert_eq!(stored, rm);
}

#[test]
fn composite_block_gradients_match_finite_differences() {
    // Every backward the networks rely on besides the pools: conv (stride 1 and 2, 1×1 and 3×3, 7×7),
    // transposed conv (k4 s2 p1 and k3 s2 p0), train-mode batch norm, ReLU, global average pooling, channel
    // softmax, broadcast multiply, concatenation, sigmoid (through the loss test).
    let vm = VarMap::new();
    let vb = VarBuilder::from_varmap(&vm, DType::F64, &Device::Cpu);
    let c1 = layers::conv2d(2, 3, 3, 2, 1, true, vb.pp("c1")).unwrap();
    let c7 = layers::conv2d(2, 3, 7, 2, 3, false, vb.pp("c7")).unwrap();
    let bn = layers::batch_norm(6, vb.pp("bn")).unwrap();
    let t4 = layers::conv_transpose2d(6, 2, 4, 2, 1, vb.pp("t4")).unwrap();
    let t3 = layers::conv_transpose2d(2, 2, 3, 2, 0, vb.pp("t3")).unwrap();
    let p1 = layers::conv2d(2, 2, 1, 1, 0, false, vb.pp("p1")).unwrap();
    let f = |x: &Tensor| {
        let a = Tensor::cat(&[&c1.forward(x).unwrap(), &c7.forward(x).unwrap()], 1).unwrap();
        let a = bn.forward_t(&a, true).unwrap().relu().unwrap();
        let u = t4.forward(&a).unwrap();
        let w =
            layers::softmax_channels(&p1.forward(&layers::global_avg_pool(&u).unwrap()).unwrap())
                .unwrap();
        let v = (&u + u.broadcast_mul(&w).unwrap()).unwrap();
        weighted_sum(&t3.forward(&v).unwrap(), 9)
    };
    let x = rand_tensor(&[2, 2, 8, 8], 8);
    check_grad(&x, &f, 1e-4);
}

#[test]
fn loss_gradients_match_finite_differences() {
    let g = rand_tensor(&[2, 1, 4, 4], 11)
        .ge(0.0)
        .unwrap()
        .to_dtype(DType::F64)
        .unwrap();
    let logits = (rand_tensor(&[2, 1, 4, 4], 12) * 3.0).unwrap();
    for kind in [
        LossKind::BceSoftIou,
        LossKind::TernausJaccard { weight: 0.3 },
        LossKind::RasnetDice { weight: 0.3 },
    ] {
        check_grad(&logits, &|t| loss(kind, t, &g).unwrap(), 1e-5);
    }
    // Value: BCE + 1 − soft IoU, from scalars.
    let l = loss(LossKind::BceSoftIou, &logits, &g)
        .unwrap()
        .to_scalar::<f64>()
        .unwrap();
    let x: Vec<f64> = logits.flatten_all().unwrap().to_vec1().unwrap();
    let t: Vec<f64> = g.flatten_all().unwrap().to_vec1().unwrap();
    let p: Vec<f64> = x.iter().map(|v| 1.0 / (1.0 + (-v).exp())).collect();
    let bce = p
        .iter()
        .zip(&t)
        .map(|(p, t)| -(t * p.ln() + (1.0 - t) * (1.0 - p).ln()))
        .sum::<f64>()
        / p.len() as f64;
    let inter: f64 = p.iter().zip(&t).map(|(p, t)| p * t).sum();
    let iou = inter / (p.iter().sum::<f64>() + t.iter().sum::<f64>() - inter);
    assert!((l - (bce + 1.0 - iou)).abs() < 1e-12);
}

#[test]
fn width_multiplier_scales_with_minimum_eight() {
    let w = Width::new(0.125).unwrap();
    assert_eq!(w.ch(64), 8);
    assert_eq!(w.ch(2048), 256);
    assert_eq!(Width::new(0.01).unwrap().ch(512), 8);
    assert!(Width::new(0.0).is_err());
    assert!(Width::new(f64::NAN).is_err());
}

fn shape_check(kind: ModelKind, width: f64, h: usize, w: usize) {
    let net = Network::new(kind, Width::new(width).unwrap(), 0).unwrap();
    let x = Tensor::zeros((1, 3, h, w), DType::F32, &Device::Cpu).unwrap();
    let sim = Tensor::zeros((1, 1, h, w), DType::F32, &Device::Cpu).unwrap();
    let y = net.forward_t(&x, Some(&sim), false).unwrap();
    assert_eq!(y.dims(), &[1, 1, h, w], "{kind} at width {width}");
}

#[test]
fn shapes_at_256x320_width_0125() {
    for kind in [
        ModelKind::TERNAUSNET11,
        ModelKind::RASNET,
        ModelKind::DUAL,
        ModelKind::DUAL_VGG,
    ] {
        shape_check(kind, 0.125, 256, 320);
    }
}

#[test]
fn shapes_at_256x320_width_1() {
    for kind in [
        ModelKind::TERNAUSNET11,
        ModelKind::RASNET,
        ModelKind::DUAL,
        ModelKind::DUAL_VGG,
    ] {
        shape_check(kind, 1.0, 256, 320);
    }
}

#[test]
fn encoder_stage_shapes_at_256x320() {
    let net = Network::new(ModelKind::RASNET, Width::FULL, 0).unwrap();
    let enc = net.resnet50_encoder().unwrap();
    assert_eq!(enc.stem_channels, 64);
    assert_eq!(enc.layer_channels, [256, 512, 1024, 2048]);
    let net = Network::new(ModelKind::DUAL, Width::new(0.125).unwrap(), 0).unwrap();
    let x = Tensor::zeros((1, 3, 256, 320), DType::F32, &Device::Cpu).unwrap();
    let f = net
        .resnet50_encoder()
        .unwrap()
        .forward_t(&x, false)
        .unwrap();
    assert_eq!(f.stem.dims(), &[1, 8, 128, 160]);
    let dims: Vec<Vec<usize>> = f.layers.iter().map(|t| t.dims().to_vec()).collect();
    assert_eq!(
        dims,
        vec![
            vec![1, 32, 64, 80],
            vec![1, 64, 32, 40],
            vec![1, 128, 16, 20],
            vec![1, 256, 8, 10]
        ]
    );
    let net = Network::new(ModelKind::TERNAUSNET11, Width::new(0.125).unwrap(), 0).unwrap();
    let s = net.vgg11_encoder().unwrap().forward(&x).unwrap();
    let dims: Vec<Vec<usize>> = s.iter().map(|t| t.dims().to_vec()).collect();
    assert_eq!(
        dims,
        vec![
            vec![1, 8, 256, 320],
            vec![1, 16, 128, 160],
            vec![1, 32, 64, 80],
            vec![1, 64, 32, 40],
            vec![1, 64, 16, 20]
        ]
    );
}

#[test]
fn dual_config_is_the_documented_one() {
    assert_eq!(kinseg_model::DUAL.sim_blocks, [128, 256, 512, 1024]);
    assert_eq!(kinseg_model::DUAL.sim_stem, 64);
    // Sim blocks double: each block's width is twice the previous one's.
    let mut prev = kinseg_model::DUAL.sim_stem;
    for c in kinseg_model::DUAL.sim_blocks {
        assert_eq!(c, 2 * prev);
        prev = c;
    }
}

#[test]
fn sizes_not_divisible_by_32_are_a_clear_error() {
    let net = Network::new(ModelKind::TERNAUSNET11, Width::new(0.125).unwrap(), 0).unwrap();
    let x = Tensor::zeros((1, 3, 100, 96), DType::F32, &Device::Cpu).unwrap();
    let err = net.forward_t(&x, None, false).unwrap_err();
    assert!(
        matches!(
            err,
            ModelError::InputSize {
                height: 100,
                width: 96
            }
        ),
        "{err}"
    );
    assert!(err.to_string().contains("divisible by 32"));
}

#[test]
fn same_seed_same_weights() {
    let w = Width::new(0.125).unwrap();
    let a = Network::new(ModelKind::RASNET, w, 7).unwrap();
    let b = Network::new(ModelKind::RASNET, w, 7).unwrap();
    let c = Network::new(ModelKind::RASNET, w, 8).unwrap();
    let key = "encoder.layer2.0.conv2.weight";
    let get = |n: &Network| -> Vec<f32> {
        n.varmap().data().lock().unwrap()[key]
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap()
    };
    assert_eq!(get(&a), get(&b));
    assert_ne!(get(&a), get(&c));
}

/// Frames with a bright tool-like bar on textured red tissue, and its mask.
fn toy_samples(n: usize, h: u32, w: u32, seed: u64) -> Vec<kinseg_model::Sample> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let x0 = rng.random_range(0..w / 2);
            let bw = rng.random_range(w / 6..w / 3);
            let y0 = rng.random_range(0..h / 3);
            let mut frame = RgbImage::new(w, h);
            let mut mask = GrayImage::new(w, h);
            for y in 0..h {
                for x in 0..w {
                    let tool = x >= x0 && x < x0 + bw && y >= y0;
                    let noise: u8 = rng.random_range(0..40);
                    frame.put_pixel(
                        x,
                        y,
                        if tool {
                            Rgb([170 + noise, 175 + noise, 180 + noise])
                        } else {
                            Rgb([150 + noise, 40 + noise / 2, 40])
                        },
                    );
                    mask.put_pixel(x, y, Luma([if tool { 255 } else { 0 }]));
                }
            }
            kinseg_model::Sample {
                sim: Some(mask.clone()),
                frame,
                mask,
                sim_variants: Vec::new(),
            }
        })
        .collect()
}

#[test]
fn tiny_network_overfits_a_few_samples() {
    let samples = toy_samples(4, 64, 64, 3);
    let cfg = kinseg_model::TrainConfig {
        model: ModelKind::TERNAUSNET11,
        width: 0.125,
        input_height: 64,
        input_width: 64,
        epochs: 40,
        batch: 4,
        flips: false,
        seed: 1,
        ..Default::default()
    };
    let dir = tempfile::tempdir().unwrap();
    let mut last = 0.0;
    let summary = kinseg_model::train(&cfg, &samples, &samples, dir.path(), false, &mut |e| {
        if let kinseg_model::TrainEvent::Epoch { val_iou, .. } = e {
            last = val_iou;
        }
    })
    .unwrap();
    eprintln!(
        "overfit: best validation IoU {:.4}, last {last:.4}",
        summary.best_val_iou
    );
    assert!(
        summary.best_val_iou >= 0.9,
        "best IoU {}",
        summary.best_val_iou
    );
}

#[test]
fn checkpoints_round_trip_and_refuse_bad_files() {
    let dir = tempfile::tempdir().unwrap();
    let samples = toy_samples(2, 64, 64, 4);
    let cfg = kinseg_model::TrainConfig {
        model: ModelKind::RASNET,
        width: 0.125,
        input_height: 64,
        input_width: 64,
        epochs: 1,
        batch: 2,
        seed: 2,
        ..Default::default()
    };
    kinseg_model::train(&cfg, &samples, &samples, dir.path(), false, &mut |_| {}).unwrap();
    let best = dir.path().join("best.safetensors");
    let (net, meta) = kinseg_model::load_checkpoint(&best, None).unwrap();
    assert_eq!(meta.model, ModelKind::RASNET);
    assert_eq!(
        (meta.input_height, meta.input_width, meta.epoch),
        (64, 64, 0)
    );
    let frames: Vec<RgbImage> = samples.iter().map(|s| s.frame.clone()).collect();
    let p = net.predict(&frames, None).unwrap();
    assert_eq!(p.len(), 2);
    assert_eq!(p[0].dimensions(), (64, 64));

    // Another kind asked for.
    let err = kinseg_model::load_checkpoint(&best, Some(ModelKind::DUAL)).unwrap_err();
    assert!(
        err.to_string().contains("rasnet checkpoint, not dual"),
        "{err}"
    );
    // The header's metadata wins over a sidecar that claims another kind.
    let other = dir.path().join("other.safetensors");
    std::fs::copy(&best, &other).unwrap();
    let mut m = meta.clone();
    m.model = ModelKind::TERNAUSNET11;
    std::fs::write(
        dir.path().join("other.json"),
        serde_json::to_string(&m).unwrap(),
    )
    .unwrap();
    let (_, read) = kinseg_model::load_checkpoint(&other, None).unwrap();
    assert_eq!(read, meta);
    // Metadata that claims another kind than the weights.
    let liar = dir.path().join("liar.safetensors");
    kinseg_model::save_checkpoint(&net, &m, &liar).unwrap();
    let err = kinseg_model::load_checkpoint(&liar, None).unwrap_err();
    assert!(err.to_string().contains("another model kind"), "{err}");
    // Truncated.
    let bytes = std::fs::read(&best).unwrap();
    let cut = dir.path().join("cut.safetensors");
    std::fs::write(&cut, &bytes[..bytes.len() / 2]).unwrap();
    std::fs::copy(dir.path().join("best.json"), dir.path().join("cut.json")).unwrap();
    let err = kinseg_model::load_checkpoint(&cut, None).unwrap_err();
    assert!(matches!(err, ModelError::BadFile { .. }), "{err}");
    // Wrong width in the metadata: shapes differ, named with the key.
    let mut m = meta.clone();
    m.width = 0.25;
    let wide = dir.path().join("wide.safetensors");
    kinseg_model::save_checkpoint(&net, &m, &wide).unwrap();
    let err = kinseg_model::load_checkpoint(&wide, None).unwrap_err();
    assert!(matches!(err, ModelError::ShapeMismatch { .. }), "{err}");
    assert!(err.to_string().contains("weight \""), "{err}");

    // Resume continues to epoch 2.
    let cfg2 = kinseg_model::TrainConfig {
        epochs: 2,
        ..cfg.clone()
    };
    let s = kinseg_model::train(&cfg2, &samples, &samples, dir.path(), true, &mut |_| {}).unwrap();
    assert_eq!(s.epochs_done, 2);
    // Resume with another kind: refused.
    let cfg3 = kinseg_model::TrainConfig {
        model: ModelKind::DUAL,
        epochs: 3,
        ..cfg
    };
    let err =
        kinseg_model::train(&cfg3, &samples, &samples, dir.path(), true, &mut |_| {}).unwrap_err();
    assert!(err.to_string().contains("not dual"), "{err}");
}

#[test]
fn sim_only_returns_the_simulated_mask() {
    let s = toy_samples(2, 32, 32, 5);
    let frames: Vec<RgbImage> = s.iter().map(|s| s.frame.clone()).collect();
    let sims: Vec<GrayImage> = s.iter().map(|s| s.mask.clone()).collect();
    let seg: Box<dyn Segmenter> = Box::new(SimOnly::native());
    assert!(seg.needs_sim_mask());
    assert_eq!(seg.name(), "sim-only (native)");
    let p = seg.predict(&frames, Some(&sims)).unwrap();
    for (p, m) in p.iter().zip(&sims) {
        for (a, b) in p.pixels().zip(m.pixels()) {
            assert_eq!(a.0[0], f32::from(b.0[0]) / 255.0);
        }
    }
    assert!(seg.predict(&frames, None).is_err());
}

fn fixture(name: &str) -> std::path::PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// Stage outputs of the Rust encoder against PyTorch's (fixtures from tests/fixtures/make_parity.py).
fn parity(arch: &str) {
    let a: kinseg_model::EncoderArch = arch.parse().unwrap();
    let enc =
        kinseg_model::LoadedEncoder::load(a, &fixture(&format!("{arch}_weights.safetensors")))
            .unwrap();
    let io =
        candle_core::safetensors::load(fixture(&format!("{arch}_io.safetensors")), &Device::Cpu)
            .unwrap();
    let stages = enc.stages(&io["input"]).unwrap();
    assert_eq!(stages.len(), 5);
    for (name, got) in stages {
        let want = &io[&name];
        assert_eq!(got.dims(), want.dims(), "{arch} {name}");
        let diff = (&got - want)
            .unwrap()
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        let scale = want
            .abs()
            .unwrap()
            .max_all()
            .unwrap()
            .to_scalar::<f32>()
            .unwrap();
        let rel = diff / scale.max(1e-12);
        eprintln!("{arch} {name}: max |diff| / max |ref| = {rel:.2e}");
        assert!(rel <= 1e-4, "{arch} {name}: relative error {rel}");
    }
}

#[test]
fn vgg11_encoder_matches_pytorch() {
    parity("vgg11");
}

#[test]
fn resnet50_encoder_matches_pytorch() {
    parity("resnet50");
}

#[test]
fn encoder_weights_load_into_networks_and_bad_files_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let w = Width::new(0.125).unwrap();
    // ResNet-50 weights (with a `module.` prefix) into RASNet at the same width.
    let net = Network::new(ModelKind::RASNET, w, 0).unwrap();
    let n =
        kinseg_model::load_encoder_weights(&net, &fixture("resnet50_weights.safetensors")).unwrap();
    // 53 convolution weights and 53 batch norms × (weight, bias, running mean, running variance).
    assert_eq!(n, 53 + 53 * 4);
    let vgg = Network::new(ModelKind::TERNAUSNET11, w, 0).unwrap();
    assert_eq!(
        kinseg_model::load_encoder_weights(&vgg, &fixture("vgg11_weights.safetensors")).unwrap(),
        16
    );
    // The same 8 convolutions (weight, bias) into dual-vgg's RGB branch.
    let dual_vgg = Network::new(ModelKind::DUAL_VGG, w, 0).unwrap();
    assert_eq!(
        kinseg_model::load_encoder_weights(&dual_vgg, &fixture("vgg11_weights.safetensors"))
            .unwrap(),
        16
    );
    // Wrong width: a shape mismatch naming the key and both shapes; nothing set.
    let wide = Network::new(ModelKind::TERNAUSNET11, Width::new(0.25).unwrap(), 0).unwrap();
    let before: Vec<f32> = wide.varmap().data().lock().unwrap()["encoder.features.0.weight"]
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    let err = kinseg_model::load_encoder_weights(&wide, &fixture("vgg11_weights.safetensors"))
        .unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, ModelError::ShapeMismatch { .. }), "{msg}");
    assert!(
        msg.contains("\"features.0.") && msg.contains("[8") && msg.contains("[16"),
        "{msg}"
    );
    let after: Vec<f32> = wide.varmap().data().lock().unwrap()["encoder.features.0.weight"]
        .flatten_all()
        .unwrap()
        .to_vec1()
        .unwrap();
    assert_eq!(before, after);
    // VGG weights into a ResNet: missing key.
    let err = kinseg_model::load_encoder_weights(&net, &fixture("vgg11_weights.safetensors"))
        .unwrap_err();
    assert!(matches!(err, ModelError::MissingKey { .. }), "{err}");
    // Truncated.
    let bytes = std::fs::read(fixture("vgg11_weights.safetensors")).unwrap();
    let cut = dir.path().join("cut.safetensors");
    std::fs::write(&cut, &bytes[..bytes.len() - 100]).unwrap();
    let err = kinseg_model::load_encoder_weights(&vgg, &cut).unwrap_err();
    assert!(matches!(err, ModelError::BadFile { .. }), "{err}");
    // Garbage.
    std::fs::write(&cut, b"not a safetensors file").unwrap();
    assert!(matches!(
        kinseg_model::load_encoder_weights(&vgg, &cut).unwrap_err(),
        ModelError::BadFile { .. }
    ));
}

#[test]
fn training_is_deterministic_and_honours_the_time_budget() {
    let samples = toy_samples(4, 64, 64, 6);
    let cfg = kinseg_model::TrainConfig {
        model: ModelKind::RASNET,
        width: 0.125,
        input_height: 64,
        input_width: 64,
        epochs: 3,
        batch: 2,
        seed: 5,
        max_minutes: Some(0.0),
        ..Default::default()
    };
    let a = tempfile::tempdir().unwrap();
    let b = tempfile::tempdir().unwrap();
    let mut steps = 0;
    let s = kinseg_model::train(&cfg, &samples, &samples, a.path(), false, &mut |e| {
        if matches!(e, kinseg_model::TrainEvent::Step { .. }) {
            steps += 1;
        }
    })
    .unwrap();
    // The budget is spent after the first step: one (partial) epoch, validated and saved.
    assert!(s.stopped_by_time);
    assert_eq!((s.epochs_done, steps), (1, 1));
    kinseg_model::train(&cfg, &samples, &samples, b.path(), false, &mut |_| {}).unwrap();
    for f in ["best.safetensors", "best.json"] {
        assert_eq!(
            std::fs::read(a.path().join(f)).unwrap(),
            std::fs::read(b.path().join(f)).unwrap(),
            "{f} differs between two runs with the same seed"
        );
    }
}

#[test]
fn networks_trained_at_once_end_with_the_weights_of_one_after_the_other() {
    let samples = toy_samples(4, 64, 64, 8);
    let cfg = |model, seed| kinseg_model::TrainConfig {
        model,
        width: 0.125,
        input_height: 64,
        input_width: 64,
        epochs: 2,
        batch: 2,
        seed,
        recipe: Some(kinseg_data::Recipe::DEFAULT),
        ..Default::default()
    };
    let cfgs = [cfg(ModelKind::DUAL, 3), cfg(ModelKind::RASNET, 4)];
    let alone = tempfile::tempdir().unwrap();
    let together = tempfile::tempdir().unwrap();
    for (i, c) in cfgs.iter().enumerate() {
        kinseg_model::train(
            c,
            &samples,
            &samples,
            &alone.path().join(i.to_string()),
            false,
            &mut |_| {},
        )
        .unwrap();
    }
    let jobs: Vec<kinseg_model::TrainJob<'_>> = cfgs
        .iter()
        .enumerate()
        .map(|(i, c)| kinseg_model::TrainJob {
            cfg: c.clone(),
            train: &samples,
            val: &samples,
            out_dir: together.path().join(i.to_string()),
            resume: false,
            init: None,
        })
        .collect();
    // Events reach the caller's thread, each job's in its own order.
    let mut events: Vec<Vec<kinseg_model::TrainEvent>> = vec![Vec::new(); jobs.len()];
    let outcomes = kinseg_model::train_together(&jobs, 1, &mut |i, e| events[i].push(e));
    assert_eq!(outcomes.len(), 2);
    for (i, o) in outcomes.iter().enumerate() {
        let summary = o.result.as_ref().unwrap();
        assert_eq!(summary.epochs_done, 2);
        assert!(o.seconds > 0.0);
        // 4 samples in batches of 2: per epoch a start, two steps and the validation.
        assert_eq!(events[i].len(), 2 * 4, "job {i}");
        assert!(matches!(
            events[i][0],
            kinseg_model::TrainEvent::EpochStart { epoch: 0, steps: 2 }
        ));
        for f in ["best.safetensors", "last.safetensors", "best.json"] {
            let name = format!("{i}/{f}");
            assert_eq!(
                std::fs::read(alone.path().join(&name)).unwrap(),
                std::fs::read(together.path().join(&name)).unwrap(),
                "{name}: trained at once differs from trained alone"
            );
        }
    }
    // A failing job does not stop the other; its error comes back in its place.
    let mut bad = jobs[1].clone();
    bad.cfg.lr = -1.0;
    let both = [jobs[0].clone(), bad];
    let outcomes = kinseg_model::train_together(&both, 1, &mut |_, _| {});
    assert!(outcomes[0].result.is_ok());
    let err = outcomes[1].result.as_ref().unwrap_err().to_string();
    assert!(err.contains("learning rate -1"), "{err}");
    assert_eq!(kinseg_model::thread_shares(2, 3), [1, 1, 1]);
    assert_eq!(kinseg_model::thread_shares(4, 3), [2, 1, 1]);
    assert_eq!(kinseg_model::thread_shares(16, 3), [6, 5, 5]);
    assert_eq!(kinseg_model::thread_shares(8, 1), [8]);
}
