//! Whether a comparison reproduces a published ordering of methods: the proposed (reference) method best,
//! the baselines after it in a given order, on the overall median of the clean frames, and with a wider
//! margin under smoke. The methods are named by the caller ([`VerdictSpec`]); [`VerdictSpec::paper`] is the
//! paper's claim (dual > RASNet > TernausNet-11).

use std::fmt::Write as _;

use kinseg_metrics::{Subset, Table, OVERALL};
use serde_json::json;

/// The ordering a verdict checks and the words it uses.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct VerdictSpec {
    /// The proposed method, expected best ("dual").
    pub reference: String,
    /// The baselines, in the expected order, best first ("rasnet", "ternausnet11"); at least one.
    pub baselines: Vec<String>,
    /// The reference method in prose, as a sentence's subject ("The dual network").
    pub reference_phrase: String,
    /// What the baselines are, in prose and (with `-` as `_`) in JSON keys ("image-only").
    pub baseline_kind: String,
    /// Methods left out of the observed ranking ("sim-only").
    pub unranked: Vec<String>,
    /// The published margins, quoted in parentheses after the observed ones.
    pub published: Option<String>,
    /// The image-only network with the reference's image encoder and decoder ("rasnet" for the dual
    /// network): what the mask adds is also reported against it.
    pub twin: Option<String>,
}

impl VerdictSpec {
    /// The paper's claim: dual > rasnet > ternausnet11, the sim-only baseline not ranked.
    pub fn paper() -> Self {
        Self::paper_for(kinseg_model::ModelKind::DUAL)
    }

    /// The paper's claim with `reference`, a network that reads simulated masks, as the proposed method (the
    /// dual network in the paper; "dual-vgg" is its sim branch on TernausNet-11).
    pub fn paper_for(reference: kinseg_model::ModelKind) -> Self {
        Self {
            reference: reference.as_str().to_string(),
            baselines: vec![
                kinseg_model::ModelKind::RASNET.as_str().to_string(),
                kinseg_model::ModelKind::TERNAUSNET11.as_str().to_string(),
            ],
            reference_phrase: if reference == kinseg_model::ModelKind::DUAL {
                "The dual network".into()
            } else {
                format!("The dual network ({reference})")
            },
            baseline_kind: "image-only".into(),
            unranked: vec![
                kinseg_model::Segmenter::name(&kinseg_model::SimOnly::at(1, 1)).to_string(),
                kinseg_model::Segmenter::name(&kinseg_model::SimOnly::native()).to_string(),
                crate::experiment::ORACLE.to_string(),
            ],
            published: Some(
                "the paper: +6.22 clean, +4.68 with smoke over RASNet; +11.82 and +25.76 over TernausNet"
                    .into(),
            ),
            twin: reference.image_only_twin().map(|k| k.as_str().to_string()),
        }
    }

    /// The methods in the expected order, the reference first.
    pub fn expected_order(&self) -> Vec<&str> {
        std::iter::once(self.reference.as_str())
            .chain(self.baselines.iter().map(String::as_str))
            .collect()
    }
}

impl Default for VerdictSpec {
    fn default() -> Self {
        Self::paper()
    }
}

/// The verdict: a paragraph for `report.md` and the same facts for `report.json`.
#[derive(Debug, Clone, PartialEq)]
pub struct Verdict {
    /// The paragraph.
    pub text: String,
    /// The facts: overall medians, whether the ordering holds, the margins (`null` when not assessed).
    pub json: serde_json::Value,
    /// Whether the expected ordering holds on the clean frames (`None`: a method of it is missing).
    pub ordering_reproduced_clean: Option<bool>,
    /// Whether it holds with smoke (`None`: not assessed or no smoke section).
    pub ordering_reproduced_smoke: Option<bool>,
    /// Whether the reference's margin over the best baseline is wider with smoke than clean.
    pub gap_wider_under_smoke: Option<bool>,
}

/// Overall medians of a section's methods, by name, in column order; empty when the table has no such
/// section.
pub fn overall(table: &Table, section: &str) -> Vec<(String, f64)> {
    table
        .sections
        .iter()
        .find(|s| s.label == section)
        .and_then(|s| s.rows.iter().find(|r| r.label == OVERALL))
        .map(|r| {
            r.cells
                .iter()
                .map(|c| (c.method.clone(), c.summary.median))
                .collect()
        })
        .unwrap_or_default()
}

/// "a", "a and b", "a, b and c".
fn and_list(names: &[&str]) -> String {
    match names.split_last() {
        None => String::new(),
        Some((last, [])) => (*last).to_string(),
        Some((last, rest)) => format!("{} and {last}", rest.join(", ")),
    }
}

/// The medians of `order`'s methods in `values`, in that order; `None` when one is missing.
fn medians(values: &[(String, f64)], order: &[&str]) -> Option<Vec<f64>> {
    order
        .iter()
        .map(|m| values.iter().find(|(n, _)| n == m).map(|(_, x)| *x))
        .collect()
}

/// Strictly decreasing.
fn decreasing(values: &[f64]) -> bool {
    values.windows(2).all(|w| w[0] > w[1])
}

