//! ROS recordings of dVRK joint states and camera images — ROS1 bags, ROS 2 bags (MCAP or sqlite3) — behind one
//! reader: several arms resampled onto one time grid ([`read_recording`]), one arm's raw messages
//! ([`read_arm_messages`], [`read_arm_series`]), camera images ([`read_image_messages`]) and the topic list
//! ([`bag_topics`]).
//!
//! # Containers
//! | path | read as |
//! |---|---|
//! | `*.bag` (or any file starting with `#ROSBAG V2.0`) | ROS1 bag (the `rosbag` crate), chunks bz2/lz4/none |
//! | a folder with `metadata.yaml` | ROS 2 bag: `storage_identifier` `mcap` or `sqlite3`, the files of `relative_file_paths` in order |
//! | a folder without `metadata.yaml` | its `.mcap` / `.db3` files, in name order |
//! | `*.mcap` (or starting with the MCAP magic) | one MCAP file (the `mcap` crate), messages `cdr` or `ros1` |
//! | `*.db3` (or an SQLite database) | one ROS 2 sqlite3 file (`rusqlite`), messages `cdr` |
//!
//! Only the wanted topics are decoded: a ROS1 bag's index and an MCAP file's summary tell which chunks hold
//! them, and the others are not decompressed; without an index the file is streamed one chunk at a time (see
//! [`crate::readers::ros2`]). Message types are reported in the ROS1 spelling (`sensor_msgs/JointState`; ROS 2's
//! `sensor_msgs/msg/JointState` is normalised to it). Messages are decoded by hand ([`crate::readers::rosmsg`]):
//! ROS1 serialisation or CDR (little- or big-endian).
//!
//! # Topics
//! For each arm `A` (`PSM1`, `PSM2`, `PSM3`, `ECM`: any name starting with `PSM` or `ECM`) the reader takes the first
//! of these conventions present in the bag:
//!
//! | dVRK | joints | jaw (PSMs only) |
//! |---|---|---|
//! | 2.x (ROS1 and ROS 2) | `/A/measured_js` | `/A/jaw/measured_js` |
//! | 1.5–1.7 | `/dvrk/A/state_joint_current` | `/dvrk/A/state_jaw_current` |
//! | 1.4 | `/dvrk/A/position_joint_current` or `/dvrk/A/joint_position_current` (PSM: 7 values, the jaw last) | — |
//!
//! dVRK 2.x publishes the same topic names on ROS 2 as on ROS1 (`/PSM1/measured_js`, `/PSM1/jaw/measured_js`,
//! `/ECM/measured_js`; a leading namespace is not stripped). Every joint topic must hold `sensor_msgs/JointState`.
//! Other topics (images, poses, the MTMs) are skipped. Camera topics are any topic of type `sensor_msgs/Image` or
//! `sensor_msgs/CompressedImage` (e.g. `/camera/left/image_raw`, `/camera/left/image_raw/compressed`).
//!
//! # Joint order
//! When `name[]` is filled, joints are keyed by name (2.x `outer_yaw`, `outer_pitch`, `outer_insertion`,
//! `outer_roll`, `outer_wrist_pitch`, `outer_wrist_yaw`, `jaw`; ECM `yaw`, `pitch`, `insertion`, `roll` or the older
//! `outer_yaw`, `outer_pitch`, `insertion`, `outer_roll`; case-insensitive, see [`ArmKind::joint_names`]); names
//! the reader does not know are ignored, but a message that names some joints and lacks others is an error. When
//! `name[]` is empty, or none of its names is known, values are taken in dVRK order by position. A PSM's joint
//! message holds 6 values (2.x, 1.5–1.7) or 7 with the jaw (1.4); a dedicated jaw topic, when present, wins over a
//! 7th value. A jaw message holds one value, or a value named `jaw`.
//!
//! # Time
//! A message's time is its header stamp, or its record time when the stamp is zero or
//! [`BagOptions::use_record_time`] is set. The record time is when the recorder received it: a ROS1 bag's message
//! time, an MCAP message's `log_time`, a `.db3` row's `timestamp`. All times are absolute (ns since the epoch;
//! [`JointTrajectory::time_s`] holds epoch seconds). **Message order** is the container's order: file order for
//! ROS1 and MCAP, record time (then row id) for `.db3`; a message whose stamp is earlier than its predecessor's
//! stays where it is in [`read_arm_messages`] and [`read_arm_series`] ([`TopicSeries::out_of_order`] counts them)
//! and is sorted into place for interpolation.
//!
//! # Alignment and resampling
//! [`read_recording`] resamples all topics of all arms read onto one grid: it starts at `t0`, the latest first
//! message time of all those topics, and never passes the earliest last message time, so no topic is
//! extrapolated. With [`BagOptions::period_s`] the grid is `t0 + k · round(period_s · 10⁹) ns` (the paper used
//! 150 ms, [`PAPER_PERIOD_S`]); without it the grid is the message times of the first arm's joint topic inside that
//! window (the first of [`BagOptions::arms`], or the first arm in sorted order). Every value — joints and jaw
//! alike — is **linearly interpolated** between the two messages around a grid time ([`TopicSeries::sample_at`];
//! a message exactly at the grid time is taken as is). Linear interpolation keeps every value between its two
//! neighbours (so inside joint limits when they are), needs no tuning and is what `numpy.interp` does, which the
//! tests compare against. Between messages a few milliseconds apart (the dVRK publishes joint states at tens to
//! hundreds of Hz) its error is small next to the arm-placement errors of SPEC §2; a recording with long gaps is
//! interpolated across them without warning ([`TopicSeries::max_gap_ns`] tells how long they are).
//!
//! # Errors
//! Every error names the file; errors about a message name its topic and 1-based message index. A file that is not
//! a bag of the kind its name says, a truncated or unindexed bag, an unknown arm or one without a joint topic (the
//! message lists the topics found), a topic of another message type, a message that does not decode or has the
//! wrong number of joints, a NaN or infinite joint value (with `position[i]`; flagged here because interpolation
//! would spread it to its neighbours), topics that do not overlap in time, an image whose `step × height` exceeds
//! its data. Nothing panics on any input. ROS1: a damaged index is bypassed by finding the connections in the
//! chunks; `rosbag` reserves a compressed chunk's declared size (up to 4 GiB) before decompressing it, so every
//! chunk's declared size is checked first ([`MAX_CHUNK_BYTES`]): a corrupt header is an error, not a 4 GiB
//! allocation.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::Read;
use std::path::{Path, PathBuf};

