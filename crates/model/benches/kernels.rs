//! Per-kernel CPU benches: kinseg's custom ops (crate::ops) against candle 0.11.1's own kernels, at the shapes
//! the networks run at 256×320, batch 2. `cargo bench -p kinseg-model --bench kernels` (filter with a name,
//! e.g. `-- conv3x3`). The PyTorch counterpart with the same shapes is `benches/pytorch_kernels.py`.

use std::time::Duration;

use candle_core::{DType, Device, Tensor, Var};
use criterion::{criterion_group, criterion_main, Criterion};
use kinseg_model::layers::{batch_norm, max_pool2x2, Conv};
use kinseg_model::ops::conv::{ConvGeom, Job, Kernel};

#[path = "common/shapes.rs"]
mod shapes;
use shapes::CASES;

fn randn(shape: &[usize]) -> Tensor {
    Tensor::randn(0f32, 1.0, shape, &Device::Cpu).expect("randn")
}

fn candle_forward(c: &shapes::Case, l: &Conv, x: &Tensor) -> Tensor {
    let y = if c.transposed {
        x.conv_transpose2d(l.weight(), c.pad, 0, c.stride, 1)
    } else {
        x.conv2d(l.weight(), c.pad, c.stride, 1, 1)
    }
    .expect("candle conv");
    y.broadcast_add(
        &l.bias()
            .expect("bias")
            .reshape((1, (), 1, 1))
            .expect("reshape"),
    )
    .expect("bias")
}

fn convs(cr: &mut Criterion) {
    let mut g = cr.benchmark_group("conv");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2));
    for c in CASES {
        let (l, _vars) = c.layer();
        let x = Var::from_tensor(&randn(&[2, c.cin, c.hw.0, c.hw.1])).expect("var");
        let y = candle_core::Module::forward(&l, x.as_tensor()).expect("forward");
        let dy = randn(y.dims());
        // The raw kernels on the underlying convolution's geometry.
        let geom = if c.transposed {
            let (ho, wo) = (y.dim(2).expect("h"), y.dim(3).expect("w"));
            ConvGeom::new(2, c.cout, ho, wo, c.cin, c.k, c.stride, c.pad).expect("geom")
        } else {
            ConvGeom::new(2, c.cin, c.hw.0, c.hw.1, c.cout, c.k, c.stride, c.pad).expect("geom")
        };
        let kernel = |job| Kernel { job, geom };
        g.bench_function(format!("{}/fwd/kinseg", c.name), |b| {
            b.iter(|| candle_core::Module::forward(&l, x.as_tensor()).expect("fwd"))
        });
        g.bench_function(format!("{}/fwd/candle", c.name), |b| {
            b.iter(|| candle_forward(c, &l, x.as_tensor()))
        });
        let dx_job = if c.transposed {
            Job::Forward
        } else {
            Job::BackwardInput
        };
        g.bench_function(format!("{}/grad_input/kinseg", c.name), |b| {
            b.iter(|| {
                dy.apply_op2_no_bwd(l.weight(), &kernel(dx_job))
                    .expect("dx")
            })
        });
        let (wx, wdy) = if c.transposed {
            (dy.clone(), x.as_tensor().clone())
        } else {
            (x.as_tensor().clone(), dy.clone())
        };
        g.bench_function(format!("{}/grad_weight/kinseg", c.name), |b| {
            b.iter(|| {
                wx.apply_op2_no_bwd(&wdy, &kernel(Job::BackwardWeight))
                    .expect("dw")
            })
        });
        g.bench_function(format!("{}/fwd_bwd/kinseg", c.name), |b| {
            b.iter(|| {
                let y = candle_core::Module::forward(&l, x.as_tensor()).expect("fwd");
                (y * &dy)
                    .expect("mul")
                    .sum_all()
                    .expect("sum")
                    .backward()
                    .expect("bwd")
            })
        });
        g.bench_function(format!("{}/fwd_bwd/candle", c.name), |b| {
            b.iter(|| {
                let y = candle_forward(c, &l, x.as_tensor());
                (y * &dy)
                    .expect("mul")
                    .sum_all()
                    .expect("sum")
                    .backward()
                    .expect("bwd")
            })
        });
    }
    g.finish();
}

fn norm_pool(cr: &mut Criterion) {
    let mut g = cr.benchmark_group("norm_pool");
    g.sample_size(10)
        .warm_up_time(Duration::from_millis(300))
        .measurement_time(Duration::from_secs(2));
    let vm = candle_nn::VarMap::new();
    let vb = candle_nn::VarBuilder::from_varmap(&vm, DType::F32, &Device::Cpu);
    let bn = batch_norm(256, vb.pp("bn")).expect("bn");
    let inner = candle_nn::batch_norm(256, candle_nn::BatchNormConfig::default(), vb.pp("bn2"))
        .expect("bn2");
    let x = Var::from_tensor(&randn(&[2, 256, 64, 80])).expect("var");
    let dy = randn(&[2, 256, 64, 80]);
    g.bench_function("bn_relu_train_2x256x64x80/fwd_bwd/kinseg", |b| {
        b.iter(|| {
            let y = bn
                .forward_fused(x.as_tensor(), None, true, true)
                .expect("bn");
            (y * &dy)
                .expect("mul")
                .sum_all()
                .expect("sum")
                .backward()
                .expect("bwd")
        })
    });
    g.bench_function("bn_relu_train_2x256x64x80/fwd_bwd/candle", |b| {
        b.iter(|| {
            let y = candle_nn::ModuleT::forward_t(&inner, x.as_tensor(), true)
                .expect("bn")
                .relu()
                .expect("relu");
            (y * &dy)
                .expect("mul")
                .sum_all()
                .expect("sum")
                .backward()
                .expect("bwd")
        })
    });
    g.bench_function("bn_relu_eval_2x256x64x80/fwd/kinseg", |b| {
        b.iter(|| {
            bn.forward_fused(x.as_tensor(), None, true, false)
                .expect("bn")
        })
    });
    let p = Var::from_tensor(&randn(&[2, 64, 256, 320])).expect("var");
    let dp = randn(&[2, 64, 128, 160]);
    g.bench_function("maxpool2x2_2x64x256x320/fwd_bwd/kinseg", |b| {
        b.iter(|| {
            let y = max_pool2x2(p.as_tensor()).expect("pool");
            (y * &dp)
                .expect("mul")
                .sum_all()
                .expect("sum")
                .backward()
                .expect("bwd")
        })
    });
    g.bench_function("maxpool2x2_2x64x256x320/fwd_bwd/candle_reshape_max", |b| {
        b.iter(|| {
            let y = p
                .as_tensor()
                .reshape((2, 64, 128, 2, 160, 2))
                .and_then(|t| t.max(5))
                .and_then(|t| t.max(3))
                .expect("pool");
            (y * &dp)
                .expect("mul")
                .sum_all()
                .expect("sum")
                .backward()
                .expect("bwd")
        })
    });
    g.finish();
}

criterion_group!(benches, convs, norm_pool);
criterion_main!(benches);
