//! CSV exports of dVRK joint-state topics: one arm per file, a header row, one time step per row.
//!
//! # Columns
//! Joint columns are found in this order:
//! 1. **position columns** as `rostopic echo -p` writes them (`field.position0`, `field.position1`, …) or in the
//!    other common spellings (`position0`, `position_0`, `position[0]`, `position.0`, with any prefix such as
//!    `/PSM1/measured_js/`), ordered by their index (0- or 1-based, without gaps). When the file also has one name
//!    column per position (`field.name0`, …) whose first row names the arm's joints (`outer_yaw`, …), the joints
//!    are keyed by those names, as a bag reader keys them by `name[]`; every later row must carry the same names.
//!    Names that mean nothing to the reader (all of them) leave the positions in index order.
//! 2. otherwise **named joint columns**, matched case-insensitively against [`ArmKind::joint_names`] and their short
//!    forms (`yaw`, `pitch`, `insertion`, `roll`, `wrist_pitch`, `wrist_yaw`, `jaw`; ECM: the first four).
//!
//! A PSM file holds its 6 joints, optionally with the jaw as a 7th value; an ECM file 4 joints.
//!
//! A `.csv` file without a header row (numbers only, as MATLAB `csvwrite` or `numpy.savetxt` write) is a matrix,
//! not an export: [`crate::readers::read_trajectory`] sends it to [`crate::readers::matrix`].
//!
//! # Time
//! `field.header.stamp` (integer ns, the message's stamp; a zero stamp falls back on `%time` when present), `%time`
//! (integer ns, when `rostopic` received the message), or `time` / `time_s` / `timestamp` (seconds, decimal), in
//! this order of preference, become [`JointTrajectory::time_s`] in seconds as written (absolute epoch seconds for
//! ROS stamps). No time column: `time_s` is `None`.
//!
//! # Syntax
//! Comma-separated; double-quoted fields may hold commas, doubled quotes and line breaks; blank lines are skipped;
//! a UTF-8 byte-order mark and CRLF line ends are accepted. NaN and infinite joint values are kept as values (the
//! trajectory checks report them with their `file:line:column`); every other problem — ragged rows, an empty file,
//! a header without rows, missing columns, a cell that is not a number — is a [`KinematicsError::Parse`] naming the
//! file, line and column.

use std::path::Path;

use crate::error::{KinematicsError, Result};
use crate::readers::names;
use crate::source::{ArmKind, JointTrajectory, ValueOrigin};

/// Reads a CSV export of one arm's joint states.
pub fn read_csv(path: &Path, kind: ArmKind) -> Result<JointTrajectory> {
    let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))?;
    parse_csv(&text, &path.display().to_string(), kind)
}

/// Parses CSV text (see the module docs); `source` names it in errors and in the trajectory.
pub fn parse_csv(text: &str, source: &str, kind: ArmKind) -> Result<JointTrajectory> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let records = split_records(text, source)?;
    let Some((header, rows)) = records.split_first() else {
        return Err(KinematicsError::parse(
            format!("{source}:1:1"),
            format!(
                "empty file; expected a header row (e.g. `%time,field.position0,…` or `{}`) and one row per time step",
                kind.joint_names().join(",")
            ),
        ));
    };
    if header
        .fields
        .iter()
        .all(|f| !f.text.is_empty() && f.text.parse::<f64>().is_ok())
    {
        return Err(KinematicsError::parse(
            format!("{source}:{}:1", header.line),
            "the first row holds numbers, not column names: a CSV export needs a header row (for a bare matrix of \
             joint values use the matrix reader; readers::read_trajectory detects it)",
        ));
    }
    let columns = discover_columns(header, source, kind)?;
    if rows.is_empty() {
        return Err(KinematicsError::parse(
            format!("{source}:{}:1", header.line),
            "a header but no data rows; expected one row per time step",
        ));
    }
    let width = header.fields.len();
    let num_joints = columns.joints.len();
    let mut positions = Vec::with_capacity(rows.len() * num_joints);
    let mut origins = Vec::with_capacity(rows.len() * num_joints);
    let mut times = columns
        .time
        .as_ref()
        .map(|_| Vec::with_capacity(rows.len()));
    let mut order: Option<Vec<usize>> = None;
    for row in rows {
        if row.fields.len() != width {
            let column = row.fields.len().min(width) + 1;
            return Err(KinematicsError::parse(
                format!("{source}:{}:{column}", row.line),
                format!(
                    "ragged row: {} fields but the header (line {}) has {width}",
                    row.fields.len(),
                    header.line
                ),
            ));
        }
        let order = match &order {
            Some(o) => {
                if let Some(name_cols) = &columns.names {
                    check_same_names(row, rows.first(), name_cols, header, source)?;
                }
                o
            }
            None => order.insert(joint_order(row, &columns, source, kind)?),
        };
        for &j in order.iter() {
            let Some(&col) = columns.joints.get(j) else {
                continue;
            };
            let Some(field) = row.fields.get(col) else {
                continue;
            };
            positions.push(number(field, header, source)?);
            origins.push(field.origin());
        }
        if let (Some(times), Some(time)) = (times.as_mut(), columns.time.as_ref()) {
            times.push(time.seconds(row, header, source)?);
        }
    }
    Ok(JointTrajectory::new(kind, source, num_joints, positions, times)?.with_origins(origins))
}

