//! The report writers of a comparison: figures, the noise study's table and plot, `report.csv`, `report.json`,
//! `summary.json` ([`crate::summary`]) and, last, `report.md` (its presence marks a finished run), each written atomically.

use std::path::Path;
use std::time::Instant;

use kinseg_metrics::write_atomic;
use serde_json::json;

use crate::comparison::{report_csv, write_figures, ComparisonError, ComparisonOutcome, Result};
use crate::provenance::Provenance;
use crate::report_md::markdown;
use crate::summary::{summary_json, SeedSummary};
use crate::verdict::{verdict, Verdict, VerdictSpec};

/// Writes the report of `result` into `out_dir`: figures, the noise study's table and plot, `report.csv`,
/// `report.json` and, last (its presence marks a finished run), `report.md`. The time taken is recorded as
/// "report", then the run's "total". Returns the verdict on `spec`'s ordering.
pub fn write_report(
    out_dir: &Path,
    result: &mut ComparisonOutcome,
    provenance: &Provenance,
    spec: &VerdictSpec,
) -> Result<Verdict> {
    let t = Instant::now();
    let iou = result
        .outcome
        .report("iou")
        .ok_or_else(|| ComparisonError::Invalid("internal: the IoU report is missing".into()))?;
    write_figures(out_dir, &result.outcome, iou)?;
    if let Some(study) = &result.noise {
        write_atomic(
            &out_dir.join("kinematic_noise.csv"),
            study.to_csv().as_bytes(),
        )?;
        study.write_plot(&out_dir.join("plots").join("kinematic_noise.svg"))?;
        study.write_plot(&out_dir.join("plots").join("kinematic_noise.png"))?;
    }
    result.timings.record("report", t);
    let total = result.timings.elapsed_s();
    result.timings.record_s("total", total);

    let tables = &result.tables;
    let first = tables
        .first()
        .ok_or_else(|| ComparisonError::Invalid("internal: no table".into()))?;
    let verdict = verdict(first, spec);
    let training = result.training_json();
    let md = markdown(result, &training, provenance, &verdict);
    let csv = report_csv(tables);
    let report_json = json!({
        "provenance": provenance,
        "settings": result.settings,
        "dataset": result.data_dir.display().to_string(),
        "training": training,
        "tables": tables.iter().map(|t| Ok(serde_json::from_str::<serde_json::Value>(&t.to_json()?)?))
            .collect::<Result<Vec<_>>>()?,
        "verdict": verdict.json,
        "kinematic_noise": result.noise,
        "mask_reliance": result.reliance,
        "timings_s": result.timings.stages().iter().map(|(k, v)| (k.clone(), json!(v))).collect::<serde_json::Map<_, _>>(),
    });
    let mut report_json = report_json;
    if let (Some((source, records)), Some(obj)) = (&result.calibration, report_json.as_object_mut())
    {
        obj.insert(
            "calibration".into(),
            json!({ "predictions_of": source, "videos": records }),
        );
    }
    let summary = summary_json(&[SeedSummary::of(result, &spec.reference)?], spec)?;
    write_atomic(
        &out_dir.join("summary.json"),
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )?;
    write_atomic(&out_dir.join("report.csv"), csv.as_bytes())?;
    write_atomic(
        &out_dir.join("report.json"),
        serde_json::to_string_pretty(&report_json)?.as_bytes(),
    )?;
    // report.md last: its presence marks a finished run.
    write_atomic(&out_dir.join("report.md"), md.as_bytes())?;
    Ok(verdict)
}
