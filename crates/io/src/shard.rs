//! Shards for clusters: `count` jobs together do a command's items (a sorted list of frames, time steps or
//! videos) once; item `k` belongs to shard `k mod count`.

use std::fmt;
use std::str::FromStr;

/// One job's share of the items: those `k` with `k mod count == index`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct Shard {
    /// This job's shard, 0-based (`< count`).
    pub index: usize,
    /// Number of shards (≥ 1).
    pub count: usize,
}

/// A shard that cannot be.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ShardError {
    /// Zero shards.
    #[error("--num-shards 0: expected at least 1")]
    NoShards,
    /// An index not below the count.
    #[error("shard index {index} is out of range for {count} shard(s) (indices are 0-based)")]
    OutOfRange {
        /// The index given.
        index: usize,
        /// The number of shards.
        count: usize,
    },
    /// Text that is not `index/count`.
    #[error("shard {text:?}: expected INDEX/COUNT, two non-negative integers such as 0/4")]
    Syntax {
        /// The text given.
        text: String,
    },
}

impl Default for Shard {
    /// The whole list: shard 0 of 1.
    fn default() -> Self {
        Self { index: 0, count: 1 }
    }
}

impl Shard {
    /// Shard `index` of `count`, checked: `count ≥ 1`, `index < count`.
    pub fn new(index: usize, count: usize) -> Result<Self, ShardError> {
        if count == 0 {
            return Err(ShardError::NoShards);
        }
        if index >= count {
            return Err(ShardError::OutOfRange { index, count });
        }
        Ok(Self { index, count })
    }

    /// Whether item `k` of the sorted list is this shard's (a `count` of 0 counts as 1).
    pub fn contains(&self, k: usize) -> bool {
        k % self.count.max(1) == self.index
    }

    /// The indices of `0..n` this shard owns, in order.
    pub fn items(&self, n: usize) -> impl Iterator<Item = usize> + '_ {
        (0..n).filter(|&k| self.contains(k))
    }
}

impl FromStr for Shard {
    type Err = ShardError;

    /// `INDEX/COUNT`, e.g. `2/8` (spaces around either number allowed), checked as [`Shard::new`] does.
    fn from_str(text: &str) -> Result<Self, ShardError> {
        let syntax = || ShardError::Syntax {
            text: text.to_string(),
        };
        let (i, n) = text.split_once('/').ok_or_else(syntax)?;
        let index = i.trim().parse().map_err(|_| syntax())?;
        let count = n.trim().parse().map_err(|_| syntax())?;
        Self::new(index, count)
    }
}

impl fmt::Display for Shard {
    /// `INDEX/COUNT`, the form [`Shard::from_str`] reads.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)] // tests may panic
mod tests {
    use super::*;

    #[test]
    fn items_are_those_congruent_to_the_index() {
        let s = Shard::new(1, 3).unwrap();
        assert_eq!(s.items(8).collect::<Vec<_>>(), [1, 4, 7]);
        assert!(s.contains(10) && !s.contains(9));
        assert_eq!(Shard::default().items(3).collect::<Vec<_>>(), [0, 1, 2]);
        // Every item in exactly one shard of four.
        for k in 0..20 {
            let owners = (0..4)
                .filter(|&i| Shard::new(i, 4).unwrap().contains(k))
                .count();
            assert_eq!(owners, 1, "{k}");
        }
    }

    #[test]
    fn parses_and_prints_index_over_count() {
        assert_eq!(
            "2/8".parse::<Shard>().unwrap(),
            Shard { index: 2, count: 8 }
        );
        assert_eq!(" 0 / 1 ".parse::<Shard>().unwrap(), Shard::default());
        assert_eq!(Shard { index: 3, count: 5 }.to_string(), "3/5");
        assert_eq!(
            "3/3".parse::<Shard>().unwrap_err().to_string(),
            "shard index 3 is out of range for 3 shard(s) (indices are 0-based)"
        );
        assert_eq!(
            "0/0".parse::<Shard>().unwrap_err().to_string(),
            "--num-shards 0: expected at least 1"
        );
        for bad in ["", "1", "1/", "/2", "a/2", "1/2/3", "-1/2"] {
            assert_eq!(
                bad.parse::<Shard>().unwrap_err(),
                ShardError::Syntax { text: bad.into() },
                "{bad:?}"
            );
        }
    }
}
