#![allow(clippy::unwrap_used)]
//! Bit-identity of the networks across refactors: the FNV-1a hashes of every parameter after seeded
//! initialisation, of a forward pass (eval and train mode) on a fixed input, of every variable after one
//! Adam step and of that state saved as a checkpoint and loaded back, for every network at width 0.125 on 64×64 inputs.
//!
//! The expected values are the independent source: they were recorded with the code as it was before the
//! networks moved behind the `Architecture` trait and checkpoints into one file (the `enum Net` version of
//! `Network`), and must not change unless the arithmetic is meant to change.
//!
//! They hold per kind of CPU, not across kinds: the `gemm` crate chooses its kernels (AVX2 or AVX-512) and its
//! blocking (from the cache sizes the CPU reports) at run time, and with them the order of the long sums of a
//! convolution. The same code gives other bits on another kind of CPU (the seeded initialisation excepted). Two
//! kinds are recorded: the 2-core AMD EPYC VM with AVX-512 (the values as first recorded) and the 2-core AMD EPYC
//! VM with AVX2 but no AVX-512 (recorded on 2026-12-22 by a clean-clone CI run of commit ab192c9, whose
//! arithmetic is that of dd10364, which held the AVX-512 values). On a CPU of another kind these tests fail and
//! say so; record its values only from code whose values hold on a recorded kind.

use candle_core::{Device, Tensor};
use kinseg_data::hash::{fnv1a as fnv, FNV_OFFSET};
use kinseg_model::layers::Width;
use kinseg_model::loss::{loss, LossKind};
use kinseg_model::optim::{Adam, AdamParams};
use kinseg_model::{ModelKind, Network};

fn hash_tensor(h: u64, t: &Tensor) -> u64 {
    let v: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
    let mut h = fnv(h, format!("{:?}", t.dims()).as_bytes());
    for x in v {
        h = fnv(h, &x.to_le_bytes());
    }
    h
}

fn hash_vars(net: &Network) -> u64 {
    let mut h = FNV_OFFSET;
    for (k, v) in net.sorted_vars().unwrap() {
        h = fnv(h, k.as_bytes());
        h = hash_tensor(h, v.as_tensor());
    }
    h
}