use rosbag::{ChunkRecord, IndexRecord, MessageRecord, RosBag};

use crate::error::{KinematicsError, Result};
use crate::readers::csv::ns_to_seconds;
use crate::readers::ros2::{self, MessageVisitor, RawTopic, Storage};
use crate::readers::rosmsg::{self, Encoding};
use crate::readers::series::Role;
use crate::source::{ArmKind, JointTrajectory, Recording};

pub use crate::readers::rosmsg::{decode_joint_state, ImagePayload, JointStateMsg};
pub use crate::readers::series::{ArmSeries, TopicSeries};

/// The frame period of the paper's dataset (frames every 150 ms), in seconds.
pub const PAPER_PERIOD_S: f64 = 0.15;

/// The largest time grid [`read_recording`] builds (a guard against a tiny period over a long recording).
pub const MAX_GRID_STEPS: usize = 10_000_000;

/// The largest declared (uncompressed) ROS1 chunk size read: ROS writes chunks of about 768 KiB (its default
/// chunk threshold) plus one message, so anything near this is a corrupt header.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// The type the joint topics must carry (ROS1 spelling; ROS 2's `sensor_msgs/msg/JointState` is normalised).
pub const JOINT_STATE_TYPE: &str = "sensor_msgs/JointState";

/// The type of raw camera topics.
pub const IMAGE_TYPE: &str = "sensor_msgs/Image";

/// The type of compressed camera topics.
pub const COMPRESSED_IMAGE_TYPE: &str = "sensor_msgs/CompressedImage";

/// What [`read_recording`] reads and how it aligns the arms.
#[derive(Debug, Clone, PartialEq)]
pub struct BagOptions {
    /// Arms to read (`PSM1`, `PSM2`, `ECM`, …; case-insensitive). Empty: every PSM and ECM with a joint topic.
    pub arms: Vec<String>,
    /// Period of the common time grid in seconds; `None`: the message times of the first arm's joint topic.
    pub period_s: Option<f64>,
    /// Use every message's record time instead of its header stamp (for recordings with unreliable stamps).
    pub use_record_time: bool,
}

impl Default for BagOptions {
    /// Every arm found, on the first arm's own message times, by header stamps.
    fn default() -> Self {
        Self {
            arms: Vec::new(),
            period_s: None,
            use_record_time: false,
        }
    }
}

/// One topic of a recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopicInfo {
    /// The topic's name.
    pub topic: String,
    /// Its message type in the ROS1 spelling (`sensor_msgs/JointState`, also for ROS 2 bags).
    pub msg_type: String,
    /// How many messages it has.
    pub message_count: u64,
}

/// One camera message, as [`read_image_messages`] hands it over.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ImageMessage {
    /// The topic.
    pub topic: String,
    /// 0-based index of the message in its topic, in message order.
    pub index: usize,
    /// The header stamp, or the record time when the stamp is zero or record times were asked for (ns).
    pub stamp_ns: u64,
    /// The record time (ns since the epoch).
    pub record_ns: u64,
    /// The image.
    pub payload: ImagePayload,
}

/// A recording's container.
enum Container {
    Ros1(PathBuf),
    Ros2(PathBuf, Vec<Storage>),
}

/// What a file's first bytes say it is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Magic {
    Ros1,
    Mcap,
    Sqlite,
    Other,
}

