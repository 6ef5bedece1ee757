//! The pipeline's plug-in points used from outside the crates: a network defined here (its own
//! `Architecture`) and a metric defined here (images only, no confusion counts) run through `Experiment` beside
//! the built-in sim-only baseline and IoU, and the noise study runs on them through the same traits.
//! Expected values come from the dataset's own PNG files, counted here pixel by pixel.
#![allow(clippy::unwrap_used)]

use std::any::Any;

use candle_core::{Device, Module, Tensor};
use candle_nn::VarBuilder;
use image::GrayImage;
use kinseg::{Experiment, InputCache, NoiseStudy, SmokeSpec};
use kinseg_data::{
    generate, read_gray, Dataset, SimMaskSource, SimulationFiles, Split, SynthConfig,
};
use kinseg_metrics::{metric_by_name, Metric, MetricsError, Threshold};
use kinseg_model::layers::{conv2d, Conv, Width};
use kinseg_model::{Architecture, ModelError, NetModule, Network, Segmenter, SimOnly};

/// Logits = a 1×1 convolution of the simulated mask (the frame is ignored).
#[derive(Debug)]
struct MaskEcho {
    head: Conv,
}

impl NetModule for MaskEcho {
    fn forward_t(
        &self,
        _x: &Tensor,
        sim: Option<&Tensor>,
        _train: bool,
    ) -> kinseg_model::Result<Tensor> {
        let sim = sim.ok_or_else(|| ModelError::Input("mask-echo needs the mask".into()))?;
        Ok(self.head.forward(sim)?)
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
}

struct MaskEchoArch;

impl Architecture for MaskEchoArch {
    fn name(&self) -> &'static str {
        "mask-echo"
    }
    fn needs_sim_mask(&self) -> bool {
        true
    }
    fn has_batch_norm(&self) -> bool {
        false
    }
    // The input-size rule is the default one (multiples of 32): the test frames are 160×128.
    fn activation_bytes_per_pixel(&self) -> f64 {
        2.0 * 4.0
    }
    fn build(&self, _width: Width, vb: VarBuilder) -> kinseg_model::Result<Box<dyn NetModule>> {
        Ok(Box::new(MaskEcho {
            head: conv2d(1, 1, 1, 1, 0, true, vb.pp("head"))?,
        }))
    }
}

static MASK_ECHO: MaskEchoArch = MaskEchoArch;

/// The share of pixels on which the prediction (at the threshold) and the ground truth (≥ 128) agree: scored
/// from the images only.
struct Agreement;

impl Metric for Agreement {
    fn name(&self) -> &str {
        "agreement"
    }
    fn score_images(
        &self,
        pred: &GrayImage,
        gt: &GrayImage,
        threshold: Threshold,
    ) -> Result<f64, MetricsError> {
        let same = pred
            .as_raw()
            .iter()
            .zip(gt.as_raw())
            .filter(|(&p, &g)| threshold.is_tool(p) == (g >= 128))
            .count();
        Ok(same as f64 / pred.as_raw().len() as f64)
    }
}

/// IoU and agreement of a binary mask against a ground truth, counted here.
fn by_hand(mask: &GrayImage, gt: &GrayImage) -> (f64, f64) {
    let (mut tp, mut fp, mut fn_, mut same) = (0u64, 0u64, 0u64, 0u64);
    for (&m, &g) in mask.as_raw().iter().zip(gt.as_raw()) {
        let (m, g) = (m >= 128, g >= 128);
        match (m, g) {
            (true, true) => tp += 1,
            (true, false) => fp += 1,
            (false, true) => fn_ += 1,
            (false, false) => {}
        }
        same += u64::from(m == g);
    }
    let union = tp + fp + fn_;
    let iou = if union == 0 {
        1.0
    } else {
        tp as f64 / union as f64
    };
    (iou, same as f64 / mask.as_raw().len() as f64)
}

/// The echo network with logits 20·mask − 10: probability ≈ 1 on the mask, ≈ 0 off it.
fn mask_echo() -> Network {
    let net = Network::with_architecture(&MASK_ECHO, Width::FULL, 0, Device::Cpu).unwrap();
    let vars = net.varmap().data().lock().unwrap();
    vars["head.weight"]
        .set(&Tensor::new(&[[[[20f32]]]], &Device::Cpu).unwrap())
        .unwrap();
    vars["head.bias"]
        .set(&Tensor::new(&[-10f32], &Device::Cpu).unwrap())
        .unwrap();
    drop(vars);
    net
}