/// One field of a record, with where it starts.
#[derive(Debug)]
struct Field {
    text: String,
    line: usize,
    column: usize,
}

impl Field {
    fn origin(&self) -> ValueOrigin {
        ValueOrigin {
            line: u32::try_from(self.line).unwrap_or(u32::MAX),
            column: u32::try_from(self.column).unwrap_or(u32::MAX),
        }
    }

    fn location(&self, source: &str) -> String {
        format!("{source}:{}:{}", self.line, self.column)
    }
}

/// One CSV record (a row), with the line it starts on.
#[derive(Debug)]
struct Record {
    line: usize,
    fields: Vec<Field>,
}

/// Splits CSV text into records. Unquoted fields are trimmed; quoted fields keep their content, `""` stands for a
/// quote and line breaks may appear inside. Blank lines are skipped.
fn split_records(text: &str, source: &str) -> Result<Vec<Record>> {
    let mut records = Vec::new();
    let mut fields: Vec<Field> = Vec::new();
    let mut field = String::new();
    let mut line = 1usize;
    let mut record_line = 1usize;
    let mut field_line = 1usize;
    let mut quoted = false; // the current field was quoted
    let mut in_quotes = false; // inside the quotes right now
    let mut quote_at = (1usize, 1usize);
    let mut chars = text.chars().peekable();

    fn end_field(fields: &mut Vec<Field>, field: &mut String, quoted: bool, line: usize) {
        let text = if quoted {
            std::mem::take(field)
        } else {
            field.trim().to_string()
        };
        field.clear();
        let column = fields.len() + 1;
        fields.push(Field { text, line, column });
    }

    while let Some(c) = chars.next() {
        if in_quotes {
            match c {
                '"' if chars.peek() == Some(&'"') => {
                    chars.next();
                    field.push('"');
                }
                '"' => in_quotes = false,
                '\n' => {
                    line += 1;
                    field.push('\n');
                }
                _ => field.push(c),
            }
            continue;
        }
        match c {
            ',' => {
                end_field(&mut fields, &mut field, quoted, field_line);
                quoted = false;
                field_line = line;
            }
            '\r' if chars.peek() == Some(&'\n') => {}
            '\n' => {
                let blank = fields.is_empty() && !quoted && field.trim().is_empty();
                if !blank {
                    end_field(&mut fields, &mut field, quoted, field_line);
                    records.push(Record {
                        line: record_line,
                        fields: std::mem::take(&mut fields),
                    });
                }
                field.clear();
                quoted = false;
                line += 1;
                record_line = line;
                field_line = line;
            }
            '"' if !quoted && field.trim().is_empty() => {
                field.clear();
                quoted = true;
                in_quotes = true;
                quote_at = (line, fields.len() + 1);
            }
            _ if quoted => {
                if !c.is_whitespace() {
                    return Err(KinematicsError::parse(
                        format!("{source}:{line}:{}", fields.len() + 1),
                        format!("{c:?} after the closing quote of a quoted field; expected a comma or a line end"),
                    ));
                }
            }
            _ => field.push(c),
        }
    }
    if in_quotes {
        return Err(KinematicsError::parse(
            format!("{source}:{}:{}", quote_at.0, quote_at.1),
            "a quoted field is never closed (missing '\"')",
        ));
    }
    if !(fields.is_empty() && !quoted && field.trim().is_empty()) {
        end_field(&mut fields, &mut field, quoted, field_line);
        records.push(Record {
            line: record_line,
            fields,
        });
    }
    Ok(records)
}

