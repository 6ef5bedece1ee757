//! Timing of forward passes and training steps (for `kinseg bench`; the PyTorch counterpart with the same
//! protocol is `crates/model/benches/pytorch_bench.py`).

use std::time::Instant;

use candle_core::{DType, Tensor};
use serde::Serialize;

use crate::error::{ModelError, Result};
use crate::layers::{check_size, Width};
use crate::loss::{loss, LossKind};
use crate::net::Network;
use crate::optim::{Adam, AdamParams};
use crate::registry::ModelKind;

/// Benchmark settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BenchConfig {
    /// Network.
    pub model: ModelKind,
    /// Width multiplier.
    pub width: f64,
    /// Input height.
    pub height: usize,
    /// Input width.
    pub width_px: usize,
    /// Batch size.
    pub batch: usize,
    /// Also time training steps.
    pub train: bool,
    /// Timed repetitions.
    pub runs: usize,
    /// Untimed warm-up repetitions.
    pub warmup: usize,
}

/// Benchmark result (the JSON line of `kinseg bench`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct BenchResult {
    /// Network name.
    pub model: String,
    /// Width multiplier.
    pub width: f64,
    /// `HxW`.
    pub size: String,
    /// Batch size.
    pub batch: usize,
    /// Median eval-mode forward time (ms).
    pub forward_ms_median: f64,
    /// Median training step (train-mode forward, loss, backward, Adam step) time (ms), when asked for.
    pub train_step_ms_median: Option<f64>,
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        return f64::NAN;
    }
    if n % 2 == 1 {
        v[n / 2]
    } else {
        (v[n / 2 - 1] + v[n / 2]) / 2.0
    }
}

/// Times `cfg.runs` forward passes (and training steps) after `cfg.warmup` untimed ones, on random input.
pub fn bench(cfg: &BenchConfig) -> Result<BenchResult> {
    check_size(cfg.height, cfg.width_px)?;
    if cfg.runs == 0 || cfg.batch == 0 {
        return Err(ModelError::Input(
            "runs and batch must be at least 1".into(),
        ));
    }
    let net = Network::new(cfg.model, Width::new(cfg.width)?, 0)?;
    let dev = net.device().clone();
    let shape = |c: usize| (cfg.batch, c, cfg.height, cfg.width_px);
    let x = Tensor::randn(0f32, 1.0, shape(3), &dev)?;
    let sim = Tensor::rand(0f32, 1.0, shape(1), &dev)?
        .ge(0.5)?
        .to_dtype(DType::F32)?;
    let g = Tensor::rand(0f32, 1.0, shape(1), &dev)?
        .ge(0.7)?
        .to_dtype(DType::F32)?;
    let mut fwd = Vec::with_capacity(cfg.runs);
    for i in 0..cfg.warmup + cfg.runs {
        let t = Instant::now();
        let y = net.forward_t(&x, Some(&sim), false)?;
        let _ = y.sum_all()?.to_scalar::<f32>()?;
        if i >= cfg.warmup {
            fwd.push(t.elapsed().as_secs_f64() * 1e3);
        }
    }
    let train_step_ms_median = if cfg.train {
        // The optimiser `train` uses (Adam, lr 1e-3, no weight decay: PyTorch's side in the comparisons).
        let mut opt = Adam::new(net.trainable_vars()?, AdamParams::default())?;
        let mut steps = Vec::with_capacity(cfg.runs);
        for i in 0..cfg.warmup + cfg.runs {
            let t = Instant::now();
            let y = net.forward_t(&x, Some(&sim), true)?;
            let l = loss(LossKind::BceSoftIou, &y, &g)?;
            opt.backward_step(&l)?;
            if i >= cfg.warmup {
                steps.push(t.elapsed().as_secs_f64() * 1e3);
            }
        }
        Some(median(steps))
    } else {
        None
    };
    Ok(BenchResult {
        model: cfg.model.as_str().to_string(),
        width: cfg.width,
        size: format!("{}x{}", cfg.height, cfg.width_px),
        batch: cfg.batch,
        forward_ms_median: median(fwd),
        train_step_ms_median,
    })
}
