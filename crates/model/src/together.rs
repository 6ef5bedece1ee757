//! Several networks trained at once on the CPU, each on its own share of the cores.
//!
//! At the CPU preset a training step keeps two cores busy only part of the time: the kernels' parallel
//! sections are short, and the work between them (the autograd bookkeeping, the training recipe's
//! corruptions, validation) runs on one thread. Trained side by side, each on a rayon pool of its own,
//! networks fill each other's idle time. Measured on the 2-core development VM (2026-12-22, the README
//! command's data, `kinseg compare --synth --epochs 2`, run back to back): the three networks trained in
//! 47.4 s at once (one thread each) against 50.0 s one after the other on both cores (1.05×); all three in
//! the global rayon pool at once took 53.8 s. The full twelve epochs: 283 s at once, 297 s one after the
//! other (runs half an hour apart). On 2 cores the gain is small; with more cores than one small network
//! can use it should be larger (not measured here).
//!
//! The results are bit for bit those of training one after the other: kinseg's kernels give the same bits at
//! any thread count (`ops_tests`), and every job draws its randomness from its own seeded streams.

use std::path::PathBuf;
use std::sync::mpsc;
use std::time::Instant;

use crate::error::{ModelError, Result};
use crate::train::{
    estimate_training_bytes, memory_for_training_bytes, train_with, EncoderInit, Sample,
    TrainConfig, TrainEvent, TrainSummary,
};

/// One network's training: what [`train_with`] takes.
#[derive(Debug, Clone)]
pub struct TrainJob<'a> {
    /// Settings.
    pub cfg: TrainConfig,
    /// Training samples.
    pub train: &'a [Sample],
    /// Validation samples.
    pub val: &'a [Sample],
    /// Checkpoint folder.
    pub out_dir: PathBuf,
    /// Continue from `out_dir/last.safetensors`.
    pub resume: bool,
    /// Encoder weights of a fresh run.
    pub init: Option<EncoderInit>,
}

/// How one job of [`train_together`] ended.
#[derive(Debug)]
pub struct JobOutcome {
    /// The training's summary, or why it failed.
    pub result: Result<TrainSummary>,
    /// Wall-clock seconds from the job's start to its end.
    pub seconds: f64,
}

/// Whether the trainings `cfgs` may run at once: more than one, on the CPU, and the estimated memory of their
/// training steps together ([`estimate_training_bytes`]) fits in what training may use
/// ([`memory_for_training_bytes`]; assumed to fit where nothing says).
pub fn can_train_together(cfgs: &[&TrainConfig]) -> Result<bool> {
    if cfgs.len() < 2 || !matches!(crate::net::default_device(), candle_core::Device::Cpu) {
        return Ok(false);
    }
    let Some(available) = memory_for_training_bytes()? else {
        return Ok(true);
    };
    let mut needed = 0.0;
    for cfg in cfgs {
        needed += estimate_training_bytes(cfg)?;
    }
    Ok(needed <= available)
}

/// The threads of each of `jobs` trainings at once, out of `threads`: every core used, shares differing by at
/// most one, at least one each (more jobs than threads: one each, the system shares the cores).
pub fn thread_shares(threads: usize, jobs: usize) -> Vec<usize> {
    let jobs = jobs.max(1);
    (0..jobs)
        .map(|i| (threads / jobs + usize::from(i < threads % jobs)).max(1))
        .collect()
}

/// Trains `jobs` at the same time, each in a thread of its own on a rayon pool of its share of `threads`
/// ([`thread_shares`]);
/// `progress` receives every job's events (with the job's index) on the calling thread, in the order they
/// happen. Returns each job's outcome, in job order, once all have ended: a job that fails does not stop
/// the others (their checkpoints stay for a resumed run).
pub fn train_together(
    jobs: &[TrainJob<'_>],
    threads: usize,
    progress: &mut dyn FnMut(usize, TrainEvent),
) -> Vec<JobOutcome> {
    let shares = thread_shares(threads, jobs.len());
    let (tx, rx) = mpsc::channel::<(usize, TrainEvent)>();
    std::thread::scope(|scope| {
        let handles: Vec<_> = jobs
            .iter()
            .enumerate()
            .zip(&shares)
            .map(|((i, job), &threads)| {
                let tx = tx.clone();
                scope.spawn(move || {
                    let started = Instant::now();
                    let result = rayon::ThreadPoolBuilder::new()
                        .num_threads(threads)
                        .build()
                        .map_err(|e| ModelError::Threads {
                            threads,
                            model: job.cfg.model.to_string(),
                            reason: e.to_string(),
                        })
                        .and_then(|pool| {
                            pool.install(|| {
                                train_with(
                                    &job.cfg,
                                    job.train,
                                    job.val,
                                    &job.out_dir,
                                    job.resume,
                                    job.init.as_ref(),
                                    // The receiver lives until every job has ended: a send cannot fail.
                                    &mut |e| {
                                        let _ = tx.send((i, e));
                                    },
                                )
                            })
                        });
                    JobOutcome {
                        result,
                        seconds: started.elapsed().as_secs_f64(),
                    }
                })
            })
            .collect();
        drop(tx);
        for (i, event) in rx {
            progress(i, event);
        }
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .unwrap_or_else(|panic| std::panic::resume_unwind(panic))
            })
            .collect()
    })
}