/// How a time column is written.
#[derive(Debug, Clone, Copy, PartialEq)]
enum TimeUnit {
    /// Integer nanoseconds.
    Nanoseconds,
    /// Decimal seconds.
    Seconds,
}

/// The time column(s) of a file.
#[derive(Debug)]
struct TimeColumns {
    /// The preferred column.
    main: (usize, TimeUnit),
    /// Used where the preferred column holds 0 (a zero `field.header.stamp`).
    fallback: Option<(usize, TimeUnit)>,
}

impl TimeColumns {
    fn seconds(&self, row: &Record, header: &Record, source: &str) -> Result<f64> {
        let t = self.read(self.main, row, header, source)?;
        match (t, self.fallback) {
            (Some(0.0), Some(fallback)) => {
                Ok(self.read(fallback, row, header, source)?.unwrap_or(0.0))
            }
            (Some(t), _) => Ok(t),
            (None, _) => Ok(f64::NAN),
        }
    }

    fn read(
        &self,
        (col, unit): (usize, TimeUnit),
        row: &Record,
        header: &Record,
        source: &str,
    ) -> Result<Option<f64>> {
        let Some(field) = row.fields.get(col) else {
            return Ok(None);
        };
        let name = header.fields.get(col).map_or("", |f| f.text.as_str());
        let text = field.text.trim();
        if text.is_empty() {
            return Err(KinematicsError::parse(
                field.location(source),
                format!("empty cell in time column {name:?}; expected a time"),
            ));
        }
        match unit {
            TimeUnit::Nanoseconds => {
                let ns: u64 = text.parse().map_err(|_| {
                    KinematicsError::parse(
                        field.location(source),
                        format!("{text:?} in time column {name:?} is not an integer number of nanoseconds"),
                    )
                })?;
                Ok(Some(ns_to_seconds(ns)))
            }
            TimeUnit::Seconds => {
                let s: f64 = text.parse().map_err(|_| {
                    KinematicsError::parse(
                        field.location(source),
                        format!("{text:?} in time column {name:?} is not a number of seconds"),
                    )
                })?;
                if !s.is_finite() {
                    return Err(KinematicsError::parse(
                        field.location(source),
                        format!("time {text:?} in column {name:?} is not finite"),
                    ));
                }
                Ok(Some(s))
            }
        }
    }
}

/// Nanoseconds to seconds without losing the sub-second part to rounding of a large integer.
pub(crate) fn ns_to_seconds(ns: u64) -> f64 {
    (ns / 1_000_000_000) as f64 + (ns % 1_000_000_000) as f64 * 1e-9
}

/// Where the joint values and the time are.
#[derive(Debug)]
struct Columns {
    /// Field index of each value, in file order (position index or dVRK order for named columns).
    joints: Vec<usize>,
    /// Name columns matching the position columns one to one, when present.
    names: Option<Vec<usize>>,
    time: Option<TimeColumns>,
}

fn discover_columns(header: &Record, source: &str, kind: ArmKind) -> Result<Columns> {
    let lower: Vec<String> = header
        .fields
        .iter()
        .map(|f| f.text.trim().to_ascii_lowercase())
        .collect();
    let time = time_columns(&lower);
    let positions = indexed_columns(&lower, "position");
    if !positions.is_empty() {
        let joints = contiguous(&positions, header, source, "position")?;
        let count = joints.len();
        if !kind.accepted_counts().contains(&count) {
            let first = joints.first().and_then(|&c| header.fields.get(c));
            return Err(KinematicsError::JointCount {
                location: first.map_or_else(|| source.to_string(), |f| f.location(source)),
                arm: kind.to_string(),
                expected: kind.accepted_in_words().into(),
                got: count,
            });
        }
        let name_cols = indexed_columns(&lower, "name");
        let names = contiguous(&name_cols, header, source, "name")
            .ok()
            .filter(|n| n.len() == count);
        return Ok(Columns {
            joints,
            names,
            time,
        });
    }
    // Named joint columns.
    let short = names::short_names(kind);
    let mut found: Vec<Option<usize>> = vec![None; short.len()];
    for (col, f) in header.fields.iter().enumerate() {
        let name = f.text.trim();
        let name = strip_field_prefix(name);
        if let Some(j) = names::joint_index(kind, name) {
            if let Some(slot) = found.get_mut(j) {
                if let Some(prev) = *slot {
                    return Err(KinematicsError::parse(
                        f.location(source),
                        format!(
                            "column {:?} names joint {} ({}) again (first in column {})",
                            f.text,
                            j + 1,
                            kind.joint_names().get(j).copied().unwrap_or("?"),
                            prev + 1
                        ),
                    ));
                }
                *slot = Some(col);
            }
        }
    }
    let required = names::required_joints(kind);
    let missing: Vec<&str> = (0..required)
        .filter(|&j| found.get(j).is_some_and(Option::is_none))
        .filter_map(|j| kind.joint_names().get(j).copied())
        .collect();
    if found.iter().all(Option::is_none) {
        return Err(KinematicsError::parse(
            format!("{source}:{}:1", header.line),
            format!(
                "no joint columns: expected position columns (field.position0, field.position1, …) or columns named \
                 after the {kind} joints ({}); the header has {}",
                kind.joint_names().join(", "),
                header_list(header)
            ),
        ));
    }
    if !missing.is_empty() {
        return Err(KinematicsError::parse(
            format!("{source}:{}:1", header.line),
            format!(
                "missing columns for the {kind} joints {}; the header has {}",
                missing.join(", "),
                header_list(header)
            ),
        ));
    }
    // All required joints are there, so this keeps them and the PSM's jaw when present.
    let joints: Vec<usize> = found.iter().map_while(|c| *c).collect();
    Ok(Columns {
        joints,
        names: None,
        time,
    })
}

