//! ROS 2 bag containers: the bag folder's `metadata.yaml`, MCAP files (the `mcap` crate, streamed) and sqlite3
//! `.db3` files (`rusqlite`). What is read from the messages is [`crate::readers::bag`]'s business; this module
//! lists topics and hands over the wanted topics' serialised messages in file order.
//!
//! - **Folder**: `metadata.yaml` (`rosbag2_bagfile_information`) gives `storage_identifier` (`mcap` or `sqlite3`)
//!   and `relative_file_paths`, read in that order; a folder without `metadata.yaml` is read when it holds
//!   `.mcap` or `.db3` files (in name order). Bags compressed as a whole (`compression_mode: FILE` or `MESSAGE`)
//!   are refused with a message saying so; MCAP chunk compression (zstd, lz4) is read.
//! - **MCAP**: records are framed and chunks decompressed by `mcap`'s linear reader (a panic inside it on a corrupt
//!   file is contained and reported as an error); the records used (schema, channel, message, chunk index,
//!   statistics) are parsed here with every length checked against the record. When the file has a summary with
//!   chunk indexes, only the chunks holding a wanted channel are read
//!   (each one streamed through `mcap`'s linear reader, one chunk at a time); without a summary the whole file is
//!   streamed, one chunk at a time. A message's record time is its `log_time`. Channels with message encoding
//!   `cdr` or `ros1` are decoded.
//! - **sqlite3**: the `topics` table gives names, types and serialisation formats; `messages` is queried for the
//!   wanted topic ids only, ordered by `timestamp` (the record time) and then `id` (write order).

use std::collections::{BTreeMap, HashMap};
use std::io::{Read, Seek, SeekFrom};
use std::path::{Path, PathBuf};

use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

use crate::error::{KinematicsError, Result};
use crate::readers::rosmsg::Encoding;

/// The largest MCAP record or chunk read (a guard against corrupt lengths).
pub const MAX_MCAP_RECORD_BYTES: usize = 256 << 20;

/// A ROS 2 storage file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) enum Storage {
    Mcap(PathBuf),
    Sqlite(PathBuf),
}

impl Storage {
    pub(crate) fn path(&self) -> &Path {
        match self {
            Self::Mcap(p) | Self::Sqlite(p) => p,
        }
    }
}

/// Receives `(topic, encoding, serialised message, record time ns)` for each message read.
pub(crate) type MessageVisitor<'a> = dyn FnMut(&str, Encoding, &[u8], u64) -> Result<()> + 'a;

/// A topic of a container: name, type in the ROS1 spelling (`sensor_msgs/JointState`), message count.
#[derive(Debug, Clone, PartialEq, Eq)]
pub(crate) struct RawTopic {
    pub topic: String,
    pub msg_type: String,
    pub count: u64,
}

/// `pkg/msg/Type` → `pkg/Type` (the ROS1 spelling every reader reports).
pub(crate) fn normalise_type(t: &str) -> String {
    let parts: Vec<&str> = t.split('/').collect();
    match parts.as_slice() {
        [pkg, "msg", name] => format!("{pkg}/{name}"),
        _ => t.to_string(),
    }
}

fn parse_err(path: &Path, message: impl Into<String>) -> KinematicsError {
    KinematicsError::parse(path.display().to_string(), message)
}