fn magic(path: &Path) -> std::io::Result<Magic> {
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

/// Whether `path` names a recording that [`read_recording`] reads rather than one arm's file: a ROS 2 bag folder
/// (holding `metadata.yaml`) or its `metadata.yaml`, a `.bag`, `.mcap` or `.db3` file, or a file of another name
/// whose first bytes are those of a ROS1 bag, an MCAP file or an SQLite database (what the reader itself goes by).
pub fn is_recording(path: &Path) -> bool {
    if path.is_dir() {
        return path.join("metadata.yaml").is_file();
    }
    if path.file_name().is_some_and(|n| n == "metadata.yaml") {
        return true;
    }
    matches!(ros2::ext_of(path).as_deref(), Some("bag" | "mcap" | "db3"))
        || magic(path).is_ok_and(|m| m != Magic::Other)
}

impl Container {
    fn open(path: &Path) -> Result<Self> {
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

    fn file(&self) -> String {
        match self {
            Self::Ros1(p) | Self::Ros2(p, _) => p.display().to_string(),
        }
    }

    fn topics(&self) -> Result<Vec<RawTopic>> {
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
    fn visit(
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

/// Every topic of the recording (ROS1 bag, ROS 2 folder, `.mcap` or `.db3`) with its type and message count,
/// sorted by name.
pub fn bag_topics(path: &Path) -> Result<Vec<TopicInfo>> {
    let container = Container::open(path)?;
    Ok(container
        .topics()?
        .into_iter()
        .map(|t| TopicInfo {
            topic: t.topic,
            msg_type: t.msg_type,
            message_count: t.count,
        })
        .collect())
}

/// [`read_recording`] under the name it had when only ROS1 bags were read: reads any container.
pub fn read_bag(path: &Path, options: &BagOptions) -> Result<Recording> {
    read_recording(path, options)
}

/// Reads the joint states of `options.arms` (every arm found when empty) from a ROS1 bag, a ROS 2 bag folder, a
/// `.mcap` or a `.db3` file and aligns them on one time grid (see the module docs). The recording's arms are named
/// as in the topics (`PSM1`, `ECM`); a PSM with a jaw topic has 7 values per step (the jaw last).
pub fn read_recording(path: &Path, options: &BagOptions) -> Result<Recording> {
    let container = Container::open(path)?;
    let file = container.file();
    let series = read_series(&container, options, true)?;
    let grid = time_grid(&series, options.period_s, &file)?;
    if grid.is_empty() {
        return Err(KinematicsError::parse(
            &file,
            "no message of the first arm's joint topic lies in the time all topics share; pass a period to resample",
        ));
    }
    let time_s: Vec<f64> = grid.iter().map(|&t| ns_to_seconds(t)).collect();
    let mut recording = Recording::new();
    for arm in &series {
        let num = arm.width();
        let mut positions = Vec::with_capacity(grid.len() * num);
        for &t in &grid {
            arm.sample_at(t, &mut positions)?;
        }
        let source = format!("{file} ({})", arm.arm);
        let trajectory =
            JointTrajectory::new(arm.kind, source, num, positions, Some(time_s.clone()))?;
        recording.insert(arm.arm.clone(), trajectory)?;
    }
    Ok(recording)
}

/// Every arm's joint (and jaw) messages of `options.arms` (all arms found when empty), as recorded: values in
/// dVRK order, in message order, with each message's time (`options.period_s` is not used). In the order of
/// `options.arms`, or sorted by arm name.
pub fn read_arm_series(path: &Path, options: &BagOptions) -> Result<Vec<ArmSeries>> {
    let container = Container::open(path)?;
    read_series(&container, options, true)
}

/// One arm's joint messages in message order (not resampled, not sorted): `time_s` is each message's time (its
/// header stamp, or the record time when that is zero or `use_record_time`), the values those of the joint topic
/// (PSM: 6, or 7 with the jaw in dVRK 1.4 bags; the jaw topic of 2.x is not read). `arm` (`PSM2`) is needed only
/// when the recording holds several arms of `kind`; the error then lists them. Returns the arm's name and its
/// trajectory.
pub fn read_arm_messages(
    path: &Path,
    kind: ArmKind,
    arm: Option<&str>,
    use_record_time: bool,
) -> Result<(String, JointTrajectory)> {
    let container = Container::open(path)?;
    let file = container.file();
    let arms = match arm {
        Some(a) => {
            if ArmKind::of_arm_name(a) != Some(kind) {
                return Err(KinematicsError::invalid(
                    &file,
                    format!(
                        "arm {a:?} is not a{} {kind}",
                        if kind == ArmKind::Ecm { "n" } else { "" }
                    ),
                ));
            }
            vec![a.to_string()]
        }
        None => {
            let topics = container.topics()?;
            let names: BTreeSet<String> = topics.iter().map(|t| t.topic.clone()).collect();
            let plans = plan_arms(&names, &BagOptions::default(), &file)?;
            let of_kind: Vec<&str> = plans
                .iter()
                .filter(|p| p.kind == kind)
                .map(|p| p.arm.as_str())
                .collect();
            match of_kind.as_slice() {
                [one] => vec![one.to_string()],
                [] => {
                    return Err(KinematicsError::invalid(
                        &file,
                        format!(
                            "no {kind} joint topic; arms found: {}",
                            plans
                                .iter()
                                .map(|p| p.arm.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    ))
                }
                several => {
                    return Err(KinematicsError::invalid(
                        &file,
                        format!(
                        "the recording holds several {kind}s ({}): choose one (e.g. --bag-arm {})",
                        several.join(", "),
                        several.first().copied().unwrap_or_default()
                    ),
                    ))
                }
            }
        }
    };
    let options = BagOptions {
        arms,
        period_s: None,
        use_record_time,
    };
    let series = read_series(&container, &options, false)?;
    let Some(arm) = series.into_iter().next() else {
        return Err(KinematicsError::invalid(&file, "no arm read"));
    };
    let joints = &arm.joints;
    let time_s: Vec<f64> = joints
        .times_ns()
        .iter()
        .map(|&t| ns_to_seconds(t))
        .collect();
    let source = format!("{file} ({}, {})", arm.arm, joints.topic());
    let trajectory = JointTrajectory::new(
        arm.kind,
        source,
        joints.width(),
        joints.all_values().to_vec(),
        Some(time_s),
    )?;
    Ok((arm.arm, trajectory))
}

/// Streams the messages of one camera topic (`sensor_msgs/Image` or `sensor_msgs/CompressedImage`) in message
/// order to `visit`, and returns the topic read. `topic: None` takes the recording's only camera topic (an error
/// lists them when there are several, or says there is none). `stamp_ns` is the header stamp, or the record time
/// when the stamp is zero or `use_record_time`. Pixels are not decoded; a raw image whose `step × height` exceeds
/// its data (or whose step is shorter than a row of its encoding) is an error naming the file, topic and 1-based
/// message index. An error returned by `visit` stops the reading and is returned.
pub fn read_image_messages(
    path: &Path,
    topic: Option<&str>,
    use_record_time: bool,
    visit: &mut dyn FnMut(ImageMessage) -> Result<()>,
) -> Result<String> {
    let container = Container::open(path)?;
    let file = container.file();
    let topics = container.topics()?;
    let is_image = |t: &RawTopic| t.msg_type == IMAGE_TYPE || t.msg_type == COMPRESSED_IMAGE_TYPE;
    let images: Vec<&RawTopic> = topics.iter().filter(|t| is_image(t)).collect();
    let list = |v: &[&RawTopic]| {
        if v.is_empty() {
            "none".to_string()
        } else {
            v.iter()
                .map(|t| format!("{} ({})", t.topic, t.msg_type))
                .collect::<Vec<_>>()
                .join(", ")
        }
    };
    let chosen: &RawTopic = match topic {
        Some(name) => {
            let Some(t) = topics.iter().find(|t| t.topic == name) else {
                return Err(KinematicsError::invalid(
                    &file,
                    format!("no topic {name}; camera topics: {}", list(&images)),
                ));
            };
            if !is_image(t) {
                return Err(KinematicsError::parse(
                    &file,
                    format!(
                        "topic {name} holds {} messages, expected {IMAGE_TYPE} or {COMPRESSED_IMAGE_TYPE}",
                        t.msg_type
                    ),
                ));
            }
            t
        }
        None => match images.as_slice() {
            [one] => one,
            _ => {
                return Err(KinematicsError::invalid(
                    &file,
                    format!(
                        "{} camera topics ({IMAGE_TYPE} or {COMPRESSED_IMAGE_TYPE}): name one; found: {}",
                        if images.is_empty() { "no" } else { "several" },
                        list(&images)
                    ),
                ))
            }
        },
    };
    let name = chosen.topic.clone();
    let compressed = chosen.msg_type == COMPRESSED_IMAGE_TYPE;
    let wanted: BTreeMap<String, String> = [(name.clone(), chosen.msg_type.clone())].into();
    let mut index = 0usize;
    container.visit(&wanted, &mut |t, encoding, data, record_ns| {
        let location = format!("{file}: topic {t}, message {}", index + 1);
        let decoded = if compressed {
            rosmsg::decode_compressed_image(encoding, data, &location)?
        } else {
            rosmsg::decode_image(encoding, data, &location)?
        };
        let stamp_ns = if use_record_time || decoded.stamp_ns == 0 {
            record_ns
        } else {
            decoded.stamp_ns
        };
        let message = ImageMessage {
            topic: t.to_string(),
            index,
            stamp_ns,
            record_ns,
            payload: decoded.payload,
        };
        index += 1;
        visit(message)
    })?;
    Ok(name)
}

/// The arms' series: plans the topics, checks their types, reads and decodes their messages.
fn read_series(
    container: &Container,
    options: &BagOptions,
    with_jaw: bool,
) -> Result<Vec<ArmSeries>> {
    let file = container.file();
    let topics = container.topics()?;
    let names: BTreeSet<String> = topics.iter().map(|t| t.topic.clone()).collect();
    let plans = plan_arms(&names, options, &file)?;
    let mut wanted: BTreeMap<String, String> = BTreeMap::new();
    // topic → (arm index, role)
    let mut route: HashMap<String, (usize, Role)> = HashMap::new();
    let mut arms: Vec<ArmSeries> = Vec::new();
    for plan in &plans {
        let jaw = plan.jaw.as_ref().filter(|_| with_jaw);
        route.insert(plan.joints.clone(), (arms.len(), Role::Joints));
        wanted.insert(plan.joints.clone(), JOINT_STATE_TYPE.to_string());
        if let Some(j) = jaw {
            route.insert(j.clone(), (arms.len(), Role::Jaw));
            wanted.insert(j.clone(), JOINT_STATE_TYPE.to_string());
        }
        arms.push(ArmSeries {
            arm: plan.arm.clone(),
            kind: plan.kind,
            joints: TopicSeries::new(&file, &plan.joints, Role::Joints, plan.kind),
            jaw: jaw.map(|j| TopicSeries::new(&file, j, Role::Jaw, plan.kind)),
        });
    }
    for t in &topics {
        if wanted.contains_key(&t.topic) && t.msg_type != JOINT_STATE_TYPE {
            return Err(KinematicsError::parse(
                &file,
                format!(
                    "topic {} holds {} messages, expected {JOINT_STATE_TYPE}",
                    t.topic, t.msg_type
                ),
            ));
        }
    }
    let use_record_time = options.use_record_time;
    container.visit(&wanted, &mut |topic, encoding, data, record_ns| {
        let Some(&(i, role)) = route.get(topic) else {
            return Ok(());
        };
        let Some(arm) = arms.get_mut(i) else {
            return Ok(());
        };
        let series = match role {
            Role::Joints => &mut arm.joints,
            Role::Jaw => match arm.jaw.as_mut() {
                Some(j) => j,
                None => return Ok(()),
            },
        };
        let location = format!("{file}: topic {topic}, message {}", series.len() + 1);
        let msg = rosmsg::decode_joint_state_as(encoding, data, &location)?;
        let stamp = msg.stamp_ns();
        let time = if use_record_time || stamp == 0 {
            record_ns
        } else {
            stamp
        };
        series.push(&msg, time, &location)
    })?;
    for arm in &mut arms {
        for s in std::iter::once(&mut arm.joints).chain(arm.jaw.as_mut()) {
            if s.is_empty() {
                return Err(KinematicsError::parse(
                    &file,
                    format!("topic {} has no messages", s.topic()),
                ));
            }
            s.finish();
        }
    }
    Ok(arms)
}

/// The common time grid (ns) of all arms' topics (see the module docs).
fn time_grid(arms: &[ArmSeries], period_s: Option<f64>, file: &str) -> Result<Vec<u64>> {
    let topics: Vec<&TopicSeries> = arms.iter().flat_map(ArmSeries::topics).collect();
    let first = |s: &TopicSeries| s.first_ns();
    let last = |s: &TopicSeries| s.last_ns();
    let t0 = topics.iter().map(|s| first(s)).max().unwrap_or(0);
    let t1 = topics.iter().map(|s| last(s)).min().unwrap_or(0);
    if t0 > t1 {
        let ranges: Vec<String> = topics
            .iter()
            .map(|s| {
                format!(
                    "{} {:.3} … {:.3} s",
                    s.topic(),
                    ns_to_seconds(first(s)),
                    ns_to_seconds(last(s))
                )
            })
            .collect();
        return Err(KinematicsError::parse(
            file,
            format!("the topics have no time in common: {}", ranges.join("; ")),
        ));
    }
    match period_s {
        Some(p) => {
            if !(p.is_finite() && p > 0.0) {
                return Err(KinematicsError::invalid(
                    "period_s",
                    format!("{p} s is not a positive period"),
                ));
            }
            let step = (p * 1e9).round();
            if step < 1.0 {
                return Err(KinematicsError::invalid(
                    "period_s",
                    format!("{p} s is shorter than 1 ns"),
                ));
            }
            let span = t1 - t0;
            let steps = if step > span as f64 {
                1
            } else {
                span / (step as u64) + 1
            };
            if steps > MAX_GRID_STEPS as u64 {
                return Err(KinematicsError::invalid(
                    "period_s",
                    format!(
                        "{p} s over {:.1} s of recording gives {steps} time steps, more than {MAX_GRID_STEPS}",
                        span as f64 * 1e-9
                    ),
                ));
            }
            let step = step as u64;
            Ok((0..steps).map(|k| t0 + k * step).collect())
        }
        None => {
            let mut grid: Vec<u64> = arms
                .first()
                .map(|a| {
                    let mut t: Vec<u64> = a
                        .joints
                        .times_ns()
                        .iter()
                        .copied()
                        .filter(|&t| t0 <= t && t <= t1)
                        .collect();
                    t.sort_unstable();
                    t
                })
                .unwrap_or_default();
            grid.dedup();
            Ok(grid)
        }
    }
}

// ---------------------------------------------------------------------------------------------------------------
// ROS1 bags

fn open_ros1(path: &Path, file: &str) -> Result<RosBag> {
    check_bag_header(path, file)?;
    RosBag::new(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::InvalidData {
            KinematicsError::parse(file, format!("not a readable ROS1 bag: {e}"))
        } else {
            KinematicsError::io(path, e)
        }
    })
}

fn ros1_topics(path: &Path) -> Result<Vec<RawTopic>> {
    let file = path.display().to_string();
    let bag = open_ros1(path, &file)?;
    let index = read_index(&bag, &file)?;
    let mut counts: HashMap<u32, u64> = HashMap::new();
    if index.chunks.is_empty() {
        for record in bag.chunk_records() {
            let ChunkRecord::Chunk(chunk) = record.map_err(|e| corrupt(&file, &e))? else {
                continue;
            };
            for m in chunk.messages() {
                if let MessageRecord::MessageData(d) = m.map_err(|e| corrupt(&file, &e))? {
                    *counts.entry(d.conn_id).or_default() += 1;
                }
            }
        }
    } else {
        for (_, entries) in &index.chunks {
            for &(conn, n) in entries {
                *counts.entry(conn).or_default() += u64::from(n);
            }
        }
    }
    let mut by_topic: BTreeMap<String, RawTopic> = BTreeMap::new();
    for (id, c) in &index.connections {
        let e = by_topic.entry(c.topic.clone()).or_insert_with(|| RawTopic {
            topic: c.topic.clone(),
            msg_type: c.tp.clone(),
            count: 0,
        });
        e.count += counts.get(id).copied().unwrap_or(0);
    }
    Ok(by_topic.into_values().collect())
}

fn ros1_visit(
    path: &Path,
    wanted: &BTreeMap<String, String>,
    visit: &mut MessageVisitor<'_>,
) -> Result<()> {
    let file = path.display().to_string();
    let bag = open_ros1(path, &file)?;
    let index = read_index(&bag, &file)?;
    let mut conn_topic: HashMap<u32, String> = HashMap::new();
    for (id, c) in &index.connections {
        if let Some(expected) = wanted.get(&c.topic) {
            ros2::check_type(path, &c.topic, &c.tp, expected)?;
            conn_topic.insert(*id, c.topic.clone());
        }
    }
    let mut chunk_visit = |record: std::result::Result<ChunkRecord<'_>, rosbag::Error>,
                           conn_topic: &mut HashMap<u32, String>|
     -> Result<()> {
        let ChunkRecord::Chunk(chunk) = record.map_err(|e| corrupt(&file, &e))? else {
            return Ok(());
        };
        for m in chunk.messages() {
            match m.map_err(|e| corrupt(&file, &e))? {
                MessageRecord::Connection(c) => {
                    if let Some(expected) = wanted.get(c.topic) {
                        ros2::check_type(path, c.topic, c.tp, expected)?;
                        conn_topic
                            .entry(c.id)
                            .or_insert_with(|| c.topic.to_string());
                    }
                }
                MessageRecord::MessageData(d) => {
                    if let Some(topic) = conn_topic.get(&d.conn_id) {
                        visit(topic, Encoding::Ros1, d.data, d.time)?;
                    }
                }
            }
        }
        Ok(())
    };
    let mut chunks = bag.chunk_records();
    if index.chunks.is_empty() {
        for record in chunks {
            chunk_visit(record, &mut conn_topic)?;
        }
        return Ok(());
    }
    let wanted_ids: BTreeSet<u32> = conn_topic.keys().copied().collect();
    let mut positions: Vec<u64> = index
        .chunks
        .iter()
        .filter(|(_, conns)| conns.iter().any(|(c, _)| wanted_ids.contains(c)))
        .map(|(pos, _)| *pos)
        .collect();
    positions.sort_unstable();
    positions.dedup();
    for pos in positions {
        chunks.seek(pos).map_err(|e| corrupt(&file, &e))?;
        match chunks.next() {
            Some(record) => chunk_visit(record, &mut conn_topic)?,
            None => {
                return Err(KinematicsError::parse(
                    &file,
                    format!(
                    "corrupt bag: the index points at a chunk at byte {pos} past the chunk section"
                ),
                ))
            }
        }
    }
    Ok(())
}

fn corrupt(file: &str, e: &rosbag::Error) -> KinematicsError {
    KinematicsError::parse(file, format!("corrupt bag: {e}"))
}

/// Checks the file's magic and that its index lies inside the file, before `rosbag` slices the mapped file there.
fn check_bag_header(path: &Path, file: &str) -> Result<()> {
    const MAGIC: &[u8] = b"#ROSBAG V2.0\n";
    let f = std::fs::File::open(path).map_err(|e| KinematicsError::io(path, e))?;
    let len = f
        .metadata()
        .map_err(|e| KinematicsError::io(path, e))?
        .len();
    let mut head = Vec::new();
    f.take(1 << 16)
        .read_to_end(&mut head)
        .map_err(|e| KinematicsError::io(path, e))?;
    if !head.starts_with(MAGIC) {
        let message = if head.is_empty() {
            "empty file; expected a ROS1 bag".to_string()
        } else if head.starts_with(b"#ROSBAG V") {
            let version: String = head
                .iter()
                .take(20)
                .take_while(|&&b| b != b'\n')
                .map(|&b| char::from(b))
                .collect();
            format!("unsupported bag format {version:?}; only ROS1 bags (#ROSBAG V2.0) are read")
        } else {
            "not a ROS1 bag (it does not start with \"#ROSBAG V2.0\")".to_string()
        };
        return Err(KinematicsError::parse(file, message));
    }
    let truncated = || KinematicsError::parse(file, "truncated bag: its file header is incomplete");
    let read_u32 = |at: usize| -> Option<u32> {
        let b = head.get(at..at.checked_add(4)?)?;
        Some(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    };
    let header_len = read_u32(MAGIC.len()).ok_or_else(truncated)? as usize;
    let header_start = MAGIC.len() + 4;
    let header = head
        .get(header_start..header_start.saturating_add(header_len))
        .ok_or_else(truncated)?;
    let data_len = read_u32(header_start + header_len).ok_or_else(truncated)? as u64;
    let start_pos = (header_start + header_len + 4) as u64 + data_len;
    let mut index_pos = None;
    let mut rest = header;
    while rest.len() >= 4 {
        let n = u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]) as usize;
        let Some(field) = rest.get(4..4usize.saturating_add(n)) else {
            break;
        };
        if let Some(v) = field.strip_prefix(b"index_pos=".as_slice()) {
            if let Ok(b) = <[u8; 8]>::try_from(v) {
                index_pos = Some(u64::from_le_bytes(b));
            }
        }
        rest = rest.get(4 + n..).unwrap_or_default();
    }
    let Some(index_pos) = index_pos else {
        return Err(KinematicsError::parse(
            file,
            "corrupt bag: its file header has no index position",
        ));
    };
    if index_pos == 0 {
        return Err(KinematicsError::parse(
            file,
            "the bag is not indexed (was the recording interrupted?); run `rosbag reindex` on it",
        ));
    }
    if index_pos < start_pos || index_pos > len {
        return Err(KinematicsError::parse(
            file,
            format!(
                "truncated or corrupt bag: its index should start at byte {index_pos} but the file has {len} bytes \
                 (a cut copy? `rosbag reindex` may recover it)"
            ),
        ));
    }
    check_chunk_sizes(path, file, start_pos, len)
}

/// Walks the records after the file header (reading only their headers) and refuses a chunk whose declared
/// uncompressed size is above [`MAX_CHUNK_BYTES`], or above its stored size when it is not compressed, before
/// `rosbag` reserves that much. Stops quietly at the first record that does not fit in the file: what is wrong
/// there is `rosbag`'s to report.
fn check_chunk_sizes(path: &Path, file: &str, start_pos: u64, len: u64) -> Result<()> {
    use std::io::{Seek, SeekFrom};
    let mut f = std::fs::File::open(path).map_err(|e| KinematicsError::io(path, e))?;
    let mut pos = start_pos;
    let mut word = [0u8; 4];
    let mut header = Vec::new();
    loop {
        let Some(header_start) = pos.checked_add(4).filter(|&p| p <= len) else {
            return Ok(());
        };
        f.seek(SeekFrom::Start(pos))
            .and_then(|_| f.read_exact(&mut word))
            .map_err(|e| KinematicsError::io(path, e))?;
        let header_len = u64::from(u32::from_le_bytes(word));
        let Some(data_len_at) = header_start.checked_add(header_len) else {
            return Ok(());
        };
        if data_len_at.saturating_add(4) > len || header_len > 1 << 20 {
            return Ok(());
        }
        header.resize(header_len as usize, 0);
        f.read_exact(&mut header)
            .and_then(|_| f.read_exact(&mut word))
            .map_err(|e| KinematicsError::io(path, e))?;
        let data_len = u64::from(u32::from_le_bytes(word));
        let (mut op, mut size, mut compression) = (None, None, None);
        let mut rest = header.as_slice();
        while rest.len() >= 4 {
            let n = u32::from_le_bytes([rest[0], rest[1], rest[2], rest[3]]) as usize;
            let Some(field) = rest.get(4..4usize.saturating_add(n)) else {
                break;
            };
            if let Some(v) = field.strip_prefix(b"op=".as_slice()) {
                op = v.first().copied();
            } else if let Some(v) = field.strip_prefix(b"size=".as_slice()) {
                size = <[u8; 4]>::try_from(v).ok().map(u32::from_le_bytes);
            } else if let Some(v) = field.strip_prefix(b"compression=".as_slice()) {
                compression = Some(v);
            }
            rest = rest.get(4 + n..).unwrap_or_default();
        }
        if op == Some(0x05) {
            if let Some(size) = size.map(u64::from) {
                let limit = if compression == Some(b"none".as_slice()) {
                    data_len
                } else {
                    MAX_CHUNK_BYTES
                };
                if size > limit {
                    return Err(KinematicsError::parse(
                        file,
                        format!(
                            "corrupt bag: the chunk at byte {pos} declares {size} bytes uncompressed \
                             ({} stored{}); at most {limit} are read",
                            data_len,
                            compression
                                .map(|c| format!(", {}", String::from_utf8_lossy(c)))
                                .unwrap_or_default()
                        ),
                    ));
                }
            }
        }
        pos = data_len_at + 4 + data_len;
    }
}

/// A connection: which topic and message type.
#[derive(Debug)]
struct Conn {
    topic: String,
    tp: String,
}

/// The connections and, when the index is readable, which chunk holds which connections.
#[derive(Debug)]
struct BagIndex {
    connections: BTreeMap<u32, Conn>,
    /// (chunk position, (connection id, message count) per connection in the chunk).
    chunks: Vec<(u64, Vec<(u32, u32)>)>,
}

fn read_index(bag: &RosBag, file: &str) -> Result<BagIndex> {
    let mut connections = BTreeMap::new();
    let mut chunks = Vec::new();
    let mut index_ok = true;
    for record in bag.index_records() {
        match record {
            Ok(IndexRecord::Connection(c)) => {
                connections.insert(
                    c.id,
                    Conn {
                        topic: c.topic.to_string(),
                        tp: c.tp.to_string(),
                    },
                );
            }
            Ok(IndexRecord::ChunkInfo(info)) => {
                chunks.push((
                    info.chunk_pos,
                    info.entries().map(|e| (e.conn_id, e.count)).collect(),
                ));
            }
            Ok(IndexRecord::IndexData(_)) => {}
            Err(_) => {
                index_ok = false;
                break;
            }
        }
    }
    if index_ok && !connections.is_empty() {
        return Ok(BagIndex {
            connections,
            chunks,
        });
    }
    // A damaged index: find the connections in the chunks, and read every chunk.
    connections.clear();
    for record in bag.chunk_records() {
        let ChunkRecord::Chunk(chunk) = record.map_err(|e| corrupt(file, &e))? else {
            continue;
        };
        for m in chunk.messages() {
            if let MessageRecord::Connection(c) = m.map_err(|e| corrupt(file, &e))? {
                connections.insert(
                    c.id,
                    Conn {
                        topic: c.topic.to_string(),
                        tp: c.tp.to_string(),
                    },
                );
            }
        }
    }
    Ok(BagIndex {
        connections,
        chunks: Vec::new(),
    })
}

/// dVRK software generations, in order of preference.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Generation {
    V2,
    V1_5,
    V1_4,
}

/// The arm, generation and role of a dVRK joint-state topic.
fn classify(topic: &str) -> Option<(&str, Generation, Role)> {
    let parts: Vec<&str> = topic.split('/').filter(|p| !p.is_empty()).collect();
    let (arm, generation, role) = match parts.as_slice() {
        [arm, "measured_js"] => (*arm, Generation::V2, Role::Joints),
        [arm, "jaw", "measured_js"] => (*arm, Generation::V2, Role::Jaw),
        ["dvrk", arm, "state_joint_current"] => (*arm, Generation::V1_5, Role::Joints),
        ["dvrk", arm, "state_jaw_current"] => (*arm, Generation::V1_5, Role::Jaw),
        ["dvrk", arm, "position_joint_current" | "joint_position_current"] => {
            (*arm, Generation::V1_4, Role::Joints)
        }
        _ => return None,
    };
    let kind = ArmKind::of_arm_name(arm)?;
    if role == Role::Jaw && kind != ArmKind::Psm {
        return None;
    }
    Some((arm, generation, role))
}

/// The topics read for one arm.
#[derive(Debug)]
struct ArmPlan {
    arm: String,
    kind: ArmKind,
    joints: String,
    jaw: Option<String>,
}

fn plan_arms(
    topic_names: &BTreeSet<String>,
    options: &BagOptions,
    file: &str,
) -> Result<Vec<ArmPlan>> {
    let topics: BTreeSet<&str> = topic_names.iter().map(String::as_str).collect();
    // arm → (generation, role, topic)
    let mut found: BTreeMap<&str, Vec<(Generation, Role, &str)>> = BTreeMap::new();
    for &t in &topics {
        if let Some((arm, generation, role)) = classify(t) {
            found.entry(arm).or_default().push((generation, role, t));
        }
    }
    let topic_list = || {
        if topics.is_empty() {
            "the bag has no topics".to_string()
        } else {
            format!(
                "topics found: {}",
                topics.iter().copied().collect::<Vec<_>>().join(", ")
            )
        }
    };
    let with_joints: Vec<&str> = found
        .iter()
        .filter(|(_, v)| v.iter().any(|(_, r, _)| *r == Role::Joints))
        .map(|(a, _)| *a)
        .collect();
    let mut arms: Vec<&str> = Vec::new();
    if options.arms.is_empty() {
        if with_joints.is_empty() {
            return Err(KinematicsError::invalid(
                file,
                format!(
                    "no dVRK joint topics (/PSMn/measured_js, /ECM/measured_js, /dvrk/PSMn/state_joint_current, …); {}",
                    topic_list()
                ),
            ));
        }
        arms = with_joints;
    } else {
        for wanted in &options.arms {
            if ArmKind::of_arm_name(wanted).is_none() {
                return Err(KinematicsError::invalid(
                    file,
                    format!(
                        "unknown arm {wanted:?}: expected PSM1, PSM2, PSM3 or ECM; {}",
                        topic_list()
                    ),
                ));
            }
            let exact = with_joints.iter().find(|a| **a == wanted.as_str());
            let arm = exact.or_else(|| with_joints.iter().find(|a| a.eq_ignore_ascii_case(wanted)));
            let Some(&arm) = arm else {
                return Err(KinematicsError::invalid(
                    file,
                    format!(
                        "no joint topic for {wanted} (expected /{wanted}/measured_js, /dvrk/{wanted}/state_joint_current \
                         or /dvrk/{wanted}/position_joint_current); {}",
                        topic_list()
                    ),
                ));
            };
            if !arms.contains(&arm) {
                arms.push(arm);
            }
        }
    }
    let mut plans = Vec::new();
    for arm in arms {
        let Some(kind) = ArmKind::of_arm_name(arm) else {
            continue;
        };
        let entries = found.get(arm).map(Vec::as_slice).unwrap_or_default();
        let Some(&(generation, _, joints)) = entries
            .iter()
            .filter(|(_, r, _)| *r == Role::Joints)
            .min_by_key(|(g, _, t)| (*g, *t))
        else {
            continue;
        };
        let jaw = entries
            .iter()
            .find(|(g, r, _)| *g == generation && *r == Role::Jaw)
            .map(|(_, _, t)| t.to_string());
        plans.push(ArmPlan {
            arm: arm.to_string(),
            kind,
            joints: joints.to_string(),
            jaw,
        });
    }
    Ok(plans)
}