/// The reference's median minus the best baseline's (`values`: the reference first).
fn margin(values: &[f64]) -> f64 {
    let best = values[2..].iter().fold(values[1], |a, &b| a.max(b));
    values[0] - best
}

/// Whether `spec`'s ordering holds in the IoU table `iou` (sections [`Subset::clean`] and [`Subset::smoke`],
/// their overall rows), and by how much.
pub fn verdict(iou: &Table, spec: &VerdictSpec) -> Verdict {
    let clean = overall(iou, &Subset::clean().label);
    let smoke = overall(iou, &Subset::smoke().label);
    let order = spec.expected_order();
    let medians_clean = medians(&clean, &order).filter(|_| !spec.baselines.is_empty());
    let Some(c) = medians_clean else {
        let mut needed: Vec<&str> = spec.baselines.iter().rev().map(String::as_str).collect();
        needed.push(&spec.reference);
        return Verdict {
            text: format!(
                "The paper's ordering is not assessed: it needs {}.",
                and_list(&needed)
            ),
            json: serde_json::Value::Null,
            ordering_reproduced_clean: None,
            ordering_reproduced_smoke: None,
            gap_wider_under_smoke: None,
        };
    };
    let pp = |x: f64| x * 100.0;
    let order_clean = decreasing(&c);
    let mut text = String::new();
    let mut ranked = clean
        .iter()
        .filter(|(n, _)| !spec.unranked.contains(n))
        .cloned()
        .collect::<Vec<_>>();
    ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
    let _ = write!(
        text,
        "Paper's ordering {} on clean test frames (overall median IoU): {}; observed {}.",
        order.join(" > "),
        if order_clean {
            "reproduced"
        } else {
            "not reproduced"
        },
        ranked
            .iter()
            .map(|(n, v)| format!("{n} {:.2} %", pp(*v)))
            .collect::<Vec<_>>()
            .join(" > ")
    );
    let gap_clean = margin(&c);
    let by_name = |v: &[f64]| {
        order
            .iter()
            .zip(v)
            .map(|(n, x)| (n.to_string(), json!(x)))
            .collect::<serde_json::Map<_, _>>()
    };
    let key = |cond: &str| {
        format!(
            "{}_minus_best_{}_{cond}",
            spec.reference,
            spec.baseline_kind.replace('-', "_")
        )
    };
    let mut j = serde_json::Map::new();
    j.insert("clean_overall_median".into(), by_name(&c).into());
    j.insert("ordering_reproduced_clean".into(), json!(order_clean));
    j.insert(key("clean"), json!(gap_clean));
    let mut out = Verdict {
        text,
        json: serde_json::Value::Null,
        ordering_reproduced_clean: Some(order_clean),
        ordering_reproduced_smoke: None,
        gap_wider_under_smoke: None,
    };
    if let Some(s) = medians(&smoke, &order) {
        let order_smoke = decreasing(&s);
        let gap_smoke = margin(&s);
        let wider = gap_smoke > gap_clean;
        let _ = write!(
            out.text,
            " With smoke: {} ({}). {}'s margin over the best {} network is {:+.2} points clean and {:+.2} points \
             with smoke: {} under smoke{}.",
            if order_smoke {
                "ordering reproduced"
            } else {
                "ordering not reproduced"
            },
            order
                .iter()
                .zip(&s)
                .map(|(n, v)| format!("{n} {:.2} %", pp(*v)))
                .collect::<Vec<_>>()
                .join(", "),
            spec.reference_phrase,
            spec.baseline_kind,
            pp(gap_clean),
            pp(gap_smoke),
            if wider { "wider" } else { "not wider" },
            spec.published
                .as_ref()
                .map(|p| format!(" ({p})"))
                .unwrap_or_default()
        );
        j.insert("smoke_overall_median".into(), by_name(&s).into());
        j.insert("ordering_reproduced_smoke".into(), json!(order_smoke));
        j.insert(key("smoke"), json!(gap_smoke));
        j.insert("gap_wider_under_smoke".into(), json!(wider));
        out.ordering_reproduced_smoke = Some(order_smoke);
        out.gap_wider_under_smoke = Some(wider);
    }
    out.json = j.into();
    out
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used)]

    use super::*;
    use kinseg_metrics::{FrameInfo, Report};

    /// A report of one video, two clean and two smoky frames (all scores exact binary fractions, so the
    /// medians are the means of two: hand-computed below).
    fn table(methods: &[(&str, [f64; 4])]) -> Table {
        let frames = vec![
            FrameInfo::new("v", "0"),
            FrameInfo::new("v", "1"),
            FrameInfo::new("v", "0").with_smoke(true),
            FrameInfo::new("v", "1").with_smoke(true),
        ];
        let mut r = Report::new("iou", frames);
        for (name, scores) in methods {
            r.add_method(*name, scores.to_vec()).unwrap();
        }
        r.table(&[Subset::clean(), Subset::smoke()]).unwrap()
    }

    #[test]
    fn the_papers_ordering_reproduced_with_a_wider_margin_under_smoke() {
        // Clean medians: ternausnet11 0.5, rasnet 0.625, dual 0.75, sim-only 0.875.
        // Smoke medians: ternausnet11 0.25, rasnet 0.375, dual 0.75, sim-only 0.875.
        let t = table(&[
            ("ternausnet11", [0.5, 0.5, 0.25, 0.25]),
            ("rasnet", [0.5, 0.75, 0.25, 0.5]),
            ("dual", [0.75, 0.75, 0.75, 0.75]),
            ("sim-only", [0.875, 0.875, 0.875, 0.875]),
        ]);
        let v = verdict(&t, &VerdictSpec::paper());
        assert_eq!(
            v.text,
            "Paper's ordering dual > rasnet > ternausnet11 on clean test frames (overall median IoU): reproduced; \
             observed dual 75.00 % > rasnet 62.50 % > ternausnet11 50.00 %. With smoke: ordering reproduced \
             (dual 75.00 %, rasnet 37.50 %, ternausnet11 25.00 %). The dual network's margin over the best \
             image-only network is +12.50 points clean and +37.50 points with smoke: wider under smoke (the \
             paper: +6.22 clean, +4.68 with smoke over RASNet; +11.82 and +25.76 over TernausNet)."
        );
        assert_eq!(v.ordering_reproduced_clean, Some(true));
        assert_eq!(v.ordering_reproduced_smoke, Some(true));
        assert_eq!(v.gap_wider_under_smoke, Some(true));
        assert_eq!(
            v.json,
            json!({
                "clean_overall_median": {"dual": 0.75, "rasnet": 0.625, "ternausnet11": 0.5},
                "ordering_reproduced_clean": true,
                "dual_minus_best_image_only_clean": 0.125,
                "smoke_overall_median": {"dual": 0.75, "rasnet": 0.375, "ternausnet11": 0.25},
                "ordering_reproduced_smoke": true,
                "dual_minus_best_image_only_smoke": 0.375,
                "gap_wider_under_smoke": true,
            })
        );
    }

    #[test]
    fn an_ordering_broken_clean_and_with_smoke() {
        // Clean medians: a 0.5, b 0.75, ref 0.625 (b beats the reference); smoke: a 0.25, b 0.5, ref 0.5.
        let t = table(&[
            ("a", [0.5, 0.5, 0.25, 0.25]),
            ("b", [0.75, 0.75, 0.5, 0.5]),
            ("ref", [0.5, 0.75, 0.5, 0.5]),
        ]);
        let spec = VerdictSpec {
            reference: "ref".into(),
            baselines: vec!["b".into(), "a".into()],
            reference_phrase: "The reference".into(),
            baseline_kind: "plain".into(),
            unranked: vec![],
            published: None,
            twin: None,
        };
        let v = verdict(&t, &spec);
        assert_eq!(
            v.text,
            "Paper's ordering ref > b > a on clean test frames (overall median IoU): not reproduced; observed \
             b 75.00 % > ref 62.50 % > a 50.00 %. With smoke: ordering not reproduced (ref 50.00 %, b 50.00 %, \
             a 25.00 %). The reference's margin over the best plain network is -12.50 points clean and +0.00 \
             points with smoke: wider under smoke."
        );
        assert_eq!(v.ordering_reproduced_clean, Some(false));
        assert_eq!(v.ordering_reproduced_smoke, Some(false));
        assert_eq!(v.gap_wider_under_smoke, Some(true));
        assert_eq!(v.json["ref_minus_best_plain_clean"], json!(-0.125));
        assert_eq!(v.json["ref_minus_best_plain_smoke"], json!(0.0));
    }

    #[test]
    fn a_missing_method_is_not_assessed() {
        let t = table(&[
            ("ternausnet11", [0.5, 0.5, 0.25, 0.25]),
            ("dual", [0.75, 0.75, 0.75, 0.75]),
        ]);
        let v = verdict(&t, &VerdictSpec::paper());
        assert_eq!(
            v.text,
            "The paper's ordering is not assessed: it needs ternausnet11, rasnet and dual."
        );
        assert_eq!(v.json, serde_json::Value::Null);
        assert_eq!(v.ordering_reproduced_clean, None);
    }

    #[test]
    fn without_smoke_only_the_clean_ordering_is_judged() {
        let frames = vec![FrameInfo::new("v", "0")];
        let mut r = Report::new("iou", frames);
        for (name, x) in [("ternausnet11", 0.25), ("rasnet", 0.5), ("dual", 0.75)] {
            r.add_method(name, vec![x]).unwrap();
        }
        let t = r.table(&[Subset::clean(), Subset::smoke()]).unwrap();
        let v = verdict(&t, &VerdictSpec::paper());
        assert_eq!(
            v.text,
            "Paper's ordering dual > rasnet > ternausnet11 on clean test frames (overall median IoU): reproduced; \
             observed dual 75.00 % > rasnet 50.00 % > ternausnet11 25.00 %."
        );
        assert_eq!(v.ordering_reproduced_smoke, None);
        assert_eq!(v.json["dual_minus_best_image_only_clean"], json!(0.25));
        assert!(v.json.get("gap_wider_under_smoke").is_none());
    }
}
