//! `summary.json`: the numbers a reader (or a script) checks a comparison by, per training seed and over seeds:
//! median IoU (%) of every method clean, with smoke and on the occluded frames; the mask-reliance controls; the
//! kinematic-noise levels; the oracle; and, per condition, whether the dual network beats the best image-only
//! network in every seed (with the paired Wilcoxon test of each seed).
//!
//! ```json
//! {"seeds": [0, 1, 2],
//!  "per_seed": [{"seed": 0, "clean": {"dual": 81.2, …}, "smoke": {…}, "occluded": {…},
//!                "zero_mask": {"clean": {…}, "smoke": {…}}, "shuffled_mask": {…},
//!                "noise_mm": {"10": {"clean": {…}, "smoke": {…}}},
//!                "wilcoxon_p": {"clean": {"rasnet": 1e-9, …}, "smoke": {…}}}],
//!  "median_over_seeds": {"clean": {…}, "smoke": {…}, "occluded": {…}},
//!  "oracle": {"clean": 99.1, "smoke": 99.1},
//!  "verdict": {"clean": {"best_image_only_per_seed": […], "margin_points_per_seed": […], "every_seed": true}, …}}
//! ```

use std::collections::BTreeMap;

use kinseg_data::MaskControl;
use kinseg_metrics::{stats::median, wilcoxon, Report, Subset};
use serde::Serialize;
use serde_json::{json, Map, Value};

use crate::comparison::{report_subsets, ComparisonError, ComparisonOutcome, Result};
use crate::experiment::ORACLE;
use crate::verdict::VerdictSpec;

/// Median IoU (%) by method.
pub type Medians = BTreeMap<String, f64>;

/// One training seed's numbers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SeedSummary {
    /// The training seed.
    pub seed: u64,
    /// Clean frames.
    pub clean: Medians,
    /// Smoky frames.
    pub smoke: Medians,
    /// Occluded frames without smoke (the report's third section).
    pub occluded: Medians,
    /// Every mask blanked, by condition.
    pub zero_mask: BTreeMap<String, Medians>,
    /// Every frame given another frame's mask, by condition.
    pub shuffled_mask: BTreeMap<String, Medians>,
    /// Added base error (mm, as the level is written) → condition → medians.
    pub noise_mm: BTreeMap<String, BTreeMap<String, Medians>>,
    /// Condition → method → p of the paired Wilcoxon test of the reference (dual) against it.
    pub wilcoxon_p: BTreeMap<String, BTreeMap<String, f64>>,
}

fn subset_medians(report: &Report, subset: &Subset) -> Result<Medians> {
    let idx = report.subset_indices(subset);
    let mut out = Medians::new();
    if idx.is_empty() {
        return Ok(out);
    }
    for m in report.method_names() {
        let s = report.scores(m).unwrap_or_default();
        let v: Vec<f64> = idx.iter().map(|&i| s[i]).collect();
        out.insert(m.to_string(), 100.0 * median(&v)?);
    }
    Ok(out)
}

fn subset_p(report: &Report, subset: &Subset, reference: &str) -> Result<BTreeMap<String, f64>> {
    let idx = report.subset_indices(subset);
    let mut out = BTreeMap::new();
    let Some(r) = report.scores(reference) else {
        return Ok(out);
    };
    let x: Vec<f64> = idx.iter().map(|&i| r[i]).collect();
    for m in report.method_names() {
        if m == reference || idx.is_empty() {
            continue;
        }
        let s = report.scores(m).unwrap_or_default();
        let y: Vec<f64> = idx.iter().map(|&i| s[i]).collect();
        if let Ok(w) = wilcoxon(&x, &y) {
            out.insert(m.to_string(), w.p_value);
        }
    }
    Ok(out)
}

