//! Adam with its state exposed, so that `--resume` continues exactly where a run stopped.
//!
//! The update is candle-nn's `AdamW` step, operation for operation (β = (0.9, 0.999), ε = 1e-8, no weight
//! decay in kinseg's use), so a run gives the same weights as with `AdamW`; unlike `AdamW` the first and second
//! moments and the step count can be read and restored. [`TrainState`] is what a `last` checkpoint stores
//! besides the weights: the moments (`optim.m.<key>`, `optim.v.<key>`), the step count, the last finished epoch
//! and the best validation IoU so far, all in the same safetensors file as the weights (one atomic rename
//! keeps them consistent). Keys under `optim.` are never network weights; the checkpoint loader skips them.

use std::collections::HashMap;
use std::path::Path;

use std::sync::Mutex;

use candle_core::backprop::GradStore;
use candle_core::{DType, Device, Tensor, Var};

use crate::error::{ModelError, Result};
use crate::ops::adam::{AdamCoefs, AdamStep};
use crate::ops::{self, Real};

/// The prefix of every optimiser-state key in a checkpoint.
pub const OPTIM_PREFIX: &str = "optim.";

/// Adam's hyper-parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AdamParams {
    /// Learning rate.
    pub lr: f64,
    /// First-moment decay.
    pub beta1: f64,
    /// Second-moment decay.
    pub beta2: f64,
    /// Denominator offset.
    pub eps: f64,
    /// Decoupled weight decay (AdamW); 0 is Adam.
    pub weight_decay: f64,
}

impl Default for AdamParams {
    fn default() -> Self {
        Self {
            lr: 1e-3,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        }
    }
}

/// Adam's first and second moments of one weight.
#[derive(Debug)]
enum Moments {
    /// A CPU f32 weight: plain buffers, updated in place with the weight by one fused pass
    /// ([`crate::ops::adam`]).
    F32 { m: Vec<f32>, v: Vec<f32> },
    /// A CPU f64 weight, likewise.
    F64 { m: Vec<f64>, v: Vec<f64> },
    /// Elsewhere (or with candle's own kernels selected): tensors, updated by candle's operations.
    Tensors { m: Var, v: Var },
}

impl Moments {
    /// Zero moments for `var`.
    fn zeros(var: &Var) -> Result<Self> {
        let n = var.elem_count();
        Ok(match var.dtype() {
            DType::F32 if ops::supported(var) => Self::F32 {
                m: vec![0.0; n],
                v: vec![0.0; n],
            },
            DType::F64 if ops::supported(var) => Self::F64 {
                m: vec![0.0; n],
                v: vec![0.0; n],
            },
            _ => Self::Tensors {
                m: Var::zeros(var.shape(), var.dtype(), var.device())?,
                v: Var::zeros(var.shape(), var.dtype(), var.device())?,
            },
        })
    }

    /// The moments as tensors of `var`'s shape (copies).
    fn tensors(&self, var: &Var) -> Result<(Tensor, Tensor)> {
        let dev = Device::Cpu;
        Ok(match self {
            Self::F32 { m, v } => (
                Tensor::from_slice(m, var.shape(), &dev)?,
                Tensor::from_slice(v, var.shape(), &dev)?,
            ),
            Self::F64 { m, v } => (
                Tensor::from_slice(m, var.shape(), &dev)?,
                Tensor::from_slice(v, var.shape(), &dev)?,
            ),
            Self::Tensors { m, v } => (m.as_tensor().copy()?, v.as_tensor().copy()?),
        })
    }

    /// Sets the moments from tensors of the weight's shape, dtype and device.
    fn set(&mut self, new_m: &Tensor, new_v: &Tensor) -> Result<()> {
        match self {
            Self::F32 { m, v } => {
                *m = new_m.flatten_all()?.to_vec1()?;
                *v = new_v.flatten_all()?.to_vec1()?;
            }
            Self::F64 { m, v } => {
                *m = new_m.flatten_all()?.to_vec1()?;
                *v = new_v.flatten_all()?.to_vec1()?;
            }
            Self::Tensors { m, v } => {
                m.set(new_m)?;
                v.set(new_v)?;
            }
        }
        Ok(())
    }
}

