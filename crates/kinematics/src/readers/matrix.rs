//! The paper's text matrices: one arm per file, 7×N for a PSM (6 joints then the jaw) or 4×N for the ECM, rows
//! are joints and columns time steps. N×7 / N×4 files are accepted too; the layout is detected from the shape and
//! an ambiguous shape (e.g. 7×7, or 6×7 for a PSM) needs an explicit [`Layout`].
//!
//! Values are separated by commas, semicolons, tabs or spaces — what the paper's files, MATLAB `writematrix` /
//! `csvwrite`, `dlmwrite` and `numpy.savetxt(…, delimiter=…)` write. The first value line decides: a `;` in it
//! makes `;` the separator of the file (with optional spaces around it; a `,` in a value is then an error, not a
//! decimal comma), else values are separated by commas and/or runs of whitespace. Blank lines and lines starting with `#` or `%` (numpy's and MATLAB's comment
//! characters) are skipped; a UTF-8 byte-order mark is accepted. A headerless `.csv` / `.tsv` file is such a matrix
//! ([`is_headerless_matrix`]); one with a header row is a CSV export ([`crate::readers::csv`]).

use std::path::Path;

use crate::error::{KinematicsError, Result};
use crate::source::{ArmKind, JointTrajectory, ValueOrigin};

/// How a matrix file is laid out.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// Rows are joints, columns are time steps (the paper's 7×N).
    JointsByRows,
    /// Rows are time steps, columns are joints (N×7).
    JointsByColumns,
}

impl std::str::FromStr for Layout {
    type Err = KinematicsError;

    fn from_str(s: &str) -> Result<Self> {
        match s {
            "joints-by-rows" | "rows" => Ok(Self::JointsByRows),
            "joints-by-columns" | "columns" => Ok(Self::JointsByColumns),
            other => Err(KinematicsError::invalid(
                "--layout",
                format!("unknown layout {other:?}; expected joints-by-rows or joints-by-columns"),
            )),
        }
    }
}

struct Cell {
    value: f64,
    origin: ValueOrigin,
}

/// Reads a matrix file for an arm of `kind`; `layout` forces the orientation.
pub fn read_matrix(path: &Path, kind: ArmKind, layout: Option<Layout>) -> Result<JointTrajectory> {
    let text = std::fs::read_to_string(path).map_err(|e| KinematicsError::io(path, e))?;
    parse_matrix(&text, &path.display().to_string(), kind, layout)
}

