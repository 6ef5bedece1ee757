//! The recording's container: which reader a path goes to (a ROS1 bag, or the storage files of a ROS 2 bag) and
//! its topic list and message stream, the same for every kind.

use std::collections::BTreeMap;
use std::io::Read;
use std::path::{Path, PathBuf};

use crate::error::{KinematicsError, Result};
use crate::readers::ros2::{self, MessageVisitor, RawTopic, Storage};

use super::ros1::{ros1_topics, ros1_visit};

/// A recording's container.
pub(super) enum Container {
    Ros1(PathBuf),
    Ros2(PathBuf, Vec<Storage>),
}

/// What a file's first bytes say it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Magic {
    Ros1,
    Mcap,
    Sqlite,
    Other,
}

pub(super) fn magic(path: &Path) -> std::io::Result<Magic> {
    let mut head = [0u8; 16];
    let n = std::fs::File::open(path).and_then(|mut f| f.read(&mut head))?;
    let head = head.get(..n).unwrap_or_default();
    Ok(if head.starts_with(b"\x89MCAP") {
        Magic::Mcap
    } else if head.starts_with(b"SQLite format 3\0") {
        Magic::Sqlite
    } else if head.starts_with(b"#ROSBAG V2.0") {
        Magic::Ros1
    } else {
        Magic::Other
    })
}

impl Container {
    pub(super) fn open(path: &Path) -> Result<Self> {
        if path.is_dir() {
            return Ok(Self::Ros2(path.to_path_buf(), ros2::folder_storage(path)?));
        }
        let ext = ros2::ext_of(path);
        let storage = match ext.as_deref() {
            Some("bag") => None,
            Some("mcap") => Some(Storage::Mcap(path.to_path_buf())),
            Some("db3") => Some(Storage::Sqlite(path.to_path_buf())),
            Some("yaml") if path.file_name().is_some_and(|n| n == "metadata.yaml") => {
                let dir = path
                    .parent()
                    .filter(|p| !p.as_os_str().is_empty())
                    .unwrap_or(Path::new("."));
                return Ok(Self::Ros2(dir.to_path_buf(), ros2::folder_storage(dir)?));
            }
            _ => match magic(path).map_err(|e| KinematicsError::io(path, e))? {
                Magic::Mcap => Some(Storage::Mcap(path.to_path_buf())),
                Magic::Sqlite => Some(Storage::Sqlite(path.to_path_buf())),
                Magic::Ros1 | Magic::Other => None,
            },
        };
        Ok(match storage {
            Some(s) => Self::Ros2(path.to_path_buf(), vec![s]),
            None => Self::Ros1(path.to_path_buf()),
        })
    }

    pub(super) fn file(&self) -> String {
        match self {
            Self::Ros1(p) | Self::Ros2(p, _) => p.display().to_string(),
        }
    }

    pub(super) fn topics(&self) -> Result<Vec<RawTopic>> {
        match self {
            Self::Ros1(p) => ros1_topics(p),
            Self::Ros2(_, storage) => {
                let mut by_topic: BTreeMap<String, RawTopic> = BTreeMap::new();
                for s in storage {
                    for t in ros2::storage_topics(s)? {
                        let e = by_topic.entry(t.topic.clone()).or_insert(RawTopic {
                            count: 0,
                            ..t.clone()
                        });
                        if e.msg_type != t.msg_type {
                            return Err(KinematicsError::parse(
                                s.path().display().to_string(),
                                format!(
                                    "topic {} holds {} messages here but {} in an earlier file of the bag",
                                    t.topic, t.msg_type, e.msg_type
                                ),
                            ));
                        }
                        e.count += t.count;
                    }
                }
                Ok(by_topic.into_values().collect())
            }
        }
    }

    /// Calls `visit(topic, encoding, data, record_ns)` for every message of the `wanted` topics (topic → type),
    /// in message order.
    pub(super) fn visit(
        &self,
        wanted: &BTreeMap<String, String>,
        visit: &mut MessageVisitor<'_>,
    ) -> Result<()> {
        match self {
            Self::Ros1(p) => ros1_visit(p, wanted, visit),
            Self::Ros2(_, storage) => {
                for s in storage {
                    ros2::storage_visit(s, wanted, visit)?;
                }
                Ok(())
            }
        }
    }
}