/// The storage files of a ROS 2 bag folder, from its `metadata.yaml` or, without one, its `.mcap`/`.db3` files.
pub(crate) fn folder_storage(dir: &Path) -> Result<Vec<Storage>> {
    let meta = dir.join("metadata.yaml");
    if !meta.is_file() {
        let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
            .map_err(|e| KinematicsError::io(dir, e))?
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_file())
            .collect();
        // Split bags are numbered without padding (`x_0.mcap`, …, `x_10.mcap`): the natural order is theirs.
        kinseg_io::sort_natural(&mut files);
        let storage: Vec<Storage> = files
            .into_iter()
            .filter_map(|p| match ext_of(&p).as_deref() {
                Some("mcap") => Some(Storage::Mcap(p)),
                Some("db3") => Some(Storage::Sqlite(p)),
                _ => None,
            })
            .collect();
        if storage.is_empty() {
            return Err(parse_err(
                dir,
                "not a ROS 2 bag folder: no metadata.yaml and no .mcap or .db3 file in it",
            ));
        }
        return Ok(storage);
    }
    let text = std::fs::read_to_string(&meta).map_err(|e| KinematicsError::io(&meta, e))?;
    let docs = yaml_rust2::YamlLoader::load_from_str(&text)
        .map_err(|e| parse_err(&meta, format!("not YAML: {e}")))?;
    let info = docs
        .first()
        .map(|d| &d["rosbag2_bagfile_information"])
        .filter(|d| !d.is_badvalue())
        .ok_or_else(|| {
            parse_err(
                &meta,
                "no rosbag2_bagfile_information: not a ROS 2 bag's metadata",
            )
        })?;
    let storage_id = info["storage_identifier"]
        .as_str()
        .ok_or_else(|| parse_err(&meta, "no storage_identifier (expected mcap or sqlite3)"))?;
    for key in ["compression_mode", "compression_format"] {
        if let Some(v) = info[key].as_str() {
            if !v.is_empty() && !v.eq_ignore_ascii_case("none") {
                return Err(parse_err(
                    &meta,
                    format!(
                        "{key} is {v:?}: bags compressed as a whole are not read; decompress it first \
                         (`ros2 bag convert`)"
                    ),
                ));
            }
        }
    }
    let files: Vec<&str> = match info["relative_file_paths"].as_vec() {
        Some(v) => v.iter().filter_map(|f| f.as_str()).collect(),
        None => Vec::new(),
    };
    if files.is_empty() {
        return Err(parse_err(
            &meta,
            "relative_file_paths lists no storage file",
        ));
    }
    let mut out = Vec::new();
    for f in files {
        let p = dir.join(f);
        if !p.is_file() {
            return Err(parse_err(
                &meta,
                format!(
                    "lists storage file {f:?}, which is not in {}",
                    dir.display()
                ),
            ));
        }
        out.push(match storage_id {
            "mcap" => Storage::Mcap(p),
            "sqlite3" => Storage::Sqlite(p),
            other => {
                return Err(parse_err(
                    &meta,
                    format!("storage_identifier {other:?}: expected mcap or sqlite3"),
                ))
            }
        });
    }
    Ok(out)
}

pub(crate) fn ext_of(p: &Path) -> Option<String> {
    p.extension()
        .and_then(|e| e.to_str())
        .map(str::to_ascii_lowercase)
}

/// The topics of one storage file.
pub(crate) fn storage_topics(storage: &Storage) -> Result<Vec<RawTopic>> {
    match storage {
        Storage::Mcap(p) => mcap_topics(p),
        Storage::Sqlite(p) => sqlite_topics(p),
    }
}

/// Calls `visit(topic, encoding, data, record_ns)` for every message of a topic in `wanted`, in file order.
pub(crate) fn storage_visit(
    storage: &Storage,
    wanted: &BTreeMap<String, String>,
    visit: &mut MessageVisitor<'_>,
) -> Result<()> {
    match storage {
        Storage::Mcap(p) => mcap_visit(p, wanted, visit),
        Storage::Sqlite(p) => sqlite_visit(p, wanted, visit),
    }
}

fn message_encoding(path: &Path, topic: &str, enc: &str) -> Result<Encoding> {
    match enc {
        "cdr" => Ok(Encoding::Cdr),
        "ros1" => Ok(Encoding::Ros1),
        other => Err(parse_err(
            path,
            format!("topic {topic}: message encoding {other:?}, expected cdr (or ros1)"),
        )),
    }
}

// ---------------------------------------------------------------------------------------------------------------
// MCAP

fn mcap_err(path: &Path, e: &mcap::McapError) -> KinematicsError {
    parse_err(path, format!("not a readable MCAP file: {e}"))
}