/// Parses matrix text; `source` names it in errors.
pub fn parse_matrix(
    text: &str,
    source: &str,
    kind: ArmKind,
    layout: Option<Layout>,
) -> Result<JointTrajectory> {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let delimiter = value_lines(text)
        .next()
        .map_or(Delimiter::CommaOrWhitespace, |(_, l)| Delimiter::of(l));
    let mut rows: Vec<Vec<Cell>> = Vec::new();
    let mut first_row_line = 0;
    for (line_no, line) in value_lines(text) {
        let mut cells = Vec::new();
        for (c, token) in delimiter.split(line).into_iter().enumerate() {
            let column = c + 1;
            let location = format!("{source}:{line_no}:{column}");
            let Some(token) = token else {
                return Err(KinematicsError::parse(
                    location,
                    format!(
                        "empty value between {}; expected a number",
                        delimiter.name()
                    ),
                ));
            };
            let value: f64 = token.parse().map_err(|_| {
                KinematicsError::parse(&location, format!("{token:?} is not a number"))
            })?;
            cells.push(Cell {
                value,
                origin: ValueOrigin {
                    line: u32::try_from(line_no).unwrap_or(u32::MAX),
                    column: u32::try_from(column).unwrap_or(u32::MAX),
                },
            });
        }
        if let Some(first) = rows.first() {
            if first.len() != cells.len() {
                return Err(KinematicsError::parse(
                    format!("{source}:{line_no}"),
                    format!(
                        "ragged matrix: this row has {} values but the first row (line {first_row_line}) has {}",
                        cells.len(),
                        first.len()
                    ),
                ));
            }
        } else {
            first_row_line = line_no;
        }
        rows.push(cells);
    }
    let expected = kind.accepted_counts();
    let Some(first) = rows.first() else {
        return Err(KinematicsError::parse(
            source,
            format!(
                "no values; expected a {}×N matrix of {kind} joint values (rows = joints, columns = time steps)",
                expected[expected.len() - 1]
            ),
        ));
    };
    let (n_rows, n_cols) = (rows.len(), first.len());
    let by_rows_ok = expected.contains(&n_rows);
    let by_cols_ok = expected.contains(&n_cols);
    let layout = match layout {
        Some(l) => {
            let fits = match l {
                Layout::JointsByRows => by_rows_ok,
                Layout::JointsByColumns => by_cols_ok,
            };
            if !fits {
                return Err(KinematicsError::Layout {
                    location: source.to_string(),
                    message: format!(
                        "a {n_rows}×{n_cols} matrix does not fit layout {l:?}: the {kind} needs {} joint values per \
                         time step",
                        kind.accepted_in_words()
                    ),
                });
            }
            l
        }
        None => match (by_rows_ok, by_cols_ok) {
            (true, false) => Layout::JointsByRows,
            (false, true) => Layout::JointsByColumns,
            (true, true) => {
                return Err(KinematicsError::Layout {
                    location: source.to_string(),
                    message: format!(
                        "a {n_rows}×{n_cols} matrix is ambiguous for the {kind} (both its rows and its columns could be \
                         joints); pass --layout joints-by-rows or --layout joints-by-columns"
                    ),
                })
            }
            (false, false) => {
                return Err(KinematicsError::Layout {
                    location: source.to_string(),
                    message: format!(
                        "a {n_rows}×{n_cols} matrix has neither {} rows (joints by rows) nor {} columns (joints by \
                         columns) for the {kind}",
                        kind.accepted_in_words(),
                        kind.accepted_in_words()
                    ),
                })
            }
        },
    };
    let (num_joints, steps) = match layout {
        Layout::JointsByRows => (n_rows, n_cols),
        Layout::JointsByColumns => (n_cols, n_rows),
    };
    let mut positions = Vec::with_capacity(num_joints * steps);
    let mut origins = Vec::with_capacity(num_joints * steps);
    let cell = |s: usize, j: usize| match layout {
        Layout::JointsByRows => &rows[j][s],
        Layout::JointsByColumns => &rows[s][j],
    };
    for cell in (0..steps)
        .flat_map(|s| (0..num_joints).map(move |j| (s, j)))
        .map(|(s, j)| cell(s, j))
    {
        positions.push(cell.value);
        origins.push(cell.origin);
    }
    Ok(JointTrajectory::new(kind, source, num_joints, positions, None)?.with_origins(origins))
}

/// The value lines of a matrix text with their 1-based line numbers: trimmed, without blank and comment lines.
fn value_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, raw)| (i + 1, raw.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#') && !l.starts_with('%'))
}

/// How the values of a line are separated.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Delimiter {
    /// `;`, with optional whitespace around it (a `,` then is no separator: it would be a decimal comma).
    Semicolon,
    /// `,` and/or runs of whitespace.
    CommaOrWhitespace,
}

impl Delimiter {
    /// The delimiter of a value line: `;` if it holds one, else commas and whitespace.
    fn of(line: &str) -> Self {
        if line.contains(';') {
            Self::Semicolon
        } else {
            Self::CommaOrWhitespace
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::Semicolon => "semicolons",
            Self::CommaOrWhitespace => "commas",
        }
    }

    /// The tokens of a line; `None` marks an empty field between two separators.
    fn split(self, line: &str) -> Vec<Option<&str>> {
        let sep = match self {
            Self::Semicolon => ';',
            Self::CommaOrWhitespace => ',',
        };
        line.split(sep).flat_map(split_comma_field).collect()
    }
}

/// Whether `text` is a headerless numeric matrix: its first value line (blank and `#` / `%` comment lines
/// skipped) splits, by its own delimiter, into numbers only. A first line starting with `%time` is `rostopic echo
/// -p`'s header row, not a comment: such a text is a CSV export.
pub fn is_headerless_matrix(text: &str) -> bool {
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    if text
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .is_some_and(|l| l.starts_with("%time"))
    {
        return false;
    }
    let Some((_, line)) = value_lines(text).next() else {
        return false;
    };
    let tokens = Delimiter::of(line).split(line);
    !tokens.is_empty()
        && tokens
            .iter()
            .all(|t| t.is_some_and(|t| t.parse::<f64>().is_ok()))
}

/// The whitespace-separated tokens of one comma-separated field; `None` marks an empty field.
fn split_comma_field(part: &str) -> Vec<Option<&str>> {
    let tokens: Vec<Option<&str>> = part.split_whitespace().map(Some).collect();
    if tokens.is_empty() {
        vec![None]
    } else {
        tokens
    }
}