#[test]
fn a_network_and_a_metric_from_outside_the_crates_run_through_experiment() {
    let dir = tempfile::tempdir().unwrap();
    let data = dir.path().join("data");
    let cfg = SynthConfig {
        videos: 4,
        frames: 3,
        width: 160,
        height: 128,
        seed: 5,
        ..SynthConfig::default()
    };
    generate(&data, &cfg, Default::default(), &|| {}).unwrap();
    let ds = Dataset::open(&data).unwrap();
    let test: Vec<_> = ds.split(Split::Test).collect();
    assert!(!test.is_empty());

    let methods: Vec<Box<dyn Segmenter>> = vec![Box::new(mask_echo()), Box::new(SimOnly::native())];
    let metrics: Vec<Box<dyn Metric + Send + Sync>> =
        vec![Box::new(Agreement), metric_by_name("iou").unwrap()];
    let mut exp = Experiment {
        methods,
        metrics,
        smoke: Some(SmokeSpec {
            seed: 1,
            alpha: 0.5,
        }),
        threshold: Threshold::new(0.3).unwrap(),
        batch: 2,
        reference: Some("sim-only (native)".into()),
        overlays: false,
        only: None,
        oracle: None,
        inputs: InputCache::default(),
    };
    let outcome = exp.run(&data, &test, &SimulationFiles, &|_| {}).unwrap();
    let agreement = outcome.report("agreement").unwrap();
    let iou = outcome.report("iou").unwrap();
    assert_eq!(iou.method_names(), ["mask-echo", "sim-only (native)"]);

    // Every frame, clean then smoky (the echo ignores the frame, so both conditions score the same).
    let mut expected_iou = Vec::new();
    let mut expected_agreement = Vec::new();
    for _ in 0..2 {
        for video in &test {
            for rec in &video.frames {
                let sim = read_gray(rec.simulation.as_ref().unwrap()).unwrap();
                let gt = read_gray(&rec.ground_truth[0]).unwrap();
                let (i, a) = by_hand(&sim, &gt);
                expected_iou.push(i);
                expected_agreement.push(a);
            }
        }
    }
    assert_eq!(iou.frames().len(), expected_iou.len());
    for name in ["mask-echo", "sim-only (native)"] {
        assert_eq!(iou.scores(name).unwrap(), expected_iou.as_slice(), "{name}");
        assert_eq!(
            agreement.scores(name).unwrap(),
            expected_agreement.as_slice(),
            "{name}"
        );
    }
    assert!(expected_iou.iter().any(|&v| v > 0.3 && v < 1.0));

    // The noise study through the same traits: at 0 mm the masks as recorded (the main run's scores), at
    // 3 mm each base moved, which the echo and the sim-only baseline feel alike.
    let sims_at = |mm: f64| -> kinseg::experiment::Result<Box<dyn SimMaskSource>> {
        Ok(Box::new(kinseg::noise_simulation(mm, 2)?))
    };
    let study = NoiseStudy::run(
        &mut exp,
        "iou",
        &outcome.reports,
        &data,
        &test,
        &[0.0, 3.0],
        &sims_at,
        &mut (),
    )
    .unwrap();
    let methods: Vec<&str> = exp.methods.iter().map(|m| m.name()).collect();
    assert_eq!(
        methods,
        ["mask-echo", "sim-only (native)"],
        "the methods come back in order"
    );
    assert_eq!(exp.metrics.len(), 2, "the metrics come back");
    let cell = |level: f64, method: &str| {
        study
            .rows
            .iter()
            .find(|r| r.base_error_mm == level && r.condition == "clean" && r.method == method)
            .unwrap()
            .summary
            .median
    };
    let clean = &expected_iou[..expected_iou.len() / 2];
    assert_eq!(
        cell(0.0, "mask-echo"),
        kinseg_metrics::Summary::of(clean).unwrap().median
    );
    assert_eq!(cell(3.0, "mask-echo"), cell(3.0, "sim-only (native)"));
    assert!(cell(3.0, "sim-only (native)") < cell(0.0, "sim-only (native)"));
}
