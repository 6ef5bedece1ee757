//! ROS1 bags of dVRK joint states (read with the `rosbag` crate), several arms resampled onto one time grid.
//!
//! # Topics
//! For each arm `A` (`PSM1`, `PSM2`, `PSM3`, `ECM`: any name starting with `PSM` or `ECM`) the reader takes the first
//! of these conventions present in the bag:
//!
//! | dVRK | joints | jaw (PSMs only) |
//! |---|---|---|
//! | 2.x | `/A/measured_js` | `/A/jaw/measured_js` |
//! | 1.5–1.7 | `/dvrk/A/state_joint_current` | `/dvrk/A/state_jaw_current` |
//! | 1.4 | `/dvrk/A/position_joint_current` or `/dvrk/A/joint_position_current` (PSM: 7 values, the jaw last) | — |
//!
//! Every topic must hold `sensor_msgs/JointState`, decoded by hand from the message bytes
//! ([`decode_joint_state`]). Other topics (images, poses, the MTMs) are skipped without being decompressed when the
//! bag's index tells which chunks hold which topics.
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
//! A message's time is its header stamp, or its record time (when the recorder received it) when the stamp is zero
//! or [`BagOptions::use_record_time`] is set. [`JointTrajectory::time_s`] holds absolute (epoch) seconds.
//!
//! # Alignment and resampling
//! All topics of all arms read are resampled onto one grid: it starts at `t0`, the latest first message time of
//! all those topics, and never passes the earliest last message time, so no topic is extrapolated. With
//! [`BagOptions::period_s`] the grid is `t0 + k · round(period_s · 10⁹) ns` (the paper used 150 ms,
//! [`PAPER_PERIOD_S`]); without it the grid is the message times of the first arm's joint topic inside that window
//! (the first of [`BagOptions::arms`], or the first arm in sorted order). Every value — joints and jaw alike — is
//! **linearly interpolated** between the two messages around a grid time (a message exactly at the grid time is
//! taken as is). Linear interpolation keeps every value between its two neighbours (so inside joint limits when
//! they are), needs no tuning and is what `numpy.interp` does, which the tests compare against. Between messages a
//! few milliseconds apart (the dVRK publishes joint states at tens to hundreds of Hz) its error is small next to
//! the arm-placement errors of SPEC §2; a recording with long gaps is interpolated across them without warning.
//!
//! # Errors
//! Every error names the bag: a file that is not a ROS1 2.0 bag, a truncated or unindexed bag, an unknown arm or one
//! without a joint topic (the message lists the topics found), a topic of another message type, a message that
//! does not decode or has the wrong number of joints (topic and 1-based message index), a NaN or infinite joint
//! value (topic, message index and `position[i]`; flagged here because interpolation would spread it to its
//! neighbours), topics that do not overlap in time. Nothing panics on any input; a damaged index is bypassed by
//! finding the connections in the chunks. `rosbag` reserves a compressed chunk's declared size (up to 4 GiB)
//! before decompressing it, so every chunk's declared size is checked first ([`MAX_CHUNK_BYTES`]): a corrupt
//! header is an error, not a 4 GiB allocation.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::Read;
use std::path::Path;

use rosbag::{ChunkRecord, IndexRecord, MessageRecord, RosBag};

use crate::error::{KinematicsError, Result};
use crate::readers::csv::ns_to_seconds;
use crate::readers::names;
use crate::source::{ArmKind, JointTrajectory, Recording};

/// The frame period of the paper's dataset (frames every 150 ms), in seconds.
pub const PAPER_PERIOD_S: f64 = 0.15;

/// The largest time grid [`read_bag`] builds (a guard against a tiny period over a long recording).
pub const MAX_GRID_STEPS: usize = 10_000_000;

/// The largest declared (uncompressed) chunk size read: ROS writes chunks of about 768 KiB (its default chunk
/// threshold) plus one message, so anything near this is a corrupt header.
pub const MAX_CHUNK_BYTES: u64 = 256 << 20;

/// The ROS1 type name the joint topics must carry.
pub const JOINT_STATE_TYPE: &str = "sensor_msgs/JointState";

/// What [`read_bag`] reads and how it aligns the arms.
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

/// A decoded `sensor_msgs/JointState` message.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct JointStateMsg {
    /// Header sequence number.
    pub seq: u32,
    /// Header stamp, whole seconds.
    pub stamp_sec: u32,
    /// Header stamp, nanoseconds within the second.
    pub stamp_nsec: u32,
    /// Header frame.
    pub frame_id: String,
    /// Joint names (may be empty).
    pub name: Vec<String>,
    /// Joint positions (rad, m).
    pub position: Vec<f64>,
    /// Joint velocities (may be empty).
    pub velocity: Vec<f64>,
    /// Joint efforts (may be empty).
    pub effort: Vec<f64>,
}