fn header_list(header: &Record) -> String {
    let names: Vec<String> = header
        .fields
        .iter()
        .map(|f| format!("{:?}", f.text))
        .collect();
    if names.is_empty() {
        "no columns".into()
    } else {
        names.join(", ")
    }
}

fn strip_field_prefix(name: &str) -> &str {
    let lower_starts = name.len() >= 6
        && name
            .get(..6)
            .is_some_and(|p| p.eq_ignore_ascii_case("field."));
    if lower_starts {
        name.get(6..).unwrap_or(name)
    } else {
        name
    }
}

fn time_columns(lower: &[String]) -> Option<TimeColumns> {
    let find = |names: &[&str]| lower.iter().position(|h| names.contains(&h.as_str()));
    let stamp = find(&["field.header.stamp", "header.stamp"]).map(|c| (c, TimeUnit::Nanoseconds));
    let received = find(&["%time"]).map(|c| (c, TimeUnit::Nanoseconds));
    let seconds = find(&["time", "time_s", "timestamp"]).map(|c| (c, TimeUnit::Seconds));
    match (stamp, received, seconds) {
        (Some(s), fallback, _) => Some(TimeColumns { main: s, fallback }),
        (None, Some(r), _) => Some(TimeColumns {
            main: r,
            fallback: None,
        }),
        (None, None, Some(s)) => Some(TimeColumns {
            main: s,
            fallback: None,
        }),
        (None, None, None) => None,
    }
}

/// Columns named `<anything><sep>?<word><sep>?<index>` (`field.position0`, `position_0`, `position[0]`,
/// `position.0`): (index, field index).
fn indexed_columns(lower: &[String], word: &str) -> Vec<(usize, usize)> {
    lower
        .iter()
        .enumerate()
        .filter_map(|(col, h)| Some((indexed_name(h, word)?, col)))
        .collect()
}

fn indexed_name(h: &str, word: &str) -> Option<usize> {
    let (rest, index) = if let Some(inner) = h.strip_suffix(']') {
        let open = inner.rfind('[')?;
        (inner.get(..open)?, inner.get(open + 1..)?)
    } else {
        let digits_start = h.trim_end_matches(|c: char| c.is_ascii_digit()).len();
        let rest = h.get(..digits_start)?;
        let rest = rest
            .strip_suffix('_')
            .or_else(|| rest.strip_suffix('.'))
            .unwrap_or(rest);
        (rest, h.get(digits_start..)?)
    };
    if index.is_empty() || !index.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    let prefix = rest.strip_suffix(word)?;
    if !(prefix.is_empty() || prefix.ends_with(['.', '/', '_', ':', ' '])) {
        return None;
    }
    index.parse().ok()
}