/// The MCAP records the reader uses, parsed here from their bodies (every length checked against the body, so a
/// corrupt string length is an error rather than an allocation of its claimed size).
enum McapRecord<'a> {
    /// Schema id and name.
    Schema(u16, String),
    /// A channel.
    Channel(McapChannel),
    /// Channel id, log time, payload.
    Message(u16, u64, &'a [u8]),
    /// A chunk index.
    ChunkIndex(McapChunkIndex),
    /// Message count per channel.
    Statistics(BTreeMap<u16, u64>),
    Other,
}

#[derive(Debug, Clone)]
struct McapChannel {
    id: u16,
    schema_id: u16,
    topic: String,
    encoding: String,
}

#[derive(Debug, Clone)]
struct McapChunkIndex {
    chunk_start_offset: u64,
    chunk_length: u64,
    channels: Vec<u16>,
}

/// A little-endian cursor over one record body.
struct Body<'a>(&'a [u8]);

impl<'a> Body<'a> {
    fn take(&mut self, n: usize) -> Option<&'a [u8]> {
        if n > self.0.len() {
            return None;
        }
        let (a, b) = self.0.split_at(n);
        self.0 = b;
        Some(a)
    }
    fn u16(&mut self) -> Option<u16> {
        Some(u16::from_le_bytes(self.take(2)?.try_into().ok()?))
    }
    fn u32(&mut self) -> Option<u32> {
        Some(u32::from_le_bytes(self.take(4)?.try_into().ok()?))
    }
    fn u64(&mut self) -> Option<u64> {
        Some(u64::from_le_bytes(self.take(8)?.try_into().ok()?))
    }
    fn string(&mut self) -> Option<String> {
        let n = usize::try_from(self.u32()?).ok()?;
        Some(String::from_utf8_lossy(self.take(n)?).into_owned())
    }
    /// A map's bytes (u32 byte length, then the entries).
    fn map(&mut self) -> Option<Body<'a>> {
        let n = usize::try_from(self.u32()?).ok()?;
        Some(Body(self.take(n)?))
    }
}

fn parse_mcap_record(opcode: u8, body: &[u8]) -> Option<McapRecord<'_>> {
    let mut b = Body(body);
    Some(match opcode {
        0x03 => McapRecord::Schema(b.u16()?, b.string()?),
        0x04 => {
            let id = b.u16()?;
            let schema_id = b.u16()?;
            let topic = b.string()?;
            let encoding = b.string()?;
            McapRecord::Channel(McapChannel {
                id,
                schema_id,
                topic,
                encoding,
            })
        }
        0x05 => {
            let channel = b.u16()?;
            let _sequence = b.u32()?;
            let log_time = b.u64()?;
            let _publish_time = b.u64()?;
            McapRecord::Message(channel, log_time, b.0)
        }
        0x08 => {
            let _start = b.u64()?;
            let _end = b.u64()?;
            let chunk_start_offset = b.u64()?;
            let chunk_length = b.u64()?;
            let mut m = b.map()?;
            let mut channels = Vec::new();
            while !m.0.is_empty() {
                channels.push(m.u16()?);
                let _offset = m.u64()?;
            }
            McapRecord::ChunkIndex(McapChunkIndex {
                chunk_start_offset,
                chunk_length,
                channels,
            })
        }
        0x0B => {
            let _messages = b.u64()?;
            let _schemas = b.u16()?;
            for _ in 0..4 {
                b.u32()?;
            }
            let _start = b.u64()?;
            let _end = b.u64()?;
            let mut m = b.map()?;
            let mut counts = BTreeMap::new();
            while !m.0.is_empty() {
                let id = m.u16()?;
                counts.insert(id, m.u64()?);
            }
            McapRecord::Statistics(counts)
        }
        _ => McapRecord::Other,
    })
}

/// What an MCAP file's summary section says.
#[derive(Default)]
struct McapSummary {
    schemas: HashMap<u16, String>,
    channels: Vec<McapChannel>,
    chunk_indexes: Vec<McapChunkIndex>,
    counts: Option<BTreeMap<u16, u64>>,
}

