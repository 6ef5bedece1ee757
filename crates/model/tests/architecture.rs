#![allow(clippy::unwrap_used)]
//! Networks behind the `Architecture` trait: the registry and `ModelKind` (names, parsing, serde as the
//! former enum's), a network defined outside the crate (trains, checkpoints, predicts), the `Segmenter` input
//! size and its blanket impls, and checkpoints with their metadata in the safetensors header (the header
//! wins over the sidecar; old checkpoints without header metadata load from their sidecar).

use std::any::Any;
use std::collections::HashMap;
use std::sync::Arc;

use candle_core::{Device, Module, Tensor};
use candle_nn::VarBuilder;
use image::{GrayImage, Luma, Rgb, RgbImage};
use kinseg_model::layers::{conv2d, Conv, Width, IMAGENET_MEAN, IMAGENET_STD};
use kinseg_model::{
    Architecture, CheckpointMeta, LossKind, ModelError, ModelKind, NetModule, Network, Segmenter,
    SimOnly,
};

/// A one-layer network: logits = 1×1 convolution of the frame (weight 1×3×1×1, bias).
#[derive(Debug)]
struct Toy {
    head: Conv,
}

impl NetModule for Toy {
    fn forward_t(
        &self,
        x: &Tensor,
        _sim: Option<&Tensor>,
        _train: bool,
    ) -> kinseg_model::Result<Tensor> {
        Ok(self.head.forward(x)?)
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

/// Accepts any positive size (no stride-2 stages).
struct ToyArch;

impl Architecture for ToyArch {
    fn name(&self) -> &'static str {
        "toy"
    }
    fn needs_sim_mask(&self) -> bool {
        false
    }
    fn has_batch_norm(&self) -> bool {
        false
    }
    fn check_input_size(&self, height: usize, width: usize) -> kinseg_model::Result<()> {
        if height == 0 || width == 0 {
            return Err(ModelError::InputSize { height, width });
        }
        Ok(())
    }
    fn activation_bytes_per_pixel(&self) -> f64 {
        64.0
    }
    fn build(&self, width: Width, vb: VarBuilder) -> kinseg_model::Result<Box<dyn NetModule>> {
        let _ = width;
        Ok(Box::new(Toy {
            head: conv2d(3, 1, 1, 1, 0, true, vb.pp("head"))?,
        }))
    }
}

static TOY: ToyArch = ToyArch;

#[test]
fn model_kind_names_parse_and_serialise_as_the_former_enum() {
    // The former enum: serde `rename_all = "lowercase"`, derived Debug, `FromStr` with the alias.
    assert_eq!(
        serde_json::to_string(&ModelKind::TERNAUSNET11).unwrap(),
        "\"ternausnet11\""
    );
    assert_eq!(
        serde_json::from_str::<ModelKind>("\"rasnet\"").unwrap(),
        ModelKind::RASNET
    );
    assert!(serde_json::from_str::<ModelKind>("\"ternausnet\"").is_err());
    assert_eq!(format!("{:?}", ModelKind::TERNAUSNET11), "Ternausnet11");
    assert_eq!(format!("{:?}", ModelKind::DUAL), "Dual");
    assert_eq!(ModelKind::DUAL.to_string(), "dual");
    assert_eq!(
        "ternausnet".parse::<ModelKind>().unwrap(),
        ModelKind::TERNAUSNET11
    );
    let err = "unet".parse::<ModelKind>().unwrap_err().to_string();
    assert!(
        err.contains(
            "unknown model \"unet\"; expected ternausnet11, rasnet, dual, dual-paper or dual-vgg"
        ),
        "{err}"
    );
    let names: Vec<&str> = kinseg_model::architectures()
        .iter()
        .map(|a| a.name())
        .collect();
    assert_eq!(
        names,
        ["ternausnet11", "rasnet", "dual", "dual-paper", "dual-vgg"]
    );
    assert!(ModelKind::DUAL_VGG.needs_sim_mask() && ModelKind::DUAL_VGG.has_batch_norm());
    // What each mask reader's image branch is, as an image-only network.
    assert_eq!(ModelKind::DUAL.image_only_twin(), Some(ModelKind::RASNET));
    assert_eq!(
        ModelKind::DUAL_PAPER.image_only_twin(),
        Some(ModelKind::RASNET)
    );
    assert_eq!(
        ModelKind::DUAL_VGG.image_only_twin(),
        Some(ModelKind::TERNAUSNET11)
    );
    assert_eq!(ModelKind::RASNET.image_only_twin(), None);
    assert!(ModelKind::DUAL.needs_sim_mask() && ModelKind::DUAL.has_batch_norm());
    assert!(!ModelKind::TERNAUSNET11.needs_sim_mask() && !ModelKind::TERNAUSNET11.has_batch_norm());
    assert!(!ModelKind::RASNET.needs_sim_mask() && ModelKind::RASNET.has_batch_norm());
    // The input-size rule: multiples of 32.
    assert!(ModelKind::RASNET.check_input_size(64, 96).is_ok());
    assert!(matches!(
        ModelKind::RASNET.check_input_size(64, 100),
        Err(ModelError::InputSize {
            height: 64,
            width: 100
        })
    ));
    assert_eq!(
        kinseg_model::EncoderArch::of(ModelKind::TERNAUSNET11),
        Some(kinseg_model::EncoderArch::Vgg11)
    );
    assert_eq!(kinseg_model::EncoderArch::of(ModelKind::of(&TOY)), None);
}

fn bar_samples(n: usize, h: u32, w: u32) -> Vec<kinseg_model::Sample> {
    (0..n)
        .map(|i| {
            let x0 = 2 + i as u32;
            let frame = RgbImage::from_fn(w, h, |x, _| {
                if x >= x0 && x < x0 + 5 {
                    Rgb([200, 200, 210])
                } else {
                    Rgb([150, 40, 40])
                }
            });
            let mask = GrayImage::from_fn(w, h, |x, _| {
                Luma([if x >= x0 && x < x0 + 5 { 255 } else { 0 }])
            });
            kinseg_model::Sample {
                frame,
                mask,
                sim: None,
                sim_variants: Vec::new(),
            }
        })
        .collect()
}

#[test]
fn a_network_defined_outside_the_crate_trains_checkpoints_and_predicts() {
    let net = Network::with_architecture(&TOY, Width::FULL, 0, Device::Cpu).unwrap();
    assert_eq!(net.kind().as_str(), "toy");
    assert_eq!(net.num_parameters(), 4);
    assert!(net.vgg11_encoder().is_none() && net.resnet50_encoder().is_none());

    // Training at a size the toy accepts and the registered networks refuse (20×36, not multiples of 32).
    let samples = bar_samples(3, 20, 36);
    let dir = tempfile::tempdir().unwrap();
    let cfg = kinseg_model::TrainConfig {
        model: ModelKind::of(&TOY),
        width: 1.0,
        input_height: 20,
        input_width: 36,
        epochs: 2,
        batch: 2,
        lr: 0.05,
        seed: 1,
        ..Default::default()
    };
    let summary =
        kinseg_model::train(&cfg, &samples, &samples, dir.path(), false, &mut |_| {}).unwrap();
    assert_eq!(summary.epochs_done, 2);

    let (net, meta) = kinseg_model::load_checkpoint_as(&summary.best, &TOY).unwrap();
    assert_eq!(meta.model.as_str(), "toy");
    assert_eq!(net.input_size(), Some((20, 36)));
    assert_eq!(Segmenter::input_size(&net), Some((20, 36)));
    // Not registered: the plain loader names the registry's networks.
    let err = kinseg_model::load_checkpoint(&summary.best, None).unwrap_err();
    assert!(err.to_string().contains("unknown model \"toy\""), "{err}");

    // Prediction = sigmoid(w · normalised pixel + b), by hand from the loaded weights.
    let vars: HashMap<String, Vec<f32>> = net
        .sorted_vars()
        .unwrap()
        .into_iter()
        .map(|(k, v)| (k, v.as_tensor().flatten_all().unwrap().to_vec1().unwrap()))
        .collect();
    let (w, b) = (&vars["head.weight"], vars["head.bias"][0]);
    let frames = vec![samples[0].frame.clone()];
    let p = net.predict(&frames, None).unwrap();
    for (x, y) in [(0u32, 0u32), (3, 7), (35, 19)] {
        let px = frames[0].get_pixel(x, y).0;
        let z: f32 = (0..3)
            .map(|c| w[c] * ((f32::from(px[c]) / 255.0 - IMAGENET_MEAN[c]) / IMAGENET_STD[c]))
            .sum::<f32>()
            + b;
        let want = 1.0 / (1.0 + (-z).exp());
        let got = p[0].get_pixel(x, y).0[0];
        assert!((got - want).abs() < 1e-5, "({x}, {y}): {got} vs {want}");
    }
}

#[test]
fn segmenter_input_size_and_blanket_impls() {
    let net = Network::new(ModelKind::TERNAUSNET11, Width::new(0.125).unwrap(), 0).unwrap();
    assert_eq!(Segmenter::input_size(&net), None);
    assert!(matches!(
        Network::new(ModelKind::TERNAUSNET11, Width::new(0.125).unwrap(), 0)
            .unwrap()
            .with_input_size(60, 64),
        Err(ModelError::InputSize {
            height: 60,
            width: 64
        })
    ));
    let net = net.with_input_size(64, 96).unwrap();
    assert_eq!(net.input_size(), Some((64, 96)));
    assert_eq!(SimOnly::native().input_size(), None);
    assert_eq!(SimOnly::at(64, 96).input_size(), Some((64, 96)));
    assert_eq!(SimOnly::at(64, 96).name(), "sim-only");

    fn describe<S: Segmenter>(s: S) -> (String, bool, Option<(u32, u32)>) {
        (s.name().to_string(), s.needs_sim_mask(), s.input_size())
    }
    assert_eq!(
        describe(&net),
        ("ternausnet11".to_string(), false, Some((64, 96)))
    );
    let boxed: Box<dyn Segmenter> = Box::new(SimOnly::native());
    assert_eq!(
        describe(boxed),
        ("sim-only (native)".to_string(), true, None)
    );
    let shared: Arc<dyn Segmenter> = Arc::new(net);
    assert_eq!(
        describe(shared.clone()),
        ("ternausnet11".to_string(), false, Some((64, 96)))
    );
    // Through the blanket impl for `&S`, predict is the inner method's.
    let mask = GrayImage::from_fn(64, 64, |x, _| Luma([if x < 10 { 255 } else { 0 }]));
    let by_ref: &SimOnly = &SimOnly::native();
    let p =
        <&SimOnly as Segmenter>::predict(&by_ref, &[RgbImage::new(64, 64)], Some(&[mask])).unwrap();
    assert_eq!(
        (p[0].get_pixel(3, 3).0[0], p[0].get_pixel(30, 3).0[0]),
        (1.0, 0.0)
    );
}

fn meta(kind: ModelKind, epoch: usize) -> CheckpointMeta {
    CheckpointMeta {
        format: kinseg_model::checkpoint::CHECKPOINT_FORMAT,
        model: kind,
        width: 0.125,
        input_height: 64,
        input_width: 64,
        epoch,
        val_iou: 0.25,
        best_val_iou: 0.5,
        seed: 3,
        loss: LossKind::BceSoftIou,
        run: None,
    }
}

#[test]
fn checkpoint_metadata_is_in_the_header_and_wins_over_the_sidecar() {
    let dir = tempfile::tempdir().unwrap();
    let net = Network::new(ModelKind::RASNET, Width::new(0.125).unwrap(), 5).unwrap();
    let path = dir.path().join("best.safetensors");
    let m = meta(ModelKind::RASNET, 4);
    kinseg_model::save_checkpoint(&net, &m, &path).unwrap();

    // The safetensors crate's own reader finds the metadata under "kinseg.meta".
    let bytes = std::fs::read(&path).unwrap();
    let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
    let stored = header.metadata().as_ref().unwrap()["kinseg.meta"].clone();
    let v: serde_json::Value = serde_json::from_str(&stored).unwrap();
    assert_eq!(v["model"], "rasnet");
    assert_eq!(v["epoch"], 4);
    // The sidecar is a human-readable copy of the same metadata.
    let side: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("best.json")).unwrap()).unwrap();
    assert_eq!(side, v);
    // No temporary file is left behind.
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 2, "{names:?}");

    // A sidecar that disagrees is ignored.
    std::fs::write(
        dir.path().join("best.json"),
        serde_json::to_string(&meta(ModelKind::DUAL, 9)).unwrap(),
    )
    .unwrap();
    assert_eq!(kinseg_model::read_meta(&path).unwrap(), m);
    std::fs::remove_file(dir.path().join("best.json")).unwrap();
    let (back, read) = kinseg_model::load_checkpoint(&path, Some(ModelKind::RASNET)).unwrap();
    assert_eq!(read, m);
    assert_eq!(back.input_size(), Some((64, 64)));
}

