//! Tables of per-frame scores in the layout of the paper's Table 1: rows are test videos plus "overall",
//! one column per method holding "median / IQR" in %, one section per subset (no smoke, smoke, occluded
//! frames), and the paired Wilcoxon test of every method against a reference method. Rendered as Markdown,
//! CSV and JSON.
//!
//! Build a [`Report`] from the frames (video, frame, subset flags) and one score vector per method aligned
//! with those frames, then ask it for a [`Table`] over some [`Subset`]s.

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use crate::error::{MetricsError, Result};
use crate::io::natural_cmp;
use crate::stats::{check_finite, Summary};
use crate::wilcoxon::{wilcoxon, Wilcoxon};

/// Label of the row that pools all videos of a section.
pub const OVERALL: &str = "overall";

/// One test frame and the subsets it belongs to.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct FrameInfo {
    /// Test video the frame belongs to.
    pub video: String,
    /// Frame name within the video (file stem).
    pub frame: String,
    /// Whether the frame has simulated smoke.
    pub smoke: bool,
    /// Whether tools overlap or are cut by the image border (SPEC §6).
    pub occluded: bool,
}

impl FrameInfo {
    /// A clean, unoccluded frame.
    pub fn new(video: impl Into<String>, frame: impl Into<String>) -> Self {
        Self {
            video: video.into(),
            frame: frame.into(),
            smoke: false,
            occluded: false,
        }
    }

    /// Sets the smoke flag.
    pub fn with_smoke(mut self, smoke: bool) -> Self {
        self.smoke = smoke;
        self
    }

    /// Sets the occlusion flag.
    pub fn with_occluded(mut self, occluded: bool) -> Self {
        self.occluded = occluded;
        self
    }
}

/// A filter on frames: `None` for a flag means "either".
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Subset {
    /// Section heading.
    pub label: String,
    /// Required smoke flag.
    pub smoke: Option<bool>,
    /// Required occlusion flag.
    pub occluded: Option<bool>,
}

impl Subset {
    /// Every frame.
    pub fn all() -> Self {
        Self::new("all frames", None, None)
    }
    /// Frames without smoke.
    pub fn clean() -> Self {
        Self::new("no smoke", Some(false), None)
    }
    /// Frames with smoke.
    pub fn smoke() -> Self {
        Self::new("smoke", Some(true), None)
    }
    /// Occluded frames, with or without smoke.
    pub fn occluded() -> Self {
        Self::new("occluded frames", None, Some(true))
    }
    /// A custom subset.
    pub fn new(label: impl Into<String>, smoke: Option<bool>, occluded: Option<bool>) -> Self {
        Self {
            label: label.into(),
            smoke,
            occluded,
        }
    }
    /// The sections of the paper's Table 1: no smoke, smoke, occluded frames.
    pub fn paper() -> Vec<Self> {
        vec![Self::clean(), Self::smoke(), Self::occluded()]
    }
    /// Whether a frame belongs to the subset.
    pub fn contains(&self, f: &FrameInfo) -> bool {
        self.smoke.is_none_or(|s| s == f.smoke) && self.occluded.is_none_or(|o| o == f.occluded)
    }
}

/// Per-frame scores of several methods on the same frames, with an optional reference method for the
/// paired tests.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    metric: String,
    frames: Vec<FrameInfo>,
    methods: Vec<(String, Vec<f64>)>,
    reference: Option<usize>,
}

/// A group of frames of one subset: one video, or all videos ("overall").
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Group {
    /// Video name or [`OVERALL`].
    pub label: String,
    /// Indices into [`Report::frames`], in frame order.
    pub frames: Vec<usize>,
}

impl Report {
    /// An empty report of `metric` (display name, e.g. "IoU") on `frames`.
    pub fn new(metric: impl Into<String>, frames: Vec<FrameInfo>) -> Self {
        Self {
            metric: metric.into(),
            frames,
            methods: Vec::new(),
            reference: None,
        }
    }

    /// Adds a method's per-frame scores, aligned with the frames. Columns appear in the order added.
    pub fn add_method(&mut self, name: impl Into<String>, scores: Vec<f64>) -> Result<&mut Self> {
        let name = name.into();
        if self.methods.iter().any(|(n, _)| *n == name) {
            return Err(MetricsError::DuplicateMethod(name));
        }
        if scores.len() != self.frames.len() {
            return Err(MetricsError::LengthMismatch {
                what: format!("scores of {name:?} vs frames"),
                left: scores.len(),
                right: self.frames.len(),
            });
        }
        check_finite(&scores, &format!("scores of {name:?}"))?;
        self.methods.push((name, scores));
        Ok(self)
    }