/// The file's summary section (footer → summary start), when it has a readable one.
fn mcap_summary(path: &Path) -> Result<Option<McapSummary>> {
    const FOOTER: u64 = 1 + 8 + 8 + 8 + 4 + 8;
    let mut f = std::fs::File::open(path).map_err(|e| KinematicsError::io(path, e))?;
    let len = f
        .metadata()
        .map_err(|e| KinematicsError::io(path, e))?
        .len();
    if len < FOOTER + 8 {
        return Ok(None);
    }
    let mut tail = [0u8; FOOTER as usize];
    f.seek(SeekFrom::Start(len - FOOTER))
        .and_then(|_| f.read_exact(&mut tail))
        .map_err(|e| KinematicsError::io(path, e))?;
    let mut b = Body(&tail);
    let (Some(0x02), Some(20)) = (b.take(1).and_then(|o| o.first().copied()), b.u64()) else {
        return Ok(None);
    };
    let (Some(summary_start), Some(offsets_start)) = (b.u64(), b.u64()) else {
        return Ok(None);
    };
    if b.take(4).is_none() || b.0 != mcap::MAGIC {
        return Ok(None);
    }
    let footer_at = len - FOOTER;
    let end = if offsets_start != 0 {
        offsets_start
    } else {
        footer_at
    };
    if summary_start == 0 || summary_start > end || end > footer_at {
        return Ok(None);
    }
    let size = end - summary_start;
    if size > MAX_MCAP_RECORD_BYTES as u64 {
        return Ok(None);
    }
    let mut bytes = vec![0u8; size as usize];
    f.seek(SeekFrom::Start(summary_start))
        .and_then(|_| f.read_exact(&mut bytes))
        .map_err(|e| KinematicsError::io(path, e))?;
    let mut summary = McapSummary::default();
    let mut rest = Body(&bytes);
    while !rest.0.is_empty() {
        let (Some(op), Some(n)) = (rest.take(1).and_then(|o| o.first().copied()), rest.u64())
        else {
            return Ok(None);
        };
        let Some(body) = usize::try_from(n).ok().and_then(|n| rest.take(n)) else {
            return Ok(None);
        };
        match parse_mcap_record(op, body) {
            Some(McapRecord::Schema(id, name)) => {
                summary.schemas.insert(id, normalise_type(&name));
            }
            Some(McapRecord::Channel(c)) => summary.channels.push(c),
            Some(McapRecord::ChunkIndex(c)) => summary.chunk_indexes.push(c),
            Some(McapRecord::Statistics(c)) => summary.counts = Some(c),
            Some(_) => {}
            None => return Ok(None),
        }
    }
    Ok(Some(summary))
}

fn mcap_topics(path: &Path) -> Result<Vec<RawTopic>> {
    let mut by_topic: BTreeMap<String, RawTopic> = BTreeMap::new();
    if let Some(summary) = mcap_summary(path)? {
        if let Some(counts) = &summary.counts {
            if !summary.channels.is_empty() {
                for c in &summary.channels {
                    let ty = summary
                        .schemas
                        .get(&c.schema_id)
                        .cloned()
                        .unwrap_or_default();
                    add_topic(
                        &mut by_topic,
                        &c.topic,
                        &ty,
                        counts.get(&c.id).copied().unwrap_or(0),
                    );
                }
                return Ok(by_topic.into_values().collect());
            }
        }
    }
    // No statistics: count every message.
    let mut channels: HashMap<u16, String> = HashMap::new();
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let f = std::fs::File::open(path).map_err(|e| KinematicsError::io(path, e))?;
    stream_records(path, f, false, &mut |record| {
        match record {
            McapRecord::Schema(id, name) => {
                schemas.insert(id, normalise_type(&name));
            }
            McapRecord::Channel(c) => {
                let ty = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                add_topic(&mut by_topic, &c.topic, &ty, 0);
                channels.insert(c.id, c.topic);
            }
            McapRecord::Message(id, _, _) => {
                if let Some(topic) = channels.get(&id) {
                    if let Some(t) = by_topic.get_mut(topic) {
                        t.count += 1;
                    }
                }
            }
            _ => {}
        }
        Ok(())
    })?;
    Ok(by_topic.into_values().collect())
}