impl SeedSummary {
    /// The numbers of one finished comparison (its IoU report, reliance rows and noise study).
    pub fn of(result: &ComparisonOutcome, reference: &str) -> Result<Self> {
        let iou = result.outcome.report("iou").ok_or_else(|| {
            ComparisonError::Invalid("internal: the IoU report is missing".into())
        })?;
        let subsets = report_subsets();
        let mut controls: [BTreeMap<String, Medians>; 2] = Default::default();
        if let Some(rel) = &result.reliance {
            for (slot, control) in controls
                .iter_mut()
                .zip([MaskControl::Zero, MaskControl::Shuffled])
            {
                for cond in ["clean", "smoke"] {
                    let m: Medians = rel
                        .methods
                        .iter()
                        .filter_map(|name| {
                            rel.row(control, cond, name)
                                .map(|r| (name.clone(), 100.0 * r.controlled.median))
                        })
                        .collect();
                    if !m.is_empty() {
                        slot.insert(cond.to_string(), m);
                    }
                }
            }
        }
        let mut noise_mm = BTreeMap::new();
        if let Some(n) = &result.noise {
            for r in &n.rows {
                noise_mm
                    .entry(format!("{}", r.base_error_mm))
                    .or_insert_with(BTreeMap::new)
                    .entry(r.condition.to_string())
                    .or_insert_with(Medians::new)
                    .insert(r.method.clone(), 100.0 * r.summary.median);
            }
        }
        let [zero_mask, shuffled_mask] = controls;
        let mut wilcoxon_p = BTreeMap::new();
        for (cond, subset) in [
            ("clean", &subsets[0]),
            ("smoke", &subsets[1]),
            ("occluded", &subsets[2]),
        ] {
            wilcoxon_p.insert(cond.to_string(), subset_p(iou, subset, reference)?);
        }
        Ok(Self {
            seed: result.settings.train_seed,
            clean: subset_medians(iou, &subsets[0])?,
            smoke: subset_medians(iou, &subsets[1])?,
            occluded: subset_medians(iou, &subsets[2])?,
            zero_mask,
            shuffled_mask,
            noise_mm,
            wilcoxon_p,
        })
    }

    fn condition(&self, cond: &str) -> &Medians {
        match cond {
            "clean" => &self.clean,
            "smoke" => &self.smoke,
            _ => &self.occluded,
        }
    }
}

/// `summary.json` of the seeds' summaries: `spec`'s reference (the dual network) against its baselines (the
/// image-only networks), with the reference's image-only twin (`spec.twin`) for the checks' twin rows.
pub fn summary_json(seeds: &[SeedSummary], spec: &VerdictSpec) -> Result<Value> {
    let (reference, baselines) = (spec.reference.as_str(), spec.baselines.as_slice());
    let first = seeds
        .first()
        .ok_or_else(|| ComparisonError::Invalid("internal: a summary of no seed".into()))?;
    let mut over = Map::new();
    let mut verdict = Map::new();
    for cond in ["clean", "smoke", "occluded"] {
        let methods: Vec<&String> = first.condition(cond).keys().collect();
        let mut m = Map::new();
        for name in methods {
            let v: Vec<f64> = seeds
                .iter()
                .filter_map(|s| s.condition(cond).get(name).copied())
                .collect();
            if v.len() == seeds.len() {
                m.insert(name.clone(), json!(median(&v)?));
            }
        }
        over.insert(cond.to_string(), Value::Object(m));
        let mut best = Vec::new();
        let mut margins = Vec::new();
        let mut ps = Vec::new();
        for s in seeds {
            let c = s.condition(cond);
            let top = baselines
                .iter()
                .filter_map(|b| c.get(b).map(|v| (b.clone(), *v)))
                .max_by(|a, b| a.1.total_cmp(&b.1));
            match (top, c.get(reference)) {
                (Some((name, v)), Some(r)) => {
                    ps.push(
                        s.wilcoxon_p
                            .get(cond)
                            .and_then(|p| p.get(&name))
                            .copied()
                            .map_or(Value::Null, |p| json!(p)),
                    );
                    best.push(json!(name));
                    margins.push(r - v);
                }
                _ => {
                    best.push(Value::Null);
                    ps.push(Value::Null);
                }
            }
        }
        let every = margins.len() == seeds.len() && margins.iter().all(|&d| d > 0.0);
        verdict.insert(
            cond.to_string(),
            json!({
                "best_image_only_per_seed": best,
                "margin_points_per_seed": margins,
                "wilcoxon_p_per_seed": ps,
                "every_seed": every,
            }),
        );
    }
    let oracle: Map<String, Value> = ["clean", "smoke", "occluded"]
        .iter()
        .filter_map(|c| {
            first
                .condition(c)
                .get(ORACLE)
                .map(|v| (c.to_string(), json!(v)))
        })
        .collect();
    Ok(json!({
        "seeds": seeds.iter().map(|s| s.seed).collect::<Vec<_>>(),
        "reference": reference,
        "twin": spec.twin,
        "per_seed": seeds,
        "median_over_seeds": over,
        "oracle": oracle,
        "verdict": verdict,
    }))
}

