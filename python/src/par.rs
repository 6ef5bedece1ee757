//! Running per-image work in parallel, off the GIL: rayon over the images of one output buffer, each worker
//! with its own state (rasteriser, scratch buffers) reused across its images, as the CLI does.

use rayon::prelude::*;

use crate::errors::runtime_error;

/// How many threads a call uses: `None` is rayon's global pool (one thread per core, or `RAYON_NUM_THREADS`);
/// `Some(1)` runs in the calling thread; `Some(k)` a pool of `k` threads for this call.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Threads(pub Option<usize>);

impl Threads {
    /// Checks a `num_threads=` argument.
    pub fn new(num_threads: Option<usize>) -> pyo3::PyResult<Self> {
        match num_threads {
            Some(0) => Err(crate::errors::value_error(
                "num_threads: expected a positive number of threads (or None for one per core)",
            )),
            other => Ok(Self(other)),
        }
    }
}

/// The error of a parallel run: the library's, or a worker pool that could not start.
#[derive(Debug)]
pub enum RunError<E> {
    /// The work failed.
    Work(E),
    /// The thread pool could not be built.
    Pool(String),
}

impl<E: std::error::Error + 'static> RunError<E> {
    /// As a Python exception.
    pub fn into_py(self) -> pyo3::PyErr {
        match self {
            Self::Work(e) => crate::errors::to_py_err(&e),
            Self::Pool(message) => runtime_error(message),
        }
    }
}

/// Calls `work(i, state, chunk)` for every `chunk_len`-sized chunk `i` of `out`, in parallel with `threads`;
/// `init` makes one state per worker. The first error stops the run.
pub fn for_each_chunk<T, S, E, I, F>(
    out: &mut [T],
    chunk_len: usize,
    threads: Threads,
    init: I,
    work: F,
) -> Result<(), RunError<E>>
where
    T: Send,
    E: Send,
    I: Fn() -> S + Sync + Send,
    F: Fn(usize, &mut S, &mut [T]) -> Result<(), E> + Sync + Send,
{
    if chunk_len == 0 || out.is_empty() {
        return Ok(());
    }
    let parallel = |out: &mut [T]| {
        out.par_chunks_mut(chunk_len)
            .enumerate()
            .try_for_each_init(&init, |state, (i, chunk)| work(i, state, chunk))
            .map_err(RunError::Work)
    };
    match threads.0 {
        None => parallel(out),
        Some(1) => {
            let mut state = init();
            for (i, chunk) in out.chunks_mut(chunk_len).enumerate() {
                work(i, &mut state, chunk).map_err(RunError::Work)?;
            }
            Ok(())
        }
        Some(k) => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(k)
                .build()
                .map_err(|e| RunError::Pool(format!("cannot start {k} worker threads: {e}")))?;
            pool.install(|| parallel(out))
        }
    }
}