fn add_topic(by_topic: &mut BTreeMap<String, RawTopic>, topic: &str, ty: &str, n: u64) {
    let e = by_topic
        .entry(topic.to_string())
        .or_insert_with(|| RawTopic {
            topic: topic.to_string(),
            msg_type: ty.to_string(),
            count: 0,
        });
    e.count += n;
}

/// Streams the records of `source` (a whole file, or with `in_chunk` one chunk record's bytes) through `mcap`'s
/// linear reader: chunks are decompressed one at a time and their records handed over.
fn stream_records(
    path: &Path,
    mut source: impl Read,
    in_chunk: bool,
    visit: &mut dyn FnMut(McapRecord<'_>) -> Result<()>,
) -> Result<()> {
    let mut reader = LinearReader::new_with_options(
        LinearReaderOptions::default()
            .with_skip_start_magic(in_chunk)
            .with_skip_end_magic(in_chunk)
            .with_record_length_limit(MAX_MCAP_RECORD_BYTES),
    );
    loop {
        // mcap 0.26's reader can trip an arithmetic overflow on a corrupt chunk: contained, it is an error.
        let event = crate::guard::contain_panic(|| reader.next_event()).map_err(|m| {
            parse_err(
                path,
                format!("corrupt MCAP file (the MCAP reader failed: {m})"),
            )
        })?;
        let Some(event) = event else {
            break;
        };
        match event.map_err(|e| mcap_err(path, &e))? {
            LinearReadEvent::ReadRequest(n) => {
                let n = n.clamp(1, 1 << 20);
                let read = source
                    .read(reader.insert(n))
                    .map_err(|e| KinematicsError::io(path, e))?;
                reader.notify_read(read);
            }
            LinearReadEvent::Record { data, opcode } => {
                let record = parse_mcap_record(opcode, data).ok_or_else(|| {
                    parse_err(
                        path,
                        format!(
                            "corrupt MCAP file: a record (opcode 0x{opcode:02x}, {} bytes) is shorter than its fields",
                            data.len()
                        ),
                    )
                })?;
                visit(record)?;
            }
        }
    }
    Ok(())
}

fn mcap_visit(
    path: &Path,
    wanted: &BTreeMap<String, String>,
    visit: &mut MessageVisitor<'_>,
) -> Result<()> {
    let summary = mcap_summary(path)?;
    let indexed = summary
        .as_ref()
        .filter(|s| !s.chunk_indexes.is_empty() && !s.channels.is_empty());
    if let Some(summary) = indexed {
        let mut ids: HashMap<u16, (String, Encoding)> = HashMap::new();
        for c in &summary.channels {
            if let Some(expected) = wanted.get(&c.topic) {
                let ty = summary
                    .schemas
                    .get(&c.schema_id)
                    .cloned()
                    .unwrap_or_default();
                check_type(path, &c.topic, &ty, expected)?;
                ids.insert(
                    c.id,
                    (
                        c.topic.clone(),
                        message_encoding(path, &c.topic, &c.encoding)?,
                    ),
                );
            }
        }
        let mut chunks: Vec<&McapChunkIndex> = summary
            .chunk_indexes
            .iter()
            .filter(|c| c.channels.is_empty() || c.channels.iter().any(|id| ids.contains_key(id)))
            .collect();
        chunks.sort_by_key(|c| c.chunk_start_offset);
        let mut f = std::fs::File::open(path).map_err(|e| KinematicsError::io(path, e))?;
        let len = f
            .metadata()
            .map_err(|e| KinematicsError::io(path, e))?
            .len();
        for c in chunks {
            let end = c.chunk_start_offset.checked_add(c.chunk_length);
            if end.is_none_or(|e| e > len) {
                return Err(parse_err(
                    path,
                    format!(
                        "truncated or corrupt MCAP file: a chunk at byte {} of {} bytes ends past the file's {len} \
                         bytes",
                        c.chunk_start_offset, c.chunk_length
                    ),
                ));
            }
            f.seek(SeekFrom::Start(c.chunk_start_offset))
                .map_err(|e| KinematicsError::io(path, e))?;
            stream_records(path, (&mut f).take(c.chunk_length), true, &mut |record| {
                if let McapRecord::Message(id, log_time, data) = record {
                    if let Some((topic, enc)) = ids.get(&id) {
                        visit(topic, *enc, data, log_time)?;
                    }
                }
                Ok(())
            })?;
        }
        return Ok(());
    }
    // No usable summary: stream the whole file.
    let mut schemas: HashMap<u16, String> = HashMap::new();
    let mut ids: HashMap<u16, Option<(String, Encoding)>> = HashMap::new();
    let f = std::fs::File::open(path).map_err(|e| KinematicsError::io(path, e))?;
    stream_records(path, f, false, &mut |record| {
        match record {
            McapRecord::Schema(id, name) => {
                schemas.insert(id, normalise_type(&name));
            }
            McapRecord::Channel(c) => {
                let entry = match wanted.get(&c.topic) {
                    Some(expected) => {
                        let ty = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                        check_type(path, &c.topic, &ty, expected)?;
                        let enc = message_encoding(path, &c.topic, &c.encoding)?;
                        Some((c.topic, enc))
                    }
                    None => None,
                };
                ids.insert(c.id, entry);
            }
            McapRecord::Message(id, log_time, data) => {
                if let Some(Some((topic, enc))) = ids.get(&id) {
                    visit(topic, *enc, data, log_time)?;
                }
            }
            _ => {}
        }
        Ok(())
    })
}

pub(crate) fn check_type(path: &Path, topic: &str, found: &str, expected: &str) -> Result<()> {
    if found != expected {
        return Err(parse_err(
            path,
            format!("topic {topic} holds {found} messages, expected {expected}"),
        ));
    }
    Ok(())
}

// ---------------------------------------------------------------------------------------------------------------
// sqlite3

fn sqlite_open(path: &Path) -> Result<rusqlite::Connection> {
    let mut head = [0u8; 16];
    let mut f = std::fs::File::open(path).map_err(|e| KinematicsError::io(path, e))?;
    let n = f
        .read(&mut head)
        .map_err(|e| KinematicsError::io(path, e))?;
    if head.get(..n) != Some(b"SQLite format 3\0".as_slice()) {
        return Err(parse_err(
            path,
            "not an SQLite database (it does not start with \"SQLite format 3\"); expected a ROS 2 .db3 bag",
        ));
    }
    rusqlite::Connection::open_with_flags(
        path,
        rusqlite::OpenFlags::SQLITE_OPEN_READ_ONLY | rusqlite::OpenFlags::SQLITE_OPEN_NO_MUTEX,
    )
    .map_err(|e| sql_err(path, &e))
}

fn sql_err(path: &Path, e: &rusqlite::Error) -> KinematicsError {
    parse_err(path, format!("not a readable ROS 2 sqlite3 bag: {e}"))
}

/// (id, name, type, serialisation format) of every topic.
fn sqlite_topic_rows(
    path: &Path,
    db: &rusqlite::Connection,
) -> Result<Vec<(i64, String, String, String)>> {
    let mut stmt = db
        .prepare("SELECT id, name, type, serialization_format FROM topics ORDER BY id")
        .map_err(|e| sql_err(path, &e))?;
    let rows = stmt
        .query_map([], |r| Ok((r.get(0)?, r.get(1)?, r.get(2)?, r.get(3)?)))
        .map_err(|e| sql_err(path, &e))?;
    rows.collect::<std::result::Result<Vec<_>, _>>()
        .map_err(|e| sql_err(path, &e))
}

fn sqlite_topics(path: &Path) -> Result<Vec<RawTopic>> {
    let db = sqlite_open(path)?;
    let rows = sqlite_topic_rows(path, &db)?;
    let mut counts: HashMap<i64, u64> = HashMap::new();
    {
        let mut stmt = db
            .prepare("SELECT topic_id, COUNT(*) FROM messages GROUP BY topic_id")
            .map_err(|e| sql_err(path, &e))?;
        let mut q = stmt.query([]).map_err(|e| sql_err(path, &e))?;
        while let Some(r) = q.next().map_err(|e| sql_err(path, &e))? {
            let id: i64 = r.get(0).map_err(|e| sql_err(path, &e))?;
            let n: i64 = r.get(1).map_err(|e| sql_err(path, &e))?;
            counts.insert(id, u64::try_from(n).unwrap_or(0));
        }
    }
    let mut by_topic: BTreeMap<String, RawTopic> = BTreeMap::new();
    for (id, name, ty, _) in rows {
        add_topic(
            &mut by_topic,
            &name,
            &normalise_type(&ty),
            counts.get(&id).copied().unwrap_or(0),
        );
    }
    Ok(by_topic.into_values().collect())
}

fn sqlite_visit(
    path: &Path,
    wanted: &BTreeMap<String, String>,
    visit: &mut MessageVisitor<'_>,
) -> Result<()> {
    let db = sqlite_open(path)?;
    let mut ids: HashMap<i64, (String, Encoding)> = HashMap::new();
    for (id, name, ty, format) in sqlite_topic_rows(path, &db)? {
        if let Some(expected) = wanted.get(&name) {
            check_type(path, &name, &normalise_type(&ty), expected)?;
            ids.insert(id, (name.clone(), message_encoding(path, &name, &format)?));
        }
    }
    if ids.is_empty() {
        return Ok(());
    }
    let list: Vec<String> = ids.keys().map(|id| id.to_string()).collect();
    let sql = format!(
        "SELECT topic_id, timestamp, data FROM messages WHERE topic_id IN ({}) ORDER BY timestamp, id",
        list.join(",")
    );
    let mut stmt = db.prepare(&sql).map_err(|e| sql_err(path, &e))?;
    let mut q = stmt.query([]).map_err(|e| sql_err(path, &e))?;
    while let Some(r) = q.next().map_err(|e| sql_err(path, &e))? {
        let id: i64 = r.get(0).map_err(|e| sql_err(path, &e))?;
        let t: i64 = r.get(1).map_err(|e| sql_err(path, &e))?;
        let data = r.get_ref(2).map_err(|e| sql_err(path, &e))?;
        let bytes = data
            .as_blob()
            .map_err(|e| parse_err(path, format!("messages.data is not a blob: {e}")))?;
        let Some((topic, enc)) = ids.get(&id) else {
            continue;
        };
        let record_ns = u64::try_from(t).map_err(|_| {
            parse_err(
                path,
                format!("topic {topic}: negative record timestamp {t} ns"),
            )
        })?;
        visit(topic, *enc, bytes, record_ns)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn split_storage_files_without_metadata_come_in_their_numbered_order() {
        let dir = std::env::temp_dir().join(format!("kinseg-ros2-order-{}", std::process::id()));
        std::fs::create_dir_all(&dir).expect("temp dir");
        for name in [
            "run_10.mcap",
            "run_2.mcap",
            "run_0.mcap",
            "notes.txt",
            "run_1.db3",
        ] {
            std::fs::write(dir.join(name), b"").expect("temp file");
        }
        let names: Vec<String> = folder_storage(&dir)
            .expect("a bag folder")
            .iter()
            .map(|s| match s {
                Storage::Mcap(p) | Storage::Sqlite(p) => p
                    .file_name()
                    .expect("a file")
                    .to_string_lossy()
                    .into_owned(),
            })
            .collect();
        std::fs::remove_dir_all(&dir).expect("cleanup");
        assert_eq!(
            names,
            ["run_0.mcap", "run_1.db3", "run_2.mcap", "run_10.mcap"]
        );
    }
}
