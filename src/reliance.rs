//! How much each method that reads simulated masks relies on them: the method is tested again on the same test
//! frames with every mask blanked ([`MaskControl::Zero`]) and with every frame given another frame's mask of the
//! same video ([`MaskControl::Shuffled`], the negative control). A method that ignores its mask scores the same
//! under both; one that follows it loses, and loses at least as much with a wrong mask as with none.

use std::path::Path;

use kinseg_data::{ControlledMasks, MaskControl, SimMaskSource, SimulationFiles, Video};
use kinseg_metrics::{Report, Subset, Summary};
use serde::Serialize;

use crate::experiment::{
    Condition, Experiment, ExperimentError, Result, SimSourceFn, StageProgress,
};

/// The two controls, in report order.
pub const CONTROLS: [MaskControl; 2] = [MaskControl::Zero, MaskControl::Shuffled];

/// One cell: a method's overall score under a control and condition, and with the recorded masks.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RelianceRow {
    /// "zero mask" or "shuffled mask".
    pub control: &'static str,
    /// "clean" or "smoke".
    pub condition: &'static str,
    /// Method name.
    pub method: String,
    /// With the recorded masks (the main run), fractions.
    pub recorded: Summary,
    /// Under the control, fractions.
    pub controlled: Summary,
}

impl RelianceRow {
    /// What the control costs, in points of the median (%): recorded − controlled.
    pub fn cost_points(&self) -> f64 {
        100.0 * (self.recorded.median - self.controlled.median)
    }
}

/// The mask-reliance rows of every sim-mask method.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MaskReliance {
    /// The metric ("iou").
    pub metric: String,
    /// The methods tested (those that read masks), in report order.
    pub methods: Vec<String>,
    /// Cells.
    pub rows: Vec<RelianceRow>,
}

impl MaskReliance {
    /// Runs every method of `exp` that reads simulated masks again on `videos` under each of [`CONTROLS`] (the
    /// dataset's own mask files, [`SimulationFiles`], as in the main run whose reports are `base`).
    pub fn run<P: StageProgress + ?Sized>(
        exp: &mut Experiment,
        metric: &str,
        base: &[Report],
        dataset_root: &Path,
        videos: &[&Video],
        progress: &mut P,
    ) -> Result<Self> {
        let methods: Vec<String> = exp
            .methods
            .iter()
            .filter(|m| m.needs_sim_mask())
            .map(|m| m.name().to_string())
            .collect();
        let sources: Vec<(MaskControl, Box<SimSourceFn<'_>>)> = CONTROLS
            .iter()
            .map(|&control| {
                let f = move || -> Result<Box<dyn SimMaskSource>> {
                    Ok(Box::new(ControlledMasks {
                        inner: &SimulationFiles,
                        control,
                    }))
                };
                (control, Box::new(f) as Box<SimSourceFn<'_>>)
            })
            .collect();
        let runs: Vec<(String, &SimSourceFn<'_>)> = sources
            .iter()
            .map(|(c, f)| (c.as_str().to_string(), f.as_ref()))
            .collect();
        let reports = exp.rerun_sim_methods(metric, base, dataset_root, videos, &runs, progress)?;
        let main = base.iter().find(|r| r.metric() == metric).ok_or_else(|| {
            ExperimentError::Invalid(format!("internal: the {metric} report is missing"))
        })?;
        let mut rows = Vec::new();
        for (control, report) in CONTROLS.iter().zip(&reports) {
            for (cond, subset) in [
                (Condition::Clean, Subset::clean()),
                (Condition::Smoke, Subset::smoke()),
            ] {
                let idx = main.subset_indices(&subset);
                if idx.is_empty() {
                    continue;
                }
                for m in &methods {
                    let pick = |r: &Report| -> Result<Summary> {
                        let scores = r.scores(m).ok_or_else(|| {
                            ExperimentError::Invalid(format!("internal: no scores of {m}"))
                        })?;
                        let s: Vec<f64> = idx.iter().map(|&i| scores[i]).collect();
                        Ok(Summary::of(&s)?)
                    };
                    rows.push(RelianceRow {
                        control: control.as_str(),
                        condition: cond.as_str(),
                        method: m.clone(),
                        recorded: pick(main)?,
                        controlled: pick(report)?,
                    });
                }
            }
        }
        Ok(Self {
            metric: metric.to_string(),
            methods,
            rows,
        })
    }

    /// The cell of (`control`, `condition`, `method`).
    pub fn row(&self, control: MaskControl, condition: &str, method: &str) -> Option<&RelianceRow> {
        self.rows.iter().find(|r| {
            r.control == control.as_str() && r.condition == condition && r.method == method
        })
    }

    /// A Markdown table: per method and condition, the median (%) with the recorded masks and under each
    /// control, with what the control costs in points.
    pub fn to_markdown(&self) -> String {
        let mut out = String::from(
            "| method | condition | recorded masks | zero mask | shuffled mask |\n|---|---|---|---|---|\n",
        );
        for m in &self.methods {
            for cond in ["clean", "smoke"] {
                let cells: Vec<&RelianceRow> = CONTROLS
                    .iter()
                    .filter_map(|&c| self.row(c, cond, m))
                    .collect();
                let Some(first) = cells.first() else {
                    continue;
                };
                out.push_str(&format!(
                    "| {m} | {cond} | {:.2} |",
                    100.0 * first.recorded.median
                ));
                for r in &cells {
                    out.push_str(&format!(
                        " {:.2} ({:+.2}) |",
                        100.0 * r.controlled.median,
                        -r.cost_points()
                    ));
                }
                out.push('\n');
            }
        }
        out
    }
}