    /// Chooses the method every other one is tested against.
    pub fn set_reference(&mut self, name: &str) -> Result<&mut Self> {
        let i = self
            .methods
            .iter()
            .position(|(n, _)| n == name)
            .ok_or_else(|| MetricsError::UnknownMethod(name.into()))?;
        self.reference = Some(i);
        Ok(self)
    }

    /// The metric's display name.
    pub fn metric(&self) -> &str {
        &self.metric
    }

    /// The frames, in the order the scores follow.
    pub fn frames(&self) -> &[FrameInfo] {
        &self.frames
    }

    /// Method names in column order.
    pub fn method_names(&self) -> Vec<&str> {
        self.methods.iter().map(|(n, _)| n.as_str()).collect()
    }

    /// A method's per-frame scores.
    pub fn scores(&self, method: &str) -> Option<&[f64]> {
        self.methods
            .iter()
            .find(|(n, _)| n == method)
            .map(|(_, s)| s.as_slice())
    }

    /// The reference method, if one was set.
    pub fn reference(&self) -> Option<&str> {
        self.reference.map(|i| self.methods[i].0.as_str())
    }

    /// Indices into [`Report::frames`] of the frames in `subset`, in frame order.
    pub fn subset_indices(&self, subset: &Subset) -> Vec<usize> {
        self.frames
            .iter()
            .enumerate()
            .filter(|(_, f)| subset.contains(f))
            .map(|(i, _)| i)
            .collect()
    }

    /// The frames of `subset` grouped by video (natural order of names), followed by the "overall" group;
    /// empty when no frame is in the subset.
    pub fn groups(&self, subset: &Subset) -> Vec<Group> {
        let mut videos: Vec<&str> = Vec::new();
        let mut members: Vec<Vec<usize>> = Vec::new();
        let mut all = Vec::new();
        for (i, f) in self.frames.iter().enumerate() {
            if !subset.contains(f) {
                continue;
            }
            all.push(i);
            match videos.iter().position(|v| *v == f.video) {
                Some(k) => members[k].push(i),
                None => {
                    videos.push(&f.video);
                    members.push(vec![i]);
                }
            }
        }
        if all.is_empty() {
            return Vec::new();
        }
        let mut groups: Vec<Group> = videos
            .into_iter()
            .zip(members)
            .map(|(v, frames)| Group {
                label: v.to_string(),
                frames,
            })
            .collect();
        groups.sort_by(|a, b| natural_cmp(&a.label, &b.label));
        groups.push(Group {
            label: OVERALL.into(),
            frames: all,
        });
        groups
    }

    /// The scores of `method` (by column index) on a group's frames.
    pub(crate) fn group_scores(&self, method: usize, group: &Group) -> Vec<f64> {
        let s = &self.methods[method].1;
        group.frames.iter().map(|&i| s[i]).collect()
    }

    /// The table over `subsets`, one section each; subsets without frames are left out.
    pub fn table(&self, subsets: &[Subset]) -> Result<Table> {
        let mut sections = Vec::new();
        for subset in subsets {
            let groups = self.groups(subset);
            if groups.is_empty() {
                continue;
            }
            let mut rows = Vec::with_capacity(groups.len());
            for g in &groups {
                let reference = self.reference.map(|r| (r, self.group_scores(r, g)));
                let mut cells = Vec::with_capacity(self.methods.len());
                for (m, (name, _)) in self.methods.iter().enumerate() {
                    let scores = self.group_scores(m, g);
                    let summary = Summary::of(&scores)?;
                    let vs_reference = match &reference {
                        Some((r, ref_scores)) if *r != m => Some(wilcoxon(&scores, ref_scores)?),
                        _ => None,
                    };
                    cells.push(Cell {
                        method: name.clone(),
                        summary,
                        vs_reference,
                    });
                }
                rows.push(Row {
                    label: g.label.clone(),
                    n: g.frames.len(),
                    cells,
                });
            }
            sections.push(Section {
                label: subset.label.clone(),
                rows,
            });
        }
        Ok(Table {
            metric: self.metric.clone(),
            methods: self.methods.iter().map(|(n, _)| n.clone()).collect(),
            reference: self.reference().map(str::to_string),
            sections,
        })
    }
}

/// A rendered-ready table: sections of rows of per-method cells.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table {
    /// Metric display name.
    pub metric: String,
    /// Method names in column order.
    pub methods: Vec<String>,
    /// The method the others are tested against.
    pub reference: Option<String>,
    /// One section per non-empty subset.
    pub sections: Vec<Section>,
}

/// One subset of the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Section {
    /// Subset label ("no smoke", …).
    pub label: String,
    /// One row per video, then "overall".
    pub rows: Vec<Row>,
}

/// One video (or "overall") of a section.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// Video name or "overall".
    pub label: String,
    /// Number of frames.
    pub n: usize,
    /// One cell per method, in column order.
    pub cells: Vec<Cell>,
}