impl JointStateMsg {
    /// The header stamp in nanoseconds since the epoch (0 when unset).
    pub fn stamp_ns(&self) -> u64 {
        u64::from(self.stamp_sec) * 1_000_000_000 + u64::from(self.stamp_nsec)
    }
}

/// Decodes a ROS1-serialised `sensor_msgs/JointState` (little-endian, `u32` length prefixes). Truncated data,
/// impossible lengths and trailing bytes are [`KinematicsError::Parse`] errors at `location`.
pub fn decode_joint_state(data: &[u8], location: &str) -> Result<JointStateMsg> {
    let mut r = ByteReader {
        data,
        pos: 0,
        location,
    };
    let msg = JointStateMsg {
        seq: r.u32("header.seq")?,
        stamp_sec: r.u32("header.stamp.sec")?,
        stamp_nsec: r.u32("header.stamp.nsec")?,
        frame_id: r.string("header.frame_id")?,
        name: r.strings("name")?,
        position: r.f64s("position")?,
        velocity: r.f64s("velocity")?,
        effort: r.f64s("effort")?,
    };
    if r.pos != data.len() {
        return Err(KinematicsError::parse(
            location,
            format!(
                "{} bytes left after the JointState fields ({} bytes); is this really a sensor_msgs/JointState?",
                data.len() - r.pos,
                r.pos
            ),
        ));
    }
    Ok(msg)
}

struct ByteReader<'a> {
    data: &'a [u8],
    pos: usize,
    location: &'a str,
}

impl<'a> ByteReader<'a> {
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8]> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.data.len());
        match end.and_then(|e| self.data.get(self.pos..e).map(|s| (e, s))) {
            Some((e, s)) => {
                self.pos = e;
                Ok(s)
            }
            None => Err(KinematicsError::parse(
                self.location,
                format!(
                    "truncated JointState: {what} needs {n} bytes at byte {} but the message has {} bytes",
                    self.pos,
                    self.data.len()
                ),
            )),
        }
    }

    fn u32(&mut self, what: &str) -> Result<u32> {
        let b = self.take(4, what)?;
        let mut a = [0u8; 4];
        a.copy_from_slice(b);
        Ok(u32::from_le_bytes(a))
    }

    fn len(&mut self, what: &str) -> Result<usize> {
        let n = self.u32(what)?;
        usize::try_from(n).map_err(|_| {
            KinematicsError::parse(self.location, format!("{what}: length {n} too large"))
        })
    }

    fn string(&mut self, what: &str) -> Result<String> {
        let n = self.len(what)?;
        Ok(String::from_utf8_lossy(self.take(n, what)?).into_owned())
    }

    fn strings(&mut self, what: &str) -> Result<Vec<String>> {
        let n = self.len(what)?;
        // Each string takes at least its 4-byte length: bound the allocation by the bytes left.
        let mut out =
            Vec::with_capacity(n.min((self.data.len() - self.pos.min(self.data.len())) / 4));
        for i in 0..n {
            out.push(self.string(&format!("{what}[{i}]"))?);
        }
        Ok(out)
    }

    fn f64s(&mut self, what: &str) -> Result<Vec<f64>> {
        let n = self.len(what)?;
        let bytes = n.checked_mul(8).ok_or_else(|| {
            KinematicsError::parse(
                self.location,
                format!("truncated JointState: {what} claims {n} values"),
            )
        })?;
        let b = self.take(bytes, &format!("{what} ({n} float64 values)"))?;
        Ok(b.chunks_exact(8)
            .map(|c| {
                let mut a = [0u8; 8];
                a.copy_from_slice(c);
                f64::from_le_bytes(a)
            })
            .collect())
    }
}