#[derive(Debug)]
struct Slot {
    key: String,
    var: Var,
    moments: Moments,
}

/// One fused in-place Adam step of a CPU weight.
fn fused_step<T: Real>(
    var: &Var,
    g: &Tensor,
    m: &mut [T],
    v: &mut [T],
    coefs: AdamCoefs,
) -> Result<()> {
    let g = if g.is_contiguous() && g.dtype() == var.dtype() {
        g.clone()
    } else {
        g.to_dtype(var.dtype())?.contiguous()?
    };
    let op = AdamStep {
        coefs,
        moments: Mutex::new((m, v)),
    };
    var.as_tensor().inplace_op2(&g, &op)?;
    Ok(())
}

/// Adam over named variables.
#[derive(Debug)]
pub struct Adam {
    slots: Vec<Slot>,
    params: AdamParams,
    step_t: usize,
}

impl Adam {
    /// Adam over `vars` (key, variable), moments zero, step 0.
    pub fn new(vars: Vec<(String, Var)>, params: AdamParams) -> Result<Self> {
        let slots = vars
            .into_iter()
            .filter(|(_, var)| var.dtype().is_float())
            .map(|(key, var)| {
                let moments = Moments::zeros(&var)?;
                Ok(Slot { key, var, moments })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Self {
            slots,
            params,
            step_t: 0,
        })
    }

    /// Steps taken.
    pub fn step_count(&self) -> usize {
        self.step_t
    }

    /// Backpropagates `loss` and takes one step.
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<()> {
        let grads = loss.backward()?;
        self.step(&grads)
    }

    /// One step with `grads` (candle-nn `AdamW::step`, the same operations in the same order; on the CPU fused
    /// into one in-place pass per weight, bit for bit the same).
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        self.step_t += 1;
        let p = self.params;
        let lr_lambda = p.lr * p.weight_decay;
        let t = i32::try_from(self.step_t).unwrap_or(i32::MAX);
        let scale_m = 1f64 / (1f64 - p.beta1.powi(t));
        let scale_v = 1f64 / (1f64 - p.beta2.powi(t));
        let coefs = AdamCoefs {
            beta1: p.beta1,
            beta2: p.beta2,
            eps: p.eps,
            lr: p.lr,
            decay: 1f64 - lr_lambda,
            scale_m,
            scale_v,
        };
        for s in &mut self.slots {
            let Some(g) = grads.get(&s.var) else {
                continue;
            };
            match &mut s.moments {
                Moments::F32 { m, v } => fused_step(&s.var, g, m, v, coefs)?,
                Moments::F64 { m, v } => fused_step(&s.var, g, m, v, coefs)?,
                Moments::Tensors { m, v } => {
                    let next_m = ((m.as_tensor() * p.beta1)? + (g * (1.0 - p.beta1))?)?;
                    let next_v = ((v.as_tensor() * p.beta2)? + (g.sqr()? * (1.0 - p.beta2))?)?;
                    let m_hat = (&next_m * scale_m)?;
                    let v_hat = (&next_v * scale_v)?;
                    let next_theta = (s.var.as_tensor() * (1f64 - lr_lambda))?;
                    let adjusted = (m_hat / (v_hat.sqrt()? + p.eps)?)?;
                    let next_theta = (next_theta - (adjusted * p.lr)?)?;
                    m.set(&next_m)?;
                    v.set(&next_v)?;
                    s.var.set(&next_theta)?;
                }
            }
        }
        Ok(())
    }

    /// The moments and step count as checkpoint tensors (`optim.m.<key>`, `optim.v.<key>`, `optim.step`).
    pub fn state_tensors(&self) -> Result<Vec<(String, Tensor)>> {
        let mut out = Vec::with_capacity(2 * self.slots.len() + 1);
        for s in &self.slots {
            let (m, v) = s.moments.tensors(&s.var)?;
            out.push((format!("{OPTIM_PREFIX}m.{}", s.key), m));
            out.push((format!("{OPTIM_PREFIX}v.{}", s.key), v));
        }
        out.push((
            format!("{OPTIM_PREFIX}step"),
            Tensor::new(&[self.step_t as i64], &Device::Cpu)?,
        ));
        Ok(out)
    }

