//! ROS1 bags (the `rosbag` crate): the file header and chunk sizes checked before `rosbag` maps them, the index
//! (or, when it is damaged, the connections found in the chunks), the topic list and the messages of the wanted
//! topics.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::io::Read;
use std::path::Path;

use rosbag::{ChunkRecord, IndexRecord, MessageRecord, RosBag};

use crate::error::{KinematicsError, Result};
use crate::readers::ros2::{self, MessageVisitor, RawTopic};
use crate::readers::rosmsg::Encoding;

use super::MAX_CHUNK_BYTES;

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

pub(super) fn ros1_topics(path: &Path) -> Result<Vec<RawTopic>> {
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

pub(super) fn ros1_visit(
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