/// The multi-seed `report.md`: per condition one table (a row per seed and the median over seeds, a column per
/// method), whether the dual network beats the best image-only network in every seed, the reliance controls
/// and the noise levels per seed.
pub fn seeds_markdown(summary: &Value, seeds: &[u64]) -> String {
    use std::fmt::Write as _;
    let mut md = String::from("# kinseg compare over training seeds\n\n");
    let _ = writeln!(
        md,
        "Training seeds {}: every network trained and tested once per seed on the same data and test \
         conditions (each seed's full report in `seed<N>/report.md`). Median IoU (%) over the test frames.\n",
        seeds
            .iter()
            .map(|s| s.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    let per_seed = summary["per_seed"].as_array().cloned().unwrap_or_default();
    let r = summary["reference"].as_str().unwrap_or("dual");
    let fmt = |v: &Value| v.as_f64().map_or("–".to_string(), |x| format!("{x:.2}"));
    for (cond, title) in [
        ("clean", "No smoke"),
        ("smoke", "Smoke"),
        ("occluded", "Occluded frames, no smoke"),
    ] {
        let methods: Vec<String> = per_seed
            .first()
            .and_then(|s| s[cond].as_object())
            .map(|o| o.keys().cloned().collect())
            .unwrap_or_default();
        if methods.is_empty() {
            continue;
        }
        let _ = writeln!(md, "## {title}\n");
        let _ = writeln!(md, "| seed | {} |", methods.join(" | "));
        let _ = writeln!(md, "|---|{}", "---:|".repeat(methods.len()));
        for s in &per_seed {
            let cells: Vec<String> = methods.iter().map(|m| fmt(&s[cond][m])).collect();
            let _ = writeln!(md, "| {} | {} |", s["seed"], cells.join(" | "));
        }
        let cells: Vec<String> = methods
            .iter()
            .map(|m| fmt(&summary["median_over_seeds"][cond][m]))
            .collect();
        let _ = writeln!(md, "| median | {} |\n", cells.join(" | "));
        let v = &summary["verdict"][cond];
        let margins: Vec<String> = v["margin_points_per_seed"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|x| format!("{:+.2}", x.as_f64().unwrap_or(f64::NAN)))
                    .collect()
            })
            .unwrap_or_default();
        let ps: Vec<String> = v["wilcoxon_p_per_seed"]
            .as_array()
            .map(|a| {
                a.iter()
                    .map(|x| x.as_f64().map_or("–".into(), kinseg_metrics::format_p))
                    .collect()
            })
            .unwrap_or_default();
        let _ = writeln!(
            md,
            "{r} − best image-only network per seed: {} points (paired Wilcoxon p {}). {r} beats the best \
             image-only network in every seed: **{}**.\n",
            margins.join(", "),
            ps.join(", "),
            if v["every_seed"].as_bool() == Some(true) {
                "yes"
            } else {
                "no"
            }
        );
    }
    // The methods that read masks: those with reliance rows.
    let sim_methods: Vec<String> = per_seed
        .first()
        .and_then(|s| s["zero_mask"]["clean"].as_object())
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default();
    if !sim_methods.is_empty() {
        let _ = writeln!(md, "## Mask reliance\n");
        let _ = writeln!(
            md,
            "Median IoU (%) with the recorded masks, every mask blanked (zero mask) and every frame given the \
             mask of the frame half its video away (shuffled mask).\n"
        );
        let _ = writeln!(
            md,
            "| seed | condition | method | recorded masks | zero mask | shuffled mask |"
        );
        let _ = writeln!(md, "|---|---|---|---:|---:|---:|");
        for s in &per_seed {
            for cond in ["clean", "smoke"] {
                for m in &sim_methods {
                    let _ = writeln!(
                        md,
                        "| {} | {cond} | {m} | {} | {} | {} |",
                        s["seed"],
                        fmt(&s[cond][m]),
                        fmt(&s["zero_mask"][cond][m]),
                        fmt(&s["shuffled_mask"][cond][m])
                    );
                }
            }
        }
        md.push('\n');
    }
    let mut levels: Vec<(f64, String)> = per_seed
        .first()
        .and_then(|s| s["noise_mm"].as_object())
        .map(|o| {
            o.keys()
                .filter_map(|k| k.parse::<f64>().ok().map(|v| (v, k.clone())))
                .collect()
        })
        .unwrap_or_default();
    levels.sort_by(|a, b| a.0.total_cmp(&b.0));
    if !levels.is_empty() && !sim_methods.is_empty() {
        let _ = writeln!(md, "## Kinematic noise (added base error)\n");
        let _ = writeln!(
            md,
            "Median IoU (%) of the methods that read masks, on masks rendered with every PSM base moved by the \
             given distance; the image-only networks keep their scores above.\n"
        );
        let pairs: Vec<(&str, &String)> = ["clean", "smoke"]
            .into_iter()
            .flat_map(|c| sim_methods.iter().map(move |m| (c, m)))
            .collect();
        let cols: Vec<String> = pairs.iter().map(|(c, m)| format!("{m}, {c}")).collect();
        let _ = writeln!(md, "| seed | mm | {} |", cols.join(" | "));
        let _ = writeln!(md, "|---|---:|{}", "---:|".repeat(cols.len()));
        for s in &per_seed {
            for (_, key) in &levels {
                let cells: Vec<String> = pairs
                    .iter()
                    .map(|(c, m)| fmt(&s["noise_mm"][key][*c][m.as_str()]))
                    .collect();
                let _ = writeln!(md, "| {} | {key} | {} |", s["seed"], cells.join(" | "));
            }
        }
        md.push('\n');
    }
    let _ = writeln!(md, "{}", checks_markdown(summary));
    if let Some(o) = summary["oracle"].as_object() {
        let cells: Vec<String> = o.iter().map(|(c, v)| format!("{c} {}", fmt(v))).collect();
        let _ = writeln!(
            md,
            "The oracle (the ground truth through the networks' resize-and-back path): {}.",
            cells.join(", ")
        );
    }
    md
}