/// Deterministic inputs: frames N×3×64×64 in about [−2, 2], masks and targets in {0, 1}.
fn inputs() -> (Tensor, Tensor, Tensor) {
    let (n, s) = (2usize, 64usize);
    let x: Vec<f32> = (0..n * 3 * s * s)
        .map(|i| ((i * 37 % 101) as f32 / 25.0) - 2.0)
        .collect();
    let sim: Vec<f32> = (0..n * s * s)
        .map(|i| {
            let (r, c) = ((i / s) % s, i % s);
            if r > 16 && r < 48 && c > 8 + i / (s * s) * 4 && c < 40 {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    let g: Vec<f32> = (0..n * s * s)
        .map(|i| {
            let (r, c) = ((i / s) % s, i % s);
            if r > 20 && r < 52 && c > 12 && c < 44 {
                1.0
            } else {
                0.0
            }
        })
        .collect();
    (
        Tensor::from_vec(x, (n, 3, s, s), &Device::Cpu).unwrap(),
        Tensor::from_vec(sim, (n, 1, s, s), &Device::Cpu).unwrap(),
        Tensor::from_vec(g, (n, 1, s, s), &Device::Cpu).unwrap(),
    )
}

/// (init, eval forward, train forward, after one Adam step, that state saved and loaded back) hashes.
fn hashes(kind: ModelKind) -> [u64; 5] {
    let net = Network::new_on(kind, Width::new(0.125).unwrap(), 0, Device::Cpu).unwrap();
    let init = hash_vars(&net);
    let (x, sim, g) = inputs();
    let sim = kind.needs_sim_mask().then_some(&sim);
    let eval = hash_tensor(FNV_OFFSET, &net.forward_t(&x, sim, false).unwrap());
    let logits = net.forward_t(&x, sim, true).unwrap();
    let fwd = hash_tensor(FNV_OFFSET, &logits);
    let trainable: Vec<_> = net
        .sorted_vars()
        .unwrap()
        .into_iter()
        .filter(|(k, _)| !k.ends_with(".running_mean") && !k.ends_with(".running_var"))
        .collect();
    let mut opt = Adam::new(
        trainable,
        AdamParams {
            lr: 1e-3,
            ..AdamParams::default()
        },
    )
    .unwrap();
    let l = loss(LossKind::BceSoftIou, &logits, &g).unwrap();
    opt.backward_step(&l).unwrap();
    let stepped = hash_vars(&net);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("best.safetensors");
    let meta = kinseg_model::CheckpointMeta {
        format: kinseg_model::checkpoint::CHECKPOINT_FORMAT,
        model: kind,
        width: 0.125,
        input_height: 64,
        input_width: 64,
        epoch: 0,
        val_iou: 0.5,
        best_val_iou: 0.5,
        seed: 0,
        loss: LossKind::BceSoftIou,
        run: None,
    };
    kinseg_model::save_checkpoint(&net, &meta, &path).unwrap();
    let (back, _) = kinseg_model::load_checkpoint(&path, Some(kind)).unwrap();
    [init, eval, fwd, stepped, hash_vars(&back)]
}

/// Whether this CPU is of the AVX-512 kind (else the AVX2 kind) of the module's header.
fn avx512() -> bool {
    kinseg_model::ops::vector_unit() == Some("avx512f")
}

/// Checks `kind`'s hashes against those recorded on this kind of CPU: `on_avx512` with AVX-512, `on_avx2`
/// without.
fn check(kind: ModelKind, on_avx512: [u64; 5], on_avx2: [u64; 5]) {
    let expected = if avx512() { on_avx512 } else { on_avx2 };
    let got = hashes(kind);
    assert_eq!(
        got.map(|h| format!("{h:#018x}")),
        expected.map(|h| format!("{h:#018x}")),
        "{kind}: [init, eval forward, train forward, after one step, reloaded], against the values recorded on \
         a CPU {} AVX-512 (values hold per kind of CPU: see the module's header)",
        if avx512() { "with" } else { "without" }
    );
}

#[test]
fn ternausnet11_is_bit_identical() {
    check(
        ModelKind::TERNAUSNET11,
        [
            0x122762cf554fadfd,
            0x98217710d82dc3b0,
            0x98217710d82dc3b0,
            0xe09e833effa68742,
            0xe09e833effa68742,
        ],
        [
            0x122762cf554fadfd,
            0x98217710d82dc3b0,
            0x98217710d82dc3b0,
            0xecc676a99b350b64,
            0xecc676a99b350b64,
        ],
    );
}

#[test]
fn rasnet_is_bit_identical() {
    check(
        ModelKind::RASNET,
        [
            0xde170c8bd3d6f6d7,
            0x7e9e693b9dc74920,
            0x1034733bfe7cea18,
            0x3229caa12f64e9a3,
            0x3229caa12f64e9a3,
        ],
        [
            0xde170c8bd3d6f6d7,
            0x7e9e693b9dc74920,
            0x8fe54d4a32f3926c,
            0xc4890e376a266346,
            0xc4890e376a266346,
        ],
    );
}

#[test]
fn dual_paper_is_bit_identical() {
    check(
        ModelKind::DUAL_PAPER,
        [
            0xf7c865f110423e87,
            0xfef92deeeab96e56,
            0xdef89cd3658e8f51,
            0xe09d69e5557dcce7,
            0xe09d69e5557dcce7,
        ],
        [
            0xf7c865f110423e87,
            0x138564b4e9bebcd0,
            0x14f284d2fdce92b6,
            0x4e895dfc15e7a51c,
            0x4e895dfc15e7a51c,
        ],
    );
}

/// dual-vgg was added on 2026-12-23 on the AVX2 kind of CPU: its values were recorded there by the code that
/// produced `docs/results-synthetic.md` (7427af5, in a worktree of that commit). The decoder it shares with
/// TernausNet-11 since gives the same values and, after a training epoch, the same checkpoint bytes. On the AVX-512 kind only the seeded initialisation, which does not
/// depend on the CPU, is checked.
#[test]
fn dual_vgg_is_bit_identical() {
    let expected: [u64; 5] = [
        0xfa9d2fd53187d242,
        0x7772f2706580ffa6,
        0x6f6d49919d8ded00,
        0xadb9ed19ae2799c2,
        0xadb9ed19ae2799c2,
    ];
    let got = hashes(ModelKind::DUAL_VGG);
    let n = if avx512() { 1 } else { 5 };
    assert_eq!(
        got[..n]
            .iter()
            .map(|h| format!("{h:#018x}"))
            .collect::<Vec<_>>(),
        expected[..n]
            .iter()
            .map(|h| format!("{h:#018x}"))
            .collect::<Vec<_>>(),
        "dual-vgg: [init, eval forward, train forward, after one step, reloaded]"
    );
}

/// Eval-mode outputs of every network are the same bits whether frames go through one at a time, in
/// batches of 3 or all 8 together: each output element's sums run over the same terms in the same order
/// whatever the batch, so inference and validation may batch as they like.
#[test]
fn eval_outputs_do_not_depend_on_the_batch_size() {
    let (n, s) = (8usize, 64usize);
    let x: Vec<f32> = (0..n * 3 * s * s)
        .map(|i| ((i * 53 % 97) as f32 / 24.0) - 2.0)
        .collect();
    let x = Tensor::from_vec(x, (n, 3, s, s), &Device::Cpu).unwrap();
    let sim: Vec<f32> = (0..n * s * s)
        .map(|i| f32::from(u8::from((i * 7 / s + i / (s * s)) % 5 < 2)))
        .collect();
    let sim = Tensor::from_vec(sim, (n, 1, s, s), &Device::Cpu).unwrap();
    for kind in [
        ModelKind::TERNAUSNET11,
        ModelKind::RASNET,
        ModelKind::DUAL,
        ModelKind::DUAL_PAPER,
        ModelKind::DUAL_VGG,
    ] {
        let net = Network::new_on(kind, Width::new(0.125).unwrap(), 3, Device::Cpu).unwrap();
        let run = |lo: usize, len: usize| {
            let xs = x.narrow(0, lo, len).unwrap();
            let ss = sim.narrow(0, lo, len).unwrap();
            let sims = kind.needs_sim_mask().then_some(&ss);
            net.forward_t(&xs, sims, false)
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap()
        };
        let whole = run(0, n);
        for chunk in [1usize, 3] {
            let mut parts = Vec::new();
            let mut lo = 0;
            while lo < n {
                let len = chunk.min(n - lo);
                parts.extend(run(lo, len));
                lo += len;
            }
            let differ = whole
                .iter()
                .zip(&parts)
                .filter(|(a, b)| a.to_bits() != b.to_bits())
                .count();
            assert_eq!(
                differ, 0,
                "{kind}: batches of {chunk} against one batch of {n}"
            );
        }
    }
}