/// Reads the joint states of `options.arms` (every arm found when empty) and aligns them on one time grid (see the
/// module docs). The recording's arms are named as in the topics (`PSM1`, `ECM`).
pub fn read_bag(path: &Path, options: &BagOptions) -> Result<Recording> {
    let file = path.display().to_string();
    check_bag_header(path, &file)?;
    let bag = RosBag::new(path).map_err(|e| {
        if e.kind() == std::io::ErrorKind::InvalidData {
            KinematicsError::parse(&file, format!("not a readable ROS1 bag: {e}"))
        } else {
            KinematicsError::io(path, e)
        }
    })?;
    let index = read_index(&bag, &file)?;
    let plans = plan_arms(&index.connections, options, &file)?;

    // One series per topic read.
    let mut series: Vec<Series> = Vec::new();
    let mut by_topic: HashMap<String, usize> = HashMap::new();
    for plan in &plans {
        for (topic, role) in std::iter::once((&plan.joints, Role::Joints))
            .chain(plan.jaw.iter().map(|j| (j, Role::Jaw)))
        {
            if !by_topic.contains_key(topic) {
                by_topic.insert(topic.clone(), series.len());
                series.push(Series::new(topic, role, plan.kind));
            }
        }
    }
    for conn in index.connections.values() {
        if by_topic.contains_key(&conn.topic) && conn.tp != JOINT_STATE_TYPE {
            return Err(KinematicsError::parse(
                &file,
                format!(
                    "topic {} holds {} messages, expected {JOINT_STATE_TYPE}",
                    conn.topic, conn.tp
                ),
            ));
        }
    }
    let mut conn_series: HashMap<u32, usize> = index
        .connections
        .iter()
        .filter_map(|(id, c)| Some((*id, *by_topic.get(&c.topic)?)))
        .collect();
    let wanted: BTreeSet<u32> = conn_series.keys().copied().collect();

    let mut chunks = bag.chunk_records();
    let mut reader = ChunkReader {
        by_topic: &by_topic,
        conn_series: &mut conn_series,
        series: &mut series,
        use_record_time: options.use_record_time,
        file: &file,
    };
    if index.chunks.is_empty() {
        for record in chunks {
            reader.visit(record)?;
        }
    } else {
        let mut positions: Vec<u64> = index
            .chunks
            .iter()
            .filter(|(_, conns)| conns.iter().any(|c| wanted.contains(c)))
            .map(|(pos, _)| *pos)
            .collect();
        positions.sort_unstable();
        positions.dedup();
        for pos in positions {
            chunks.seek(pos).map_err(|e| corrupt(&file, &e))?;
            match chunks.next() {
                Some(record) => reader.visit(record)?,
                None => {
                    return Err(KinematicsError::parse(
                        &file,
                        format!("corrupt bag: the index points at a chunk at byte {pos} past the chunk section"),
                    ))
                }
            }
        }
    }

    for s in &mut series {
        if s.times.is_empty() {
            return Err(KinematicsError::parse(
                &file,
                format!("topic {} has no messages", s.topic),
            ));
        }
        s.sort_by_time();
    }
    let first_joints = plans
        .first()
        .and_then(|p| by_topic.get(&p.joints))
        .and_then(|&i| series.get(i));
    let grid = time_grid(&series, first_joints, options.period_s, &file)?;
    if grid.is_empty() {
        return Err(KinematicsError::parse(
            &file,
            "no message of the first arm's joint topic lies in the time all topics share; pass a period to resample",
        ));
    }
    let time_s: Vec<f64> = grid.iter().map(|&t| ns_to_seconds(t)).collect();

    let mut recording = Recording::new();
    for plan in &plans {
        let joints = by_topic.get(&plan.joints).and_then(|&i| series.get(i));
        let jaw = plan
            .jaw
            .as_ref()
            .and_then(|t| by_topic.get(t))
            .and_then(|&i| series.get(i));
        let Some(joints) = joints else {
            continue;
        };
        let required = names::required_joints(plan.kind);
        let joint_cols = if jaw.is_some() {
            required
        } else {
            joints.width
        };
        let num = joint_cols + usize::from(jaw.is_some());
        let mut positions = Vec::with_capacity(grid.len() * num);
        let mut row = Vec::with_capacity(8);
        for &t in &grid {
            row.clear();
            joints.sample(t, &mut row, &file)?;
            row.truncate(joint_cols);
            if let Some(jaw) = jaw {
                jaw.sample(t, &mut row, &file)?;
            }
            positions.extend_from_slice(&row);
        }
        let source = format!("{file} ({})", plan.arm);
        let trajectory =
            JointTrajectory::new(plan.kind, source, num, positions, Some(time_s.clone()))?;
        recording.insert(plan.arm.clone(), trajectory)?;
    }
    Ok(recording)
}

/// Routes the messages of the chunks into their series.
struct ChunkReader<'r> {
    by_topic: &'r HashMap<String, usize>,
    conn_series: &'r mut HashMap<u32, usize>,
    series: &'r mut Vec<Series>,
    use_record_time: bool,
    file: &'r str,
}

