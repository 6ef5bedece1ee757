//! The paper's text matrices: one arm per file, 7×N for a PSM (6 joints then the jaw) or 4×N for the ECM, rows
//! are joints and columns time steps. N×7 / N×4 files are accepted too; the layout is detected from the shape and
//! an ambiguous shape (e.g. 7×7, or 6×7 for a PSM) needs an explicit [`Layout`].
//!
//! Values are separated by whitespace and/or commas; blank lines and lines starting with `#` or `%` are skipped.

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
    let mut rows: Vec<Vec<Cell>> = Vec::new();
    let mut first_row_line = 0;
    for (i, raw) in text.lines().enumerate() {
        let line_no = i + 1;
        let line = raw.trim();
        if line.is_empty() || line.starts_with('#') || line.starts_with('%') {
            continue;
        }
        let mut cells = Vec::new();
        for (c, token) in line.split(',').flat_map(split_comma_field).enumerate() {
            let column = c + 1;
            let location = format!("{source}:{line_no}:{column}");
            let Some(token) = token else {
                return Err(KinematicsError::parse(
                    location,
                    "empty value between commas; expected a number",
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

/// The whitespace-separated tokens of one comma-separated field; `None` marks an empty field.
fn split_comma_field(part: &str) -> Vec<Option<&str>> {
    let tokens: Vec<Option<&str>> = part.split_whitespace().map(Some).collect();
    if tokens.is_empty() {
        vec![None]
    } else {
        tokens
    }
}