    /// Restores the moments and step count from checkpoint tensors; every moment must be present with its
    /// variable's shape (checked before anything changes). `path` names the file in errors.
    pub fn restore(&mut self, tensors: &HashMap<String, Tensor>, path: &Path) -> Result<()> {
        let bad = |reason: String| ModelError::Checkpoint {
            path: path.to_path_buf(),
            reason,
        };
        let step = scalar_i64(tensors, &format!("{OPTIM_PREFIX}step"), path)?;
        let step = usize::try_from(step)
            .map_err(|_| bad(format!("optimiser step count {step} is negative")))?;
        let mut found = Vec::with_capacity(self.slots.len());
        for s in &self.slots {
            let mut pair = Vec::with_capacity(2);
            for which in ["m", "v"] {
                let key = format!("{OPTIM_PREFIX}{which}.{}", s.key);
                let t = tensors.get(&key).ok_or_else(|| {
                    bad(format!(
                        "optimiser state {key:?} is missing (a checkpoint written before kinseg saved Adam's moments?)"
                    ))
                })?;
                if t.dims() != s.var.dims() {
                    return Err(ModelError::ShapeMismatch {
                        path: path.to_path_buf(),
                        key,
                        file: t.dims().to_vec(),
                        expected: s.var.dims().to_vec(),
                    });
                }
                let t = t.to_dtype(s.var.dtype())?.to_device(s.var.device())?;
                if which == "v" && !all_finite_non_negative(&t)? {
                    return Err(bad(format!(
                        "optimiser state {key:?} holds negative or non-finite values"
                    )));
                }
                pair.push(t);
            }
            found.push(pair);
        }
        for (s, pair) in self.slots.iter_mut().zip(found) {
            s.moments.set(&pair[0], &pair[1])?;
        }
        self.step_t = step;
        Ok(())
    }
}

fn all_finite_non_negative(t: &Tensor) -> Result<bool> {
    let v: Vec<f32> = t.flatten_all()?.to_dtype(DType::F32)?.to_vec1()?;
    Ok(v.iter().all(|x| x.is_finite() && *x >= 0.0))
}

/// Where a run stopped, as a `last` checkpoint stores it besides the weights and Adam's moments.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrainState {
    /// The last finished epoch (0-based).
    pub epoch: usize,
    /// The best validation IoU so far.
    pub best_val_iou: f64,
}

impl TrainState {
    /// As checkpoint tensors (`optim.epoch`, `optim.best_val_iou`).
    pub fn to_tensors(self) -> Result<Vec<(String, Tensor)>> {
        Ok(vec![
            (
                format!("{OPTIM_PREFIX}epoch"),
                Tensor::new(&[self.epoch as i64], &Device::Cpu)?,
            ),
            (
                format!("{OPTIM_PREFIX}best_val_iou"),
                Tensor::new(&[self.best_val_iou], &Device::Cpu)?,
            ),
        ])
    }

    /// From checkpoint tensors; `path` names the file in errors.
    pub fn from_tensors(tensors: &HashMap<String, Tensor>, path: &Path) -> Result<Self> {
        let epoch = scalar_i64(tensors, &format!("{OPTIM_PREFIX}epoch"), path)?;
        let epoch = usize::try_from(epoch).map_err(|_| ModelError::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("epoch {epoch} is negative"),
        })?;
        let key = format!("{OPTIM_PREFIX}best_val_iou");
        let best_val_iou = scalar_tensor(tensors, &key, path)?
            .to_dtype(DType::F64)?
            .to_vec1::<f64>()?[0];
        if best_val_iou.is_nan() || best_val_iou > 1.0 {
            return Err(ModelError::Checkpoint {
                path: path.to_path_buf(),
                reason: format!("best validation IoU {best_val_iou} is not in [0, 1]"),
            });
        }
        Ok(Self {
            epoch,
            best_val_iou,
        })
    }
}