#[test]
fn an_old_checkpoint_without_header_metadata_loads_from_its_sidecar() {
    // Written the way kinseg wrote checkpoints before the metadata moved into the header: candle's
    // safetensors writer (no metadata) and a pretty-printed JSON sidecar.
    let dir = tempfile::tempdir().unwrap();
    let net = Network::new(ModelKind::TERNAUSNET11, Width::new(0.125).unwrap(), 11).unwrap();
    let path = dir.path().join("old.safetensors");
    let map: HashMap<String, Tensor> = net
        .sorted_vars()
        .unwrap()
        .into_iter()
        .map(|(k, v)| (k, v.as_tensor().clone()))
        .collect();
    candle_core::safetensors::save(&map, &path).unwrap();
    let sidecar = r#"{
  "format": 1,
  "model": "ternausnet11",
  "width": 0.125,
  "input_height": 64,
  "input_width": 96,
  "epoch": 7,
  "val_iou": 0.625,
  "best_val_iou": 0.75,
  "seed": 11,
  "loss": {
    "kind": "bce-soft-iou"
  }
}"#;
    std::fs::write(dir.path().join("old.json"), sidecar).unwrap();
    let (back, read) = kinseg_model::load_checkpoint(&path, None).unwrap();
    assert_eq!(read.model, ModelKind::TERNAUSNET11);
    assert_eq!((read.epoch, read.input_width, read.val_iou), (7, 96, 0.625));
    assert_eq!(back.input_size(), Some((64, 96)));
    for ((ka, va), (kb, vb)) in net
        .sorted_vars()
        .unwrap()
        .iter()
        .zip(back.sorted_vars().unwrap().iter())
    {
        assert_eq!(ka, kb);
        let a: Vec<f32> = va.as_tensor().flatten_all().unwrap().to_vec1().unwrap();
        let b: Vec<f32> = vb.as_tensor().flatten_all().unwrap().to_vec1().unwrap();
        assert!(a == b, "{ka} differs");
    }
    // Without its sidecar an old checkpoint says what is missing.
    std::fs::remove_file(dir.path().join("old.json")).unwrap();
    let err = kinseg_model::load_checkpoint(&path, None).unwrap_err();
    assert!(err.to_string().contains("old.json"), "{err}");
}

