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

mod container;
mod resample;
mod ros1;
mod topics;

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use crate::error::{KinematicsError, Result};
use crate::readers::csv::ns_to_seconds;
use crate::readers::ros2::{self, RawTopic};
use crate::readers::rosmsg;
use crate::source::{ArmKind, JointTrajectory, Recording};

use container::{magic, Container, Magic};
use resample::time_grid;
use topics::{plan_arms, read_series};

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