/// The field indices of indexed columns sorted by index; the indices must run 0..n or 1..=n without gaps or
/// repeats.
fn contiguous(
    cols: &[(usize, usize)],
    header: &Record,
    source: &str,
    word: &str,
) -> Result<Vec<usize>> {
    let mut sorted = cols.to_vec();
    sorted.sort_unstable();
    let start = sorted.first().map_or(0, |&(i, _)| i);
    let location = |col: usize| {
        header
            .fields
            .get(col)
            .map_or_else(|| source.to_string(), |f| f.location(source))
    };
    if start > 1 {
        return Err(KinematicsError::parse(
            location(sorted.first().map_or(0, |&(_, c)| c)),
            format!("missing column {word}0: the {word} columns start at index {start}"),
        ));
    }
    for pair in sorted.windows(2) {
        let &[(a, _), (b, col_b)] = pair else {
            continue;
        };
        if a == b {
            return Err(KinematicsError::parse(
                location(col_b),
                format!("a second {word} column with index {b}"),
            ));
        }
        if b != a + 1 {
            return Err(KinematicsError::parse(
                location(col_b),
                format!(
                    "missing column {word}{}: the {word} columns jump from index {a} to {b}",
                    a + 1
                ),
            ));
        }
    }
    Ok(sorted.into_iter().map(|(_, c)| c).collect())
}

/// The order in which the position columns give the joints in dVRK order: by `name` columns when the first data
/// row names the joints, else as indexed.
fn joint_order(row: &Record, columns: &Columns, source: &str, kind: ArmKind) -> Result<Vec<usize>> {
    let n = columns.joints.len();
    let identity: Vec<usize> = (0..n).collect();
    let Some(name_cols) = &columns.names else {
        return Ok(identity);
    };
    let cells: Vec<&Field> = name_cols
        .iter()
        .filter_map(|&c| row.fields.get(c))
        .collect();
    let mapped: Vec<Option<usize>> = cells
        .iter()
        .map(|f| names::joint_index(kind, &f.text))
        .collect();
    if mapped.iter().all(Option::is_none) {
        return Ok(identity);
    }
    let all_names = cells
        .iter()
        .map(|c| format!("{:?}", c.text))
        .collect::<Vec<_>>()
        .join(", ");
    // order[k] = which position column holds dVRK joint k.
    let mut order: Vec<Option<usize>> = vec![None; n];
    for (p, (m, cell)) in mapped.iter().zip(&cells).enumerate() {
        let Some(j) = m else {
            return Err(KinematicsError::parse(
                cell.location(source),
                format!(
                    "joint name {:?} is not a {kind} joint (expected {}); this row names {all_names}",
                    cell.text,
                    kind.joint_names().join(", ")
                ),
            ));
        };
        match order.get_mut(*j) {
            Some(slot @ None) => *slot = Some(p),
            _ => {
                return Err(KinematicsError::parse(
                    cell.location(source),
                    format!("joint name {:?} repeats or does not fit {n} joints; this row names {all_names}", cell.text),
                ))
            }
        }
    }
    let order: Vec<usize> = order.into_iter().map_while(|o| o).collect();
    if order.len() != n {
        return Err(KinematicsError::parse(
            format!("{source}:{}", row.line),
            format!(
                "the name columns do not name the {kind} joints {}",
                kind.joint_names()
                    .iter()
                    .take(n)
                    .copied()
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        ));
    }
    Ok(order)
}

fn check_same_names(
    row: &Record,
    first: Option<&Record>,
    name_cols: &[usize],
    header: &Record,
    source: &str,
) -> Result<()> {
    let Some(first) = first else {
        return Ok(());
    };
    for &c in name_cols {
        if let (Some(a), Some(b)) = (first.fields.get(c), row.fields.get(c)) {
            if a.text != b.text {
                let name = header.fields.get(c).map_or("", |f| f.text.as_str());
                return Err(KinematicsError::parse(
                    b.location(source),
                    format!(
                        "joint names change: {name} is {:?} here but {:?} in the first row (line {}); one file must \
                         keep one joint order",
                        b.text, a.text, first.line
                    ),
                ));
            }
        }
    }
    Ok(())
}

fn number(field: &Field, header: &Record, source: &str) -> Result<f64> {
    let name = header
        .fields
        .get(field.column.saturating_sub(1))
        .map_or("", |f| f.text.as_str());
    let text = field.text.trim();
    if text.is_empty() {
        return Err(KinematicsError::parse(
            field.location(source),
            format!("empty cell in column {name:?}; expected a number"),
        ));
    }
    text.parse().map_err(|_| {
        KinematicsError::parse(
            field.location(source),
            format!("{text:?} in column {name:?} is not a number"),
        )
    })
}