/// One row of the claim's checks: what is asked, the value per seed, whether it holds in every seed and in how many
/// of the `seeds`. A single value (the oracle's, the same for every training seed) holds in all of them or in none.
fn check_row(
    md: &mut String,
    what: &str,
    values: &[Option<f64>],
    seeds: usize,
    holds: impl Fn(f64) -> bool,
) {
    let cells: Vec<String> = values
        .iter()
        .map(|v| v.map_or("–".into(), |x| format!("{x:+.2}")))
        .collect();
    verdict_row(md, what, &cells, values, seeds, |v| v.is_some_and(&holds));
}

/// The row's last two cells: "yes" when every value holds (none missing), and "K of N" seeds.
fn verdict_row(
    md: &mut String,
    what: &str,
    cells: &[String],
    values: &[Option<f64>],
    seeds: usize,
    holds: impl Fn(&Option<f64>) -> bool,
) {
    use std::fmt::Write as _;
    let held = values.iter().filter(|v| holds(v)).count();
    let ok = !values.is_empty() && held == values.len();
    let count = if values.len() == 1 && seeds > 1 {
        if ok {
            seeds
        } else {
            0
        }
    } else {
        held
    };
    let _ = writeln!(
        md,
        "| {what} | {} | {} | {count} of {seeds} |",
        cells.join(", "),
        if ok { "yes" } else { "**no**" }
    );
}