fn scalar_tensor<'a>(
    tensors: &'a HashMap<String, Tensor>,
    key: &str,
    path: &Path,
) -> Result<&'a Tensor> {
    let t = tensors.get(key).ok_or_else(|| ModelError::Checkpoint {
        path: path.to_path_buf(),
        reason: format!(
            "{key:?} is missing: not a `last` checkpoint with optimiser state (written by an older kinseg, or a `best` checkpoint?)"
        ),
    })?;
    if t.dims() != [1] {
        return Err(ModelError::ShapeMismatch {
            path: path.to_path_buf(),
            key: key.to_string(),
            file: t.dims().to_vec(),
            expected: vec![1],
        });
    }
    Ok(t)
}

fn scalar_i64(tensors: &HashMap<String, Tensor>, key: &str, path: &Path) -> Result<i64> {
    let t = scalar_tensor(tensors, key, path)?;
    if t.dtype() != DType::I64 {
        return Err(ModelError::Checkpoint {
            path: path.to_path_buf(),
            reason: format!("{key:?} has dtype {:?}, expected i64", t.dtype()),
        });
    }
    Ok(t.to_vec1::<i64>()?[0])
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use candle_nn::Optimizer;

    /// Ten steps of [`Adam`] and of candle-nn's `AdamW` (no weight decay) on the same quadratic give the same
    /// bits; after a save/restore of the state in the middle, still the same bits.
    #[test]
    fn matches_candle_adamw_bit_for_bit_across_a_restore() {
        let dev = Device::Cpu;
        let init = Tensor::new(&[[0.5f32, -1.5, 2.0], [3.0, 0.25, -0.75]], &dev).unwrap();
        let target = Tensor::new(&[[1.0f32, 2.0, 3.0], [-1.0, 0.0, 1.0]], &dev).unwrap();
        let loss = |w: &Var| {
            (w.as_tensor() - &target)
                .unwrap()
                .sqr()
                .unwrap()
                .sum_all()
                .unwrap()
        };
        let params = candle_nn::ParamsAdamW {
            lr: 0.1,
            beta1: 0.9,
            beta2: 0.999,
            eps: 1e-8,
            weight_decay: 0.0,
        };
        let a = Var::from_tensor(&init).unwrap();
        let mut reference = candle_nn::AdamW::new(vec![a.clone()], params.clone()).unwrap();
        let b = Var::from_tensor(&init).unwrap();
        let ours_params = AdamParams {
            lr: 0.1,
            ..AdamParams::default()
        };
        let mut ours = Adam::new(vec![("w".into(), b.clone())], ours_params).unwrap();
        for step in 0..10 {
            if step == 5 {
                // Save and restore into a fresh optimiser over a fresh copy of the weights.
                let state: HashMap<String, Tensor> =
                    ours.state_tensors().unwrap().into_iter().collect();
                let copy = Var::from_tensor(&b.as_tensor().copy().unwrap()).unwrap();
                let mut fresh = Adam::new(vec![("w".into(), copy.clone())], ours_params).unwrap();
                fresh.restore(&state, Path::new("state")).unwrap();
                assert_eq!(fresh.step_count(), 5);
                ours = fresh;
                let b_new = copy;
                reference.backward_step(&loss(&a)).unwrap();
                ours.backward_step(&loss(&b_new)).unwrap();
                let (x, y): (Vec<f32>, Vec<f32>) = (
                    a.flatten_all().unwrap().to_vec1().unwrap(),
                    b_new.flatten_all().unwrap().to_vec1().unwrap(),
                );
                assert_eq!(x, y, "step {step}");
                for _ in 6..10 {
                    reference.backward_step(&loss(&a)).unwrap();
                    ours.backward_step(&loss(&b_new)).unwrap();
                }
                let (x, y): (Vec<f32>, Vec<f32>) = (
                    a.flatten_all().unwrap().to_vec1().unwrap(),
                    b_new.flatten_all().unwrap().to_vec1().unwrap(),
                );
                assert_eq!(x, y, "after 10 steps");
                return;
            }
            reference.backward_step(&loss(&a)).unwrap();
            ours.backward_step(&loss(&b)).unwrap();
        }
    }

    /// The fused CPU step on a weight of several parallel chunks (f32) and on an f64 weight, with weight
    /// decay, against candle-nn's `AdamW` over six steps: the same bits.
    #[test]
    fn the_fused_step_matches_adamw_on_large_and_f64_weights() {
        let dev = Device::Cpu;
        let n = 3 * (1 << 14) + 123;
        let params = AdamParams {
            lr: 0.01,
            weight_decay: 0.05,
            ..AdamParams::default()
        };
        let reference_params = candle_nn::ParamsAdamW {
            lr: params.lr,
            beta1: params.beta1,
            beta2: params.beta2,
            eps: params.eps,
            weight_decay: params.weight_decay,
        };
        for dtype in [DType::F32, DType::F64] {
            let init = Tensor::randn(0f32, 1.0, n, &dev)
                .unwrap()
                .to_dtype(dtype)
                .unwrap();
            let target = Tensor::randn(0f32, 1.0, n, &dev)
                .unwrap()
                .to_dtype(dtype)
                .unwrap();
            // A loss whose gradient differs in sign and size per element: Σ (w − t)⁴ / 4 + Σ w.
            let loss = |w: &Var| {
                let d = (w.as_tensor() - &target).unwrap();
                ((d.sqr().unwrap().sqr().unwrap() * 0.25).unwrap() + w.as_tensor())
                    .unwrap()
                    .sum_all()
                    .unwrap()
            };
            let a = Var::from_tensor(&init).unwrap();
            let b = Var::from_tensor(&init).unwrap();
            let mut reference =
                candle_nn::AdamW::new(vec![a.clone()], reference_params.clone()).unwrap();
            let mut ours = Adam::new(vec![("w".into(), b.clone())], params).unwrap();
            assert!(matches!(
                ours.slots[0].moments,
                Moments::F32 { .. } | Moments::F64 { .. }
            ));
            for _ in 0..6 {
                reference.backward_step(&loss(&a)).unwrap();
                ours.backward_step(&loss(&b)).unwrap();
            }
            let bits = |t: &Tensor| -> Vec<u64> {
                match dtype {
                    DType::F32 => t
                        .to_vec1::<f32>()
                        .unwrap()
                        .iter()
                        .map(|x| u64::from(x.to_bits()))
                        .collect(),
                    _ => t
                        .to_vec1::<f64>()
                        .unwrap()
                        .iter()
                        .map(|x| x.to_bits())
                        .collect(),
                }
            };
            assert_eq!(bits(a.as_tensor()), bits(b.as_tensor()), "{dtype:?}");
            assert_ne!(
                bits(&init),
                bits(b.as_tensor()),
                "{dtype:?}: the steps moved nothing"
            );
        }
    }

    #[test]
    fn a_state_of_another_shape_or_without_steps_is_refused() {
        let dev = Device::Cpu;
        let w = Var::zeros((2, 3), DType::F32, &dev).unwrap();
        let mut opt = Adam::new(vec![("w".into(), w)], AdamParams::default()).unwrap();
        let mut state: HashMap<String, Tensor> = HashMap::new();
        let err = opt.restore(&state, Path::new("x")).unwrap_err().to_string();
        assert!(err.contains("optim.step"), "{err}");
        state.insert("optim.step".into(), Tensor::new(&[3i64], &dev).unwrap());
        state.insert(
            "optim.m.w".into(),
            Tensor::zeros((3, 2), DType::F32, &dev).unwrap(),
        );
        state.insert(
            "optim.v.w".into(),
            Tensor::zeros((2, 3), DType::F32, &dev).unwrap(),
        );
        let err = opt.restore(&state, Path::new("x")).unwrap_err().to_string();
        assert!(err.contains("optim.m.w") && err.contains("[3, 2]"), "{err}");
        state.insert(
            "optim.m.w".into(),
            Tensor::zeros((2, 3), DType::F32, &dev).unwrap(),
        );
        state.insert(
            "optim.v.w".into(),
            Tensor::new(&[[f32::NAN, 0., 0.], [0., 0., 0.]], &dev).unwrap(),
        );
        let err = opt.restore(&state, Path::new("x")).unwrap_err().to_string();
        assert!(err.contains("non-finite"), "{err}");
        assert_eq!(opt.step_count(), 0, "nothing changed by a refused restore");
    }
}