impl ChunkReader<'_> {
    fn visit(&mut self, record: std::result::Result<ChunkRecord<'_>, rosbag::Error>) -> Result<()> {
        let file = self.file;
        let ChunkRecord::Chunk(chunk) = record.map_err(|e| corrupt(file, &e))? else {
            return Ok(());
        };
        for m in chunk.messages() {
            match m.map_err(|e| corrupt(file, &e))? {
                MessageRecord::Connection(c) => {
                    if let Some(&s) = self.by_topic.get(c.topic) {
                        if c.tp != JOINT_STATE_TYPE {
                            return Err(KinematicsError::parse(
                                file,
                                format!(
                                    "topic {} holds {} messages, expected {JOINT_STATE_TYPE}",
                                    c.topic, c.tp
                                ),
                            ));
                        }
                        self.conn_series.entry(c.id).or_insert(s);
                    }
                }
                MessageRecord::MessageData(d) => {
                    if let Some(s) = self
                        .conn_series
                        .get(&d.conn_id)
                        .and_then(|&s| self.series.get_mut(s))
                    {
                        s.push(d.data, d.time, self.use_record_time, file)?;
                    }
                }
            }
        }
        Ok(())
    }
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
    /// (chunk position, connection ids).
    chunks: Vec<(u64, Vec<u32>)>,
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
                chunks.push((info.chunk_pos, info.entries().map(|e| e.conn_id).collect()));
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

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    Joints,
    Jaw,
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
    connections: &BTreeMap<u32, Conn>,
    options: &BagOptions,
    file: &str,
) -> Result<Vec<ArmPlan>> {
    let topics: BTreeSet<&str> = connections.values().map(|c| c.topic.as_str()).collect();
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

/// One topic's values in dVRK order, per message.
#[derive(Debug)]
struct Series {
    topic: String,
    role: Role,
    kind: ArmKind,
    /// Values per message (set by the first message).
    width: usize,
    times: Vec<u64>,
    values: Vec<f64>,
    messages: usize,
}

impl Series {
    fn new(topic: &str, role: Role, kind: ArmKind) -> Self {
        Self {
            topic: topic.to_string(),
            role,
            kind,
            width: 0,
            times: Vec::new(),
            values: Vec::new(),
            messages: 0,
        }
    }

    fn push(
        &mut self,
        data: &[u8],
        record_ns: u64,
        use_record_time: bool,
        file: &str,
    ) -> Result<()> {
        self.messages += 1;
        let location = format!("{file}: topic {}, message {}", self.topic, self.messages);
        let msg = decode_joint_state(data, &location)?;
        let picks = match self.role {
            Role::Joints => joint_positions(&msg, self.kind, &location)?,
            Role::Jaw => jaw_position(&msg, &location)?,
        };
        if self.times.is_empty() {
            self.width = picks.len();
        } else if picks.len() != self.width {
            return Err(KinematicsError::JointCount {
                location,
                arm: self.kind.to_string(),
                expected: format!("{} (as in the topic's first message)", self.width),
                got: picks.len(),
            });
        }
        let names = self.kind.joint_names();
        for (k, &p) in picks.iter().enumerate() {
            let value = msg.position.get(p).copied().unwrap_or(f64::NAN);
            if !value.is_finite() {
                let joint = if self.role == Role::Jaw {
                    names.len().saturating_sub(1)
                } else {
                    k
                };
                return Err(KinematicsError::NotFinite {
                    location: format!("{location}, position[{p}]"),
                    index: joint + 1,
                    name: names.get(joint).copied().unwrap_or("?").to_string(),
                    value,
                });
            }
            self.values.push(value);
        }
        let stamp = msg.stamp_ns();
        self.times.push(if use_record_time || stamp == 0 {
            record_ns
        } else {
            stamp
        });
        Ok(())
    }

    /// Orders the messages by time (stable: messages with the same time keep their order).
    fn sort_by_time(&mut self) {
        if self.times.windows(2).all(|w| w[0] <= w[1]) {
            return;
        }
        let mut order: Vec<usize> = (0..self.times.len()).collect();
        order.sort_by_key(|&i| self.times.get(i).copied().unwrap_or(0));
        let w = self.width;
        let times = order
            .iter()
            .filter_map(|&i| self.times.get(i).copied())
            .collect();
        let values = order
            .iter()
            .filter_map(|&i| self.values.get(i * w..(i + 1) * w))
            .flatten()
            .copied()
            .collect();
        self.times = times;
        self.values = values;
    }

    /// Appends the values at `t` (inside the topic's time range), interpolated linearly between the messages
    /// around it.
    fn sample(&self, t: u64, out: &mut Vec<f64>, file: &str) -> Result<()> {
        let w = self.width;
        let after = self.times.partition_point(|&s| s <= t);
        let outside = || {
            KinematicsError::parse(
                file,
                format!(
                    "internal: time {t} ns outside the range of topic {}",
                    self.topic
                ),
            )
        };
        let a = after.checked_sub(1).ok_or_else(outside)?;
        let ta = *self.times.get(a).ok_or_else(outside)?;
        let va = self.values.get(a * w..(a + 1) * w).ok_or_else(outside)?;
        if ta == t {
            out.extend_from_slice(va);
            return Ok(());
        }
        let tb = *self.times.get(after).ok_or_else(outside)?;
        let vb = self
            .values
            .get(after * w..(after + 1) * w)
            .ok_or_else(outside)?;
        let f = (t - ta) as f64 / (tb - ta) as f64;
        out.extend(va.iter().zip(vb).map(|(a, b)| a + f * (b - a)));
        Ok(())
    }
}

/// Which message positions give the arm's joints in dVRK order (PSM: 6, or 7 with the jaw; ECM: 4).
fn joint_positions(msg: &JointStateMsg, kind: ArmKind, location: &str) -> Result<Vec<usize>> {
    let n = msg.position.len();
    if !msg.name.is_empty() && msg.name.len() != n {
        return Err(KinematicsError::parse(
            location,
            format!("{} joint names but {n} positions", msg.name.len()),
        ));
    }
    let short = names::short_names(kind);
    let mut slots: Vec<Option<usize>> = vec![None; short.len()];
    for (p, name) in msg.name.iter().enumerate() {
        if let Some(j) = names::joint_index(kind, name) {
            match slots.get_mut(j) {
                Some(slot @ None) => *slot = Some(p),
                _ => {
                    return Err(KinematicsError::parse(
                        location,
                        format!("joint name {name:?} appears twice in {:?}", msg.name),
                    ))
                }
            }
        }
    }
    if slots.iter().all(Option::is_none) {
        // No names, or none the reader knows: by position.
        if !kind.accepted_counts().contains(&n) {
            return Err(KinematicsError::JointCount {
                location: location.to_string(),
                arm: kind.to_string(),
                expected: kind.accepted_in_words().into(),
                got: n,
            });
        }
        return Ok((0..n).collect());
    }
    let required = names::required_joints(kind);
    let missing: Vec<&str> = (0..required)
        .filter(|&j| slots.get(j).is_some_and(Option::is_none))
        .filter_map(|j| kind.joint_names().get(j).copied())
        .collect();
    if !missing.is_empty() {
        return Err(KinematicsError::parse(
            location,
            format!(
                "no joint named {} among the names {:?}",
                missing.join(", "),
                msg.name
            ),
        ));
    }
    Ok(slots.into_iter().map_while(|s| s).collect())
}

/// Which message position holds the jaw: the only one, or the one named `jaw`.
fn jaw_position(msg: &JointStateMsg, location: &str) -> Result<Vec<usize>> {
    let n = msg.position.len();
    if !msg.name.is_empty() && msg.name.len() != n {
        return Err(KinematicsError::parse(
            location,
            format!("{} joint names but {n} positions", msg.name.len()),
        ));
    }
    if n == 1 {
        return Ok(vec![0]);
    }
    let jaw = names::short_names(ArmKind::Psm).len() - 1;
    match msg
        .name
        .iter()
        .position(|name| names::joint_index(ArmKind::Psm, name) == Some(jaw))
    {
        Some(p) => Ok(vec![p]),
        None => Err(KinematicsError::JointCount {
            location: location.to_string(),
            arm: "PSM jaw".into(),
            expected: "1 (or a value named jaw)".into(),
            got: n,
        }),
    }
}

/// The common time grid (ns) of all series.
fn time_grid(
    series: &[Series],
    first_joints: Option<&Series>,
    period_s: Option<f64>,
    file: &str,
) -> Result<Vec<u64>> {
    let first = |s: &Series| s.times.first().copied().unwrap_or(0);
    let last = |s: &Series| s.times.last().copied().unwrap_or(0);
    let t0 = series.iter().map(first).max().unwrap_or(0);
    let t1 = series.iter().map(last).min().unwrap_or(0);
    if t0 > t1 {
        let ranges: Vec<String> = series
            .iter()
            .map(|s| {
                format!(
                    "{} {:.3} … {:.3} s",
                    s.topic,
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
            let mut grid: Vec<u64> = first_joints
                .map(|s| {
                    s.times
                        .iter()
                        .copied()
                        .filter(|&t| t0 <= t && t <= t1)
                        .collect()
                })
                .unwrap_or_default();
            grid.dedup();
            Ok(grid)
        }
    }
}
