//! Sharding for clusters: `--shard-index I --num-shards N` splits a command's items (the sorted list of frames,
//! time steps or videos) so that N jobs together do the work once. Item `k` belongs to shard `k mod N`.
//!
//! Without the options, the shard comes from the scheduler's environment: Slurm job arrays
//! (`SLURM_ARRAY_TASK_ID` − `SLURM_ARRAY_TASK_MIN` of `SLURM_ARRAY_TASK_COUNT`) or Kubernetes indexed jobs
//! (`JOB_COMPLETION_INDEX`, with `--num-shards`). Outside both: one shard, everything.

use anyhow::Context;
use clap::Args;

/// The sharding options every batch command takes.
#[derive(Debug, Clone, Args)]
pub struct ShardArgs {
    /// This job's shard, 0-based (default: from SLURM_ARRAY_TASK_ID or JOB_COMPLETION_INDEX).
    #[arg(long)]
    pub shard_index: Option<usize>,
    /// Number of shards (default: SLURM_ARRAY_TASK_COUNT, else 1).
    #[arg(long)]
    pub num_shards: Option<usize>,
}

pub use kinseg_io::Shard;

fn env_usize(name: &str, get: &dyn Fn(&str) -> Option<String>) -> anyhow::Result<Option<usize>> {
    match get(name) {
        None => Ok(None),
        Some(v) => v.trim().parse().map(Some).with_context(|| {
            format!("environment variable {name}={v:?} is not a non-negative integer")
        }),
    }
}

impl ShardArgs {
    /// The shard from the options, else the environment.
    pub fn resolve(&self) -> anyhow::Result<Shard> {
        self.resolve_with(&|name| std::env::var(name).ok())
    }

    /// [`ShardArgs::resolve`] with an explicit environment (for tests).
    pub fn resolve_with(&self, get: &dyn Fn(&str) -> Option<String>) -> anyhow::Result<Shard> {
        let slurm_id = env_usize("SLURM_ARRAY_TASK_ID", get)?;
        let slurm_min = env_usize("SLURM_ARRAY_TASK_MIN", get)?.unwrap_or(0);
        let slurm_count = env_usize("SLURM_ARRAY_TASK_COUNT", get)?;
        let k8s_index = env_usize("JOB_COMPLETION_INDEX", get)?;
        let count = match (self.num_shards, slurm_count) {
            (Some(n), _) => n,
            (None, Some(n)) if slurm_id.is_some() => n,
            _ => 1,
        };
        let index = match (self.shard_index, slurm_id, k8s_index) {
            (Some(i), _, _) => i,
            (None, Some(id), _) if self.num_shards.is_none() || slurm_count.is_some() => {
                id.checked_sub(slurm_min).with_context(|| {
                    format!("SLURM_ARRAY_TASK_ID={id} is below SLURM_ARRAY_TASK_MIN={slurm_min}")
                })?
            }
            (None, _, Some(i)) => i,
            _ => 0,
        };
        Ok(Shard::new(index, count)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn env<'a>(pairs: &'a [(&'a str, &'a str)]) -> impl Fn(&str) -> Option<String> + 'a {
        move |name| {
            pairs
                .iter()
                .find(|(k, _)| *k == name)
                .map(|(_, v)| v.to_string())
        }
    }

    #[test]
    fn options_environment_and_errors() {
        let none = ShardArgs {
            shard_index: None,
            num_shards: None,
        };
        assert_eq!(
            none.resolve_with(&env(&[])).unwrap(),
            Shard { index: 0, count: 1 }
        );
        let slurm = [
            ("SLURM_ARRAY_TASK_ID", "5"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_COUNT", "8"),
        ];
        assert_eq!(
            none.resolve_with(&env(&slurm)).unwrap(),
            Shard { index: 4, count: 8 }
        );
        let k8s = ShardArgs {
            shard_index: None,
            num_shards: Some(3),
        };
        assert_eq!(
            k8s.resolve_with(&env(&[("JOB_COMPLETION_INDEX", "2")]))
                .unwrap(),
            Shard { index: 2, count: 3 }
        );
        let explicit = ShardArgs {
            shard_index: Some(1),
            num_shards: Some(2),
        };
        assert_eq!(
            explicit.resolve_with(&env(&slurm)).unwrap(),
            Shard { index: 1, count: 2 }
        );
        let bad = ShardArgs {
            shard_index: Some(2),
            num_shards: Some(2),
        };
        assert!(bad
            .resolve_with(&env(&[]))
            .unwrap_err()
            .to_string()
            .contains("out of range"));
        let zero = ShardArgs {
            shard_index: None,
            num_shards: Some(0),
        };
        assert!(zero.resolve_with(&env(&[])).is_err());
        assert!(none
            .resolve_with(&env(&[("SLURM_ARRAY_TASK_ID", "x")]))
            .is_err());
        let s = Shard { index: 1, count: 3 };
        assert_eq!(s.items(8).collect::<Vec<_>>(), [1, 4, 7]);
    }
}