/// One method's scores in one row.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// Method name.
    pub method: String,
    /// Median, IQR, … of the per-frame scores.
    pub summary: Summary,
    /// Paired Wilcoxon test against the reference method (absent for the reference itself, or when no
    /// reference is set).
    pub vs_reference: Option<Wilcoxon>,
}

/// A p-value as printed in tables: three decimals down to 0.001, then one-digit scientific; "n/a" for NaN.
pub fn format_p(p: f64) -> String {
    if p.is_nan() {
        "n/a".into()
    } else if p >= 0.001 {
        format!("{p:.3}")
    } else {
        format!("{p:.1e}")
    }
}

/// A score as a table cell: "median / IQR" in % with two decimals.
pub fn format_median_iqr(s: &Summary) -> String {
    format!("{:.2} / {:.2}", s.median * 100.0, s.iqr * 100.0)
}

impl Table {
    fn tested(&self) -> Vec<usize> {
        match &self.reference {
            Some(r) => (0..self.methods.len())
                .filter(|&m| self.methods[m] != *r)
                .collect(),
            None => Vec::new(),
        }
    }

    /// GitHub-flavoured Markdown: one `###` heading and one table per section, then a note on the cells.
    pub fn to_markdown(&self) -> String {
        let tested = self.tested();
        let mut out = String::new();
        for section in &self.sections {
            let _ = writeln!(out, "### {} (%): {}\n", self.metric, section.label);
            let mut header = vec!["video".to_string(), "n".to_string()];
            header.extend(self.methods.iter().map(|m| md_escape(m)));
            if let Some(r) = &self.reference {
                header.extend(
                    tested
                        .iter()
                        .map(|&m| format!("p {} vs {}", md_escape(&self.methods[m]), md_escape(r))),
                );
            }
            let _ = writeln!(out, "| {} |", header.join(" | "));
            let mut align = vec![":---", "---:"];
            align.extend(std::iter::repeat_n("---:", header.len() - 2));
            let _ = writeln!(out, "|{}|", align.join("|"));
            for row in &section.rows {
                let mut cells = vec![md_escape(&row.label), row.n.to_string()];
                cells.extend(row.cells.iter().map(|c| format_median_iqr(&c.summary)));
                for &m in &tested {
                    cells.push(
                        row.cells[m]
                            .vs_reference
                            .map_or_else(|| "n/a".to_string(), |w| format_p(w.p_value)),
                    );
                }
                let _ = writeln!(out, "| {} |", cells.join(" | "));
            }
            out.push('\n');
        }
        let _ = write!(
            out,
            "Cells: median / IQR (Q3 − Q1, numpy linear quantiles) of per-frame {} in %.",
            self.metric
        );
        if let Some(r) = &self.reference {
            let _ = write!(
                out,
                " p: two-sided Wilcoxon signed-rank test of paired per-frame scores against {} \
                 (scipy.stats.wilcoxon defaults).",
                md_escape(r)
            );
        }
        out.push('\n');
        out
    }

    /// Long-format CSV, one line per (section, row, method), scores as fractions at full precision.
    pub fn to_csv(&self) -> String {
        let mut out = String::from(
            "metric,section,video,method,n,mean,std,median,q1,q3,iqr,reference,statistic,p_value,test\n",
        );
        for section in &self.sections {
            for row in &section.rows {
                for cell in &row.cells {
                    let s = &cell.summary;
                    let (reference, statistic, p, test) =
                        match (&self.reference, &cell.vs_reference) {
                            (Some(r), Some(w)) => (
                                r.as_str(),
                                csv_num(w.statistic),
                                csv_num(w.p_value),
                                serde_json::to_value(w.method)
                                    .ok()
                                    .and_then(|v| v.as_str().map(str::to_string))
                                    .unwrap_or_default(),
                            ),
                            _ => ("", String::new(), String::new(), String::new()),
                        };
                    let fields = [
                        csv_field(&self.metric),
                        csv_field(&section.label),
                        csv_field(&row.label),
                        csv_field(&cell.method),
                        s.n.to_string(),
                        csv_num(s.mean),
                        csv_num(s.std),
                        csv_num(s.median),
                        csv_num(s.q1),
                        csv_num(s.q3),
                        csv_num(s.iqr),
                        csv_field(reference),
                        statistic,
                        p,
                        test,
                    ];
                    out.push_str(&fields.join(","));
                    out.push('\n');
                }
            }
        }
        out
    }

    /// Pretty-printed JSON of the whole table (NaN p-values as `null`).
    pub fn to_json(&self) -> Result<String> {
        Ok(serde_json::to_string_pretty(self)?)
    }
}

fn csv_num(x: f64) -> String {
    if x.is_nan() {
        String::new()
    } else {
        format!("{x}")
    }
}

fn csv_field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

fn md_escape(s: &str) -> String {
    s.replace('|', "\\|")
}