#[test]
fn the_default_duals_logits_move_with_its_mask_gain_and_the_papers_has_none() {
    assert_eq!(ModelKind::DUAL_PAPER.as_str(), "dual-paper");
    assert_eq!(
        "dual-paper".parse::<ModelKind>().unwrap().as_str(),
        "dual-paper"
    );
    let width = Width::new(0.125).unwrap();
    // A bar mask on a textured frame; 64×64 input.
    let mask = GrayImage::from_fn(64, 64, |x, y| {
        Luma([if (20..36).contains(&x) && y > 8 {
            255
        } else {
            0
        }])
    });
    let frame = RgbImage::from_fn(64, 64, |x, y| {
        Rgb([(x * 4) as u8, (y * 4) as u8, ((x + y) * 2) as u8])
    });
    for kind in [ModelKind::DUAL, ModelKind::DUAL_VGG] {
        let net = Network::new(kind, width, 0).unwrap();
        let x = kinseg_model::frames_to_tensor(std::slice::from_ref(&frame), net.device()).unwrap();
        let m = kinseg_model::masks_to_tensor(std::slice::from_ref(&mask), net.device()).unwrap();
        let logits = |net: &Network| -> Vec<f32> {
            net.forward_t(&x, Some(&m), false)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1()
                .unwrap()
        };
        // The gain is a learned scalar, initialised to 3. Raising it by 1 adds exactly 2·mask − 1 to every logit:
        // +1 on the bar, −1 elsewhere (the path is logits + gain · (2·mask − 1)).
        let vars: HashMap<String, candle_core::Var> =
            net.sorted_vars().unwrap().into_iter().collect();
        let gain = vars.get("mask_gain").expect("mask_gain");
        assert_eq!(gain.as_tensor().to_vec1::<f32>().unwrap(), vec![3.0]);
        let before = logits(&net);
        gain.set(&Tensor::new(&[4.0f32], net.device()).unwrap())
            .unwrap();
        let after = logits(&net);
        for (i, (a, b)) in after.iter().zip(&before).enumerate() {
            let (px, py) = ((i % 64) as u32, (i / 64) as u32);
            let expected = if mask.get_pixel(px, py).0[0] == 255 {
                1.0
            } else {
                -1.0
            };
            assert!(
                (a - b - expected).abs() < 1e-3 * (1.0 + b.abs()),
                "{kind} ({px}, {py}): {b} → {a}"
            );
        }
        // The decoder reads the mask too (the sim branch), not only the direct path: with the gain at 0, an
        // empty mask gives other logits.
        gain.set(&Tensor::new(&[0.0f32], net.device()).unwrap())
            .unwrap();
        let with_mask = logits(&net);
        let blank = Tensor::zeros_like(&m).unwrap();
        let without: Vec<f32> = net
            .forward_t(&x, Some(&blank), false)
            .unwrap()
            .flatten_all()
            .unwrap()
            .to_vec1()
            .unwrap();
        assert!(
            with_mask.iter().zip(&without).any(|(a, b)| a != b),
            "{kind}: the decoder ignores the mask"
        );
    }
    // The sim stem has 16 channels at 1/8 width (the paper's 64 · 1/8 = 8); the paper's network has no gain.
    let stem = |kind| {
        Network::new(kind, width, 0)
            .unwrap()
            .sorted_vars()
            .unwrap()
            .into_iter()
            .find(|(k, v)| k.starts_with("sim.stem") && v.as_tensor().rank() == 4)
            .map(|(_, v)| v.as_tensor().dims()[0])
            .unwrap()
    };
    assert_eq!(stem(ModelKind::DUAL), 16);
    assert_eq!(stem(ModelKind::DUAL_VGG), 16);
    assert_eq!(stem(ModelKind::DUAL_PAPER), 8);
    assert!(!Network::new(ModelKind::DUAL_PAPER, width, 0)
        .unwrap()
        .sorted_vars()
        .unwrap()
        .iter()
        .any(|(k, _)| k == "mask_gain"));
}