/// The checks of the claim that kinematics help, per seed, from `summary.json`'s values: the oracle's ceiling,
/// dual's margins over the best image-only network (clean, smoke, occluded), the reliance controls and the
/// +10 mm level. Each row gives the value per seed, whether it holds in every seed and in how many.
pub fn checks_markdown(summary: &Value) -> String {
    let per_seed = summary["per_seed"].as_array().cloned().unwrap_or_default();
    let n = per_seed.len();
    let reference = summary["reference"].as_str().unwrap_or("dual").to_string();
    let get = |s: &Value, path: &[&str]| -> Option<f64> {
        let mut v = s;
        for p in path {
            v = &v[*p];
        }
        v.as_f64()
    };
    let margin = |cond: &str| -> Vec<Option<f64>> {
        summary["verdict"][cond]["margin_points_per_seed"]
            .as_array()
            .map(|a| a.iter().map(Value::as_f64).collect())
            .unwrap_or_default()
    };
    let p = |cond: &str| -> Vec<Option<f64>> {
        summary["verdict"][cond]["wilcoxon_p_per_seed"]
            .as_array()
            .map(|a| a.iter().map(Value::as_f64).collect())
            .unwrap_or_default()
    };
    let per = |f: &dyn Fn(&Value) -> Option<f64>| -> Vec<Option<f64>> {
        per_seed.iter().map(f).collect()
    };
    let r = reference.as_str();
    let mut md = String::from(
        "## Checks of the claim, per seed\n\n| check | per seed | holds in every seed | seeds where it holds |\n|---|---|---|---:|\n",
    );
    check_row(
        &mut md,
        "oracle, clean (≥ 94 %)",
        &[get(summary, &["oracle", "clean"])],
        n,
        |v| v >= 94.0,
    );
    let (clean, smoke) = (margin("clean"), margin("smoke"));
    check_row(
        &mut md,
        &format!("{r} − best image-only, clean (≥ +2)"),
        &clean,
        n,
        |v| v >= 2.0,
    );
    check_row(
        &mut md,
        &format!("{r} − best image-only, smoke (≥ +5)"),
        &smoke,
        n,
        |v| v >= 5.0,
    );
    let smoke_over_clean: Vec<Option<f64>> = smoke
        .iter()
        .zip(&clean)
        .map(|(s, c)| Some((*s)? - (*c)?))
        .collect();
    check_row(
        &mut md,
        "smoke margin − clean margin (≥ 0)",
        &smoke_over_clean,
        n,
        |v| v >= 0.0,
    );
    for cond in ["clean", "smoke"] {
        let ps = p(cond);
        let cells: Vec<String> = ps
            .iter()
            .map(|v| v.map_or("–".into(), kinseg_metrics::format_p))
            .collect();
        verdict_row(
            &mut md,
            &format!("paired Wilcoxon p, {r} vs best image-only, {cond} (< 0.01)"),
            &cells,
            &ps,
            n,
            |v| v.is_some_and(|x| x < 0.01),
        );
    }
    check_row(
        &mut md,
        &format!("{r} − best image-only, occluded frames (> 0)"),
        &margin("occluded"),
        n,
        |v| v > 0.0,
    );
    // Beside the claim: what the mask adds to the network's own image branch (for the dual network RASNet's
    // encoder and decoder), whatever the best image-only network is.
    let twin = summary["twin"].as_str().unwrap_or("rasnet");
    for cond in ["clean", "smoke"] {
        let own = per(&|s| Some(get(s, &[cond, r])? - get(s, &[cond, twin])?));
        check_row(
            &mut md,
            &format!("(for reference) {r} − {twin}, its image-only twin, {cond} (> 0)"),
            &own,
            n,
            |v| v > 0.0,
        );
    }
    let cost = |key: &str, cond: &str| -> Vec<Option<f64>> {
        per(&|s| Some(get(s, &[cond, r])? - get(s, &[key, cond, r])?))
    };
    check_row(
        &mut md,
        &format!("zero mask costs {r}, smoke (≥ 5 points)"),
        &cost("zero_mask", "smoke"),
        n,
        |v| v >= 5.0,
    );
    check_row(
        &mut md,
        &format!("zero mask costs {r}, clean (≥ 1 point)"),
        &cost("zero_mask", "clean"),
        n,
        |v| v >= 1.0,
    );
    for cond in ["clean", "smoke"] {
        let d: Vec<Option<f64>> = cost("shuffled_mask", cond)
            .iter()
            .zip(cost("zero_mask", cond))
            .map(|(a, b)| Some((*a)? - b?))
            .collect();
        check_row(
            &mut md,
            &format!("shuffled-mask cost − zero-mask cost, {cond} (≥ 0)"),
            &d,
            n,
            |v| v >= 0.0,
        );
    }
    let baselines: Vec<String> = summary["verdict"]["smoke"]["best_image_only_per_seed"]
        .as_array()
        .map(|a| {
            a.iter()
                .map(|v| v.as_str().unwrap_or("").to_string())
                .collect()
        })
        .unwrap_or_default();
    let at10: Vec<Option<f64>> = per_seed
        .iter()
        .enumerate()
        .map(|(i, s)| {
            let b = baselines.get(i)?;
            Some(get(s, &["noise_mm", "10", "smoke", r])? - get(s, &["smoke", b])?)
        })
        .collect();
    check_row(
        &mut md,
        &format!("+10 mm, smoke: {r} − best image-only (≥ −1)"),
        &at10,
        n,
        |v| v >= -1.0,
    );
    let drop10 = per(&|s| Some(get(s, &["smoke", r])? - get(s, &["noise_mm", "10", "smoke", r])?));
    check_row(
        &mut md,
        &format!("+10 mm, smoke: {r}'s own drop from 0 mm (≥ 2 points)"),
        &drop10,
        n,
        |v| v >= 2.0,
    );
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every row is in the report `md`.
    fn assert_rows(md: &str, rows: &[&str]) {
        for row in rows {
            assert!(md.contains(row), "{row}\n{md}");
        }
    }

    fn seed(seed: u64, dual: f64, rasnet: f64, ternaus: f64) -> SeedSummary {
        let m = |d: f64, r: f64, t: f64| -> Medians {
            [
                ("dual", d),
                ("rasnet", r),
                ("ternausnet11", t),
                (ORACLE, 96.0),
            ]
            .into_iter()
            .map(|(k, v)| (k.to_string(), v))
            .collect()
        };
        SeedSummary {
            seed,
            clean: m(dual, rasnet, ternaus),
            smoke: m(dual - 1.0, rasnet - 10.0, ternaus - 20.0),
            occluded: m(dual, rasnet + 5.0, ternaus),
            zero_mask: BTreeMap::new(),
            shuffled_mask: BTreeMap::new(),
            noise_mm: BTreeMap::new(),
            wilcoxon_p: BTreeMap::new(),
        }
    }

    #[test]
    fn the_verdict_needs_every_seed_and_medians_are_over_seeds() {
        let seeds = [
            seed(0, 80.0, 75.0, 70.0),
            seed(1, 78.0, 79.0, 60.0),
            seed(2, 82.0, 70.0, 71.0),
        ];
        let base = vec!["rasnet".to_string(), "ternausnet11".to_string()];
        let spec = VerdictSpec {
            baselines: base,
            ..VerdictSpec::paper()
        };
        let j = summary_json(&seeds, &spec).unwrap();
        assert_eq!(j["seeds"], json!([0, 1, 2]));
        // Medians over seeds: dual {80, 78, 82} → 80; rasnet {75, 79, 70} → 75.
        assert_eq!(j["median_over_seeds"]["clean"]["dual"], json!(80.0));
        assert_eq!(j["median_over_seeds"]["clean"]["rasnet"], json!(75.0));
        // Clean: the best image-only network is rasnet, rasnet, ternausnet11; seed 1 loses by 1 point.
        let v = &j["verdict"]["clean"];
        assert_eq!(
            v["best_image_only_per_seed"],
            json!(["rasnet", "rasnet", "ternausnet11"])
        );
        assert_eq!(v["margin_points_per_seed"], json!([5.0, -1.0, 11.0]));
        assert_eq!(v["every_seed"], json!(false));
        // Smoke: margins 79 − 65 = 14, 77 − 69 = 8, 81 − 60 = 21: every seed.
        assert_eq!(
            j["verdict"]["smoke"]["margin_points_per_seed"],
            json!([14.0, 8.0, 21.0])
        );
        assert_eq!(j["verdict"]["smoke"]["every_seed"], json!(true));
        assert_eq!(j["oracle"]["clean"], json!(96.0));
        let md = seeds_markdown(&j, &[0, 1, 2]);
        assert!(md.contains("| median | 80.00 | 96.00 | 75.00 |"), "{md}");
        assert!(md.contains("every seed: **no**"), "{md}");
        assert!(md.contains("every seed: **yes**"), "{md}");
        assert!(
            md.contains(
                "| dual − best image-only, clean (≥ +2) | +5.00, -1.00, +11.00 | **no** | 2 of 3 |"
            ),
            "{md}"
        );
        assert!(
            md.contains(
                "| dual − best image-only, smoke (≥ +5) | +14.00, +8.00, +21.00 | yes | 3 of 3 |"
            ),
            "{md}"
        );
        assert!(
            md.contains("| oracle, clean (≥ 94 %) | +96.00 | yes | 3 of 3 |"),
            "{md}"
        );
        // No reliance or noise rows were measured: those checks cannot hold.
        assert!(
            md.contains("| zero mask costs dual, smoke (≥ 5 points) | –, –, – | **no** | 0 of 3 |"),
            "{md}"
        );
        // The dual network's image-only twin is RASNet: 80 − 75, 78 − 79, 82 − 70.
        assert_eq!(j["twin"], json!("rasnet"));
        assert!(
            md.contains(
                "| (for reference) dual − rasnet, its image-only twin, clean (> 0) | +5.00, -1.00, +12.00 | **no** | 2 of 3 |"
            ),
            "{md}"
        );
    }

    #[test]
    fn another_proposed_method_is_named_in_every_row_and_compared_with_its_own_twin() {
        // The same medians, the proposed method being dual-vgg (its twin TernausNet-11).
        let seeds: Vec<SeedSummary> = [
            seed(0, 80.0, 75.0, 70.0),
            seed(1, 78.0, 79.0, 60.0),
            seed(2, 82.0, 70.0, 71.0),
        ]
        .into_iter()
        .map(|mut s| {
            for m in [&mut s.clean, &mut s.smoke, &mut s.occluded] {
                let v = m.remove("dual").unwrap();
                m.insert("dual-vgg".into(), v);
            }
            s
        })
        .collect();
        let spec = VerdictSpec::paper_for(kinseg_model::ModelKind::DUAL_VGG);
        assert_eq!(spec.reference, "dual-vgg");
        assert_eq!(spec.reference_phrase, "The dual network (dual-vgg)");
        let j = summary_json(&seeds, &spec).unwrap();
        assert_eq!(j["reference"], json!("dual-vgg"));
        assert_eq!(j["twin"], json!("ternausnet11"));
        let md = seeds_markdown(&j, &[0, 1, 2]);
        assert_rows(
            &md,
            &[
                "dual-vgg − best image-only network per seed: +5.00, -1.00, +11.00 points",
                "| dual-vgg − best image-only, clean (≥ +2) | +5.00, -1.00, +11.00 | **no** | 2 of 3 |",
                // 80 − 70, 78 − 60, 82 − 71.
                "| (for reference) dual-vgg − ternausnet11, its image-only twin, clean (> 0) | +10.00, +18.00, +11.00 | yes | 3 of 3 |",
                "| zero mask costs dual-vgg, smoke (≥ 5 points) | –, –, – | **no** | 0 of 3 |",
            ],
        );
        assert!(!md.contains("| dual − "), "{md}");
    }

    #[test]
    fn each_check_counts_the_seeds_where_it_holds() {
        // Hand-made summary of four seeds: clean margins +3, +1, +2, –(missing); p 0.001, 0.02, 0.5, 1e-4;
        // an oracle below its 94 % ceiling, the same for every seed.
        let j = json!({
            "per_seed": [{"seed": 0}, {"seed": 1}, {"seed": 2}, {"seed": 3}],
            "reference": "dual",
            "oracle": {"clean": 93.5},
            "verdict": {
                "clean": {"margin_points_per_seed": [3.0, 1.0, 2.0, null],
                          "wilcoxon_p_per_seed": [0.001, 0.02, 0.5, 1e-4]},
            },
        });
        let md = checks_markdown(&j);
        assert!(
            md.contains("| check | per seed | holds in every seed | seeds where it holds |"),
            "{md}"
        );
        assert_rows(
            &md,
            &[
                "| oracle, clean (≥ 94 %) | +93.50 | **no** | 0 of 4 |",
                "| dual − best image-only, clean (≥ +2) | +3.00, +1.00, +2.00, – | **no** | 2 of 4 |",
                "| paired Wilcoxon p, dual vs best image-only, clean (< 0.01) | 0.001, 0.020, 0.500, 1.0e-4 | **no** | 2 of 4 |",
                // No best image-only network was recorded: every seed's value is missing.
                "| +10 mm, smoke: dual − best image-only (≥ −1) | –, –, –, – | **no** | 0 of 4 |",
            ],
        );
        // One seed: the oracle's single value counts for that seed.
        let one = json!({"per_seed": [{"seed": 0}], "oracle": {"clean": 95.0}});
        assert!(
            checks_markdown(&one).contains("| oracle, clean (≥ 94 %) | +95.00 | yes | 1 of 1 |"),
            "{}",
            checks_markdown(&one)
        );
    }
}
