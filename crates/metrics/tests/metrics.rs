//! Integration tests of kinseg-metrics: numpy/scipy fixtures (bit for bit), hand-computed confusion cases,
//! the Markdown golden table, plots and overlays as valid SVG/PNG, folder evaluation.

#![allow(clippy::unwrap_used)] // tests may panic

use std::path::{Path, PathBuf};

use image::{GrayImage, Luma, Rgb, RgbImage};
use kinseg_metrics::stats::{self, Summary};
use kinseg_metrics::*;
use serde_json::Value;

fn fixtures() -> Value {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/numpy_scipy.json");
    let text = std::fs::read_to_string(&path).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn floats(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_f64().unwrap())
        .collect()
}

/// Bit-for-bit equality, NaN (JSON null) equal to NaN.
fn assert_same(name: &str, what: &str, got: f64, want: &Value) {
    match want.as_f64() {
        Some(w) => assert!(
            got.to_bits() == w.to_bits(),
            "{name} {what}: got {got:e} ({:#x}), numpy/scipy {w:e} ({:#x})",
            got.to_bits(),
            w.to_bits()
        ),
        None => assert!(got.is_nan(), "{name} {what}: got {got}, want NaN"),
    }
}

// ---------------------------------------------------------------- statistics vs numpy

#[test]
fn statistics_match_numpy_bit_for_bit() {
    let fx = fixtures();
    assert_eq!(fx["meta"]["numpy"], "2.4.6");
    let cases = fx["stats"].as_array().unwrap();
    assert!(cases.len() >= 20);
    for c in cases {
        let name = c["name"].as_str().unwrap();
        let x = floats(&c["x"]);
        assert_same(name, "sum", stats::sum(&x), &c["sum"]);
        assert_same(name, "mean", stats::mean(&x), &c["mean"]);
        assert_same(name, "std", stats::std(&x), &c["std"]);
        if x.len() > 1 {
            assert_same(name, "std ddof=1", stats::std_ddof(&x, 1), &c["std_ddof1"]);
        }
        assert_same(name, "median", stats::median(&x).unwrap(), &c["median"]);
        for qv in c["quantiles"].as_array().unwrap() {
            let q = qv[0].as_f64().unwrap();
            assert_same(
                name,
                &format!("quantile {q}"),
                stats::quantile(&x, q).unwrap(),
                &qv[1],
            );
        }
        let s = Summary::of(&x).unwrap();
        assert_eq!(s.n, x.len());
        assert_same(name, "summary.median", s.median, &c["median"]);
        assert_same(name, "summary.mean", s.mean, &c["mean"]);
        assert_same(name, "summary.std", s.std, &c["std"]);
        let q = |p: f64| {
            c["quantiles"]
                .as_array()
                .unwrap()
                .iter()
                .find(|qv| qv[0].as_f64() == Some(p))
                .unwrap()[1]
                .as_f64()
                .unwrap()
        };
        assert_eq!(s.q1.to_bits(), q(0.25).to_bits(), "{name} q1");
        assert_eq!(s.q3.to_bits(), q(0.75).to_bits(), "{name} q3");
        assert_eq!(s.iqr.to_bits(), (q(0.75) - q(0.25)).to_bits(), "{name} iqr");
    }
}

// ---------------------------------------------------------------- Wilcoxon vs scipy

#[test]
fn wilcoxon_matches_scipy_bit_for_bit() {
    let fx = fixtures();
    assert_eq!(fx["meta"]["scipy"], "1.17.1");
    let cases = fx["wilcoxon"].as_array().unwrap();
    let mut methods_seen = std::collections::BTreeSet::new();
    for c in cases {
        let name = c["name"].as_str().unwrap();
        let x = floats(&c["x"]);
        let y = floats(&c["y"]);
        let w = wilcoxon(&x, &y).unwrap();
        let method = serde_json::to_value(w.method).unwrap();
        assert_eq!(method, c["expected_method"], "{name} method");
        methods_seen.insert(method.as_str().unwrap().to_string());
        assert_same(name, "statistic", w.statistic, &c["statistic"]);
        assert_same(name, "p-value", w.p_value, &c["pvalue"]);
        assert_eq!(w.n, x.len());
    }
    assert_eq!(
        methods_seen.len(),
        3,
        "fixtures cover exact, permutation and asymptotic"
    );
}

#[test]
fn normal_cdf_matches_scipy_ndtr_bit_for_bit() {
    let fx = fixtures();
    for pair in fx["ndtr"].as_array().unwrap() {
        let x = pair[0].as_f64().unwrap();
        assert_same("ndtr", &format!("at {x}"), normal_cdf(x), &pair[1]);
    }
}

#[test]
fn wilcoxon_is_symmetric_in_its_arguments() {
    let x = [0.91, 0.85, 0.77, 0.95, 0.66, 0.88, 0.93];
    let y = [0.89, 0.86, 0.70, 0.90, 0.69, 0.80, 0.94];
    let a = wilcoxon(&x, &y).unwrap();
    let b = wilcoxon(&y, &x).unwrap();
    assert_eq!(a.p_value, b.p_value);
    assert_eq!(a.statistic, b.statistic);
}

// ---------------------------------------------------------------- confusion counts, by hand

fn gray(w: u32, h: u32, v: &[u8]) -> GrayImage {
    GrayImage::from_raw(w, h, v.to_vec()).unwrap()
}

#[test]
fn confusion_of_binary_masks_by_hand() {
    // pred:      gt:
    // 255 255 0  255 0   0
    // 0   255 0  255 255 0
    let pred = gray(3, 2, &[255, 255, 0, 0, 255, 0]);
    let gt = gray(3, 2, &[255, 0, 0, 255, 255, 0]);
    let c = Confusion::from_images(&pred, &gt, Threshold::default()).unwrap();
    assert_eq!(
        c,
        Confusion {
            tp: 2,
            fp: 1,
            fn_: 1,
            tn: 2
        }
    );
    assert_eq!(c.total(), 6);
    assert_eq!(Iou.score_counts(&c), Some(0.5));
    assert_eq!(Dice.score_counts(&c), Some(4.0 / 6.0));
    assert_eq!(Precision.score_counts(&c), Some(2.0 / 3.0));
    assert_eq!(Recall.score_counts(&c), Some(2.0 / 3.0));
    // The default score_images counts the pixels and applies the fast path.
    assert_eq!(
        Dice.score_images(&pred, &gt, Threshold::default()).unwrap(),
        4.0 / 6.0
    );
    assert_eq!(
        score_all(&standard_metrics(), &pred, &gt, Threshold::default()).unwrap(),
        [0.5, 4.0 / 6.0, 2.0 / 3.0, 2.0 / 3.0]
    );
}

#[test]
fn probability_maps_use_strict_threshold_on_v_over_255() {
    // 0.3 * 255 = 76.5: 76 is not tool, 77 is. Ground truth is any non-zero value.
    let pred = gray(4, 1, &[76, 77, 255, 0]);
    let gt = gray(4, 1, &[1, 1, 0, 7]);
    let c = Confusion::from_images(&pred, &gt, Threshold::default()).unwrap();
    assert_eq!(
        c,
        Confusion {
            tp: 1,
            fp: 1,
            fn_: 2,
            tn: 0
        }
    );
    // threshold 0.5: 127/255 = 0.498 no, 128/255 = 0.502 yes
    let half = Threshold::new(0.5).unwrap();
    let c = Confusion::from_bytes(&[127, 128], &[255, 255], half).unwrap();
    assert_eq!((c.tp, c.fn_), (1, 1));
    // numpy semantics exactly: for every byte, (v / 255 > t) in f64.
    for t in [0.0, 0.1, 0.3, 0.5, 0.7, 0.99, 1.0] {
        let th = Threshold::new(t).unwrap();
        for v in 0..=255u8 {
            assert_eq!(th.is_tool(v), f64::from(v) / 255.0 > t, "t={t} v={v}");
        }
    }
}

#[test]
fn empty_mask_conventions() {
    let empty = gray(2, 2, &[0; 4]);
    let some = gray(2, 2, &[0, 255, 0, 0]);
    let th = Threshold::default();
    // Both empty: 1 for every metric.
    let c = Confusion::from_images(&empty, &empty, th).unwrap();
    for m in standard_metrics() {
        assert_eq!(m.score_counts(&c), Some(1.0), "{}", m.name());
    }
    // Empty ground truth, non-empty prediction: 0.
    let c = Confusion::from_images(&some, &empty, th).unwrap();
    assert_eq!(
        c,
        Confusion {
            tp: 0,
            fp: 1,
            fn_: 0,
            tn: 3
        }
    );
    for m in standard_metrics() {
        assert_eq!(m.score_counts(&c), Some(0.0), "{}", m.name());
    }
    // Empty prediction, non-empty ground truth: 0.
    let c = Confusion::from_images(&empty, &some, th).unwrap();
    for m in standard_metrics() {
        assert_eq!(m.score_counts(&c), Some(0.0), "{}", m.name());
    }
    // Probabilities at or below the threshold count as empty.
    let faint = gray(2, 2, &[76, 10, 0, 0]);
    assert_eq!(Iou.score_images(&faint, &empty, th).unwrap(), 1.0);
}

#[test]
fn size_mismatch_is_an_error_naming_both_sizes() {
    let err = Confusion::from_images(
        &GrayImage::new(3, 2),
        &GrayImage::new(2, 3),
        Threshold::default(),
    )
    .unwrap_err();
    assert_eq!(
        err.to_string(),
        "prediction is 3x2 pixels but ground truth is 2x3"
    );
}

#[test]
fn metric_trait_is_object_safe_with_blanket_impls() {
    let c = Confusion {
        tp: 3,
        fp: 1,
        fn_: 0,
        tn: 4,
    };
    let boxed: Vec<Box<dyn Metric>> = vec![Box::new(Iou), Box::new(Dice)];
    let names: Vec<&str> = boxed.iter().map(|m| m.name()).collect();
    assert_eq!(names, ["iou", "dice"]);
    let arc = std::sync::Arc::new(Iou);
    assert_eq!(arc.score_counts(&c), Some(0.75));
    let by_ref: &dyn Metric = &Dice;
    assert_eq!(
        Metric::score_counts(&by_ref, &c),
        Some(6.0 / 7.0),
        "blanket impl for &M"
    );
    let sum: Confusion = [c, c].into_iter().sum();
    assert_eq!(sum.tp, 6);
}

// ---------------------------------------------------------------- reports

/// Three methods on two videos, clean and smoke, some occluded frames; scores by formula.
fn sample_report() -> Report {
    let mut frames = Vec::new();
    for video in ["video_2", "video_10"] {
        for i in 0..12 {
            frames.push(
                FrameInfo::new(video, format!("{i:03}"))
                    .with_smoke(i >= 6)
                    .with_occluded(i % 3 == 0),
            );
        }
    }
    let score = |k: usize, base: f64, spread: f64| -> Vec<f64> {
        (0..frames.len())
            .map(|i| {
                let smoke = if frames[i].smoke { 0.15 } else { 0.0 };
                let wobble = ((i * 7 + k * 3) % 11) as f64 / 10.0 * spread;
                (base - smoke + wobble).clamp(0.0, 1.0)
            })
            .collect()
    };
    let mut r = Report::new("IoU", frames.clone());
    r.add_method("TernausNet", score(1, 0.70, 0.12)).unwrap();
    r.add_method("RASNet", score(2, 0.76, 0.10)).unwrap();
    r.add_method("proposed", score(3, 0.84, 0.08)).unwrap();
    r.set_reference("proposed").unwrap();
    r
}

fn golden_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures")
        .join(name)
}

/// Compares with the golden file; `KINSEG_BLESS=1` rewrites it.
fn check_golden(name: &str, got: &str) {
    let path = golden_path(name);
    if std::env::var_os("KINSEG_BLESS").is_some() {
        std::fs::write(&path, got).unwrap();
    }
    let want = std::fs::read_to_string(&path).unwrap();
    assert_eq!(
        got,
        want,
        "golden file {} differs (KINSEG_BLESS=1 to update)",
        path.display()
    );
}

#[test]
fn markdown_table_layout_is_golden() {
    let table = sample_report().table(&Subset::paper()).unwrap();
    check_golden("table1_golden.md", &table.to_markdown());
}

#[test]
fn table_structure_and_paired_tests() {
    let r = sample_report();
    let table = r.table(&Subset::paper()).unwrap();
    let labels: Vec<&str> = table.sections.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(labels, ["no smoke", "smoke", "occluded frames"]);
    let rows: Vec<&str> = table.sections[0]
        .rows
        .iter()
        .map(|r| r.label.as_str())
        .collect();
    assert_eq!(
        rows,
        ["video_2", "video_10", "overall"],
        "natural order, overall last"
    );
    let overall = &table.sections[0].rows[2];
    assert_eq!(overall.n, 12);
    // Cells agree with Summary/wilcoxon on the same frames.
    let idx: Vec<usize> = (0..24).filter(|&i| !r.frames()[i].smoke).collect();
    let pick = |m: &str| -> Vec<f64> { idx.iter().map(|&i| r.scores(m).unwrap()[i]).collect() };
    assert_eq!(
        overall.cells[0].summary,
        Summary::of(&pick("TernausNet")).unwrap()
    );
    let w = wilcoxon(&pick("TernausNet"), &pick("proposed")).unwrap();
    assert_eq!(overall.cells[0].vs_reference, Some(w));
    assert_eq!(overall.cells[2].vs_reference, None, "reference has no test");
    // Subsets without frames disappear.
    let only = r
        .table(&[Subset::new("none", Some(true), Some(false)), Subset::all()])
        .unwrap();
    assert_eq!(only.sections.len(), 2);
    let empty = r
        .table(&[Subset::new("nothing", None, Some(true)).clone()])
        .unwrap();
    assert_eq!(empty.sections.len(), 1);
}

#[test]
fn csv_and_json_outputs() {
    let table = sample_report().table(&Subset::paper()).unwrap();
    let csv = table.to_csv();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(
        lines[0],
        "metric,section,video,method,n,mean,std,median,q1,q3,iqr,reference,statistic,p_value,test"
    );
    // 3 sections x 3 rows x 3 methods
    assert_eq!(lines.len(), 1 + 27);
    assert!(lines[1].starts_with("IoU,no smoke,video_2,TernausNet,6,"));
    assert!(lines.iter().all(|l| l.split(',').count() == 15));
    let json: Value = serde_json::from_str(&table.to_json().unwrap()).unwrap();
    assert_eq!(json["reference"], "proposed");
    let cell = &json["sections"][0]["rows"][2]["cells"][1];
    assert_eq!(cell["method"], "RASNet");
    assert!(cell["summary"]["median"].is_f64());
    assert!(cell["vs_reference"]["p_value"].is_f64());
    assert!(json["sections"][0]["rows"][2]["cells"][2]["vs_reference"].is_null());
}

#[test]
fn report_rejects_bad_input() {
    let mut r = Report::new(
        "IoU",
        vec![FrameInfo::new("v", "0"), FrameInfo::new("v", "1")],
    );
    assert!(matches!(
        r.add_method("a", vec![1.0]),
        Err(MetricsError::LengthMismatch { .. })
    ));
    assert!(matches!(
        r.add_method("a", vec![1.0, f64::NAN]),
        Err(MetricsError::NonFinite { index: 1, .. })
    ));
    r.add_method("a", vec![1.0, 0.5]).unwrap();
    assert!(matches!(
        r.add_method("a", vec![1.0, 0.5]),
        Err(MetricsError::DuplicateMethod(_))
    ));
    assert!(matches!(
        r.set_reference("b"),
        Err(MetricsError::UnknownMethod(_))
    ));
}

#[test]
fn p_value_and_cell_formatting() {
    assert_eq!(format_p(0.04213), "0.042");
    assert_eq!(format_p(1.0), "1.000");
    assert_eq!(format_p(0.000123), "1.2e-4");
    assert_eq!(format_p(f64::NAN), "n/a");
    let s = Summary::of(&[0.8849, 0.9, 0.7]).unwrap();
    assert_eq!(format_median_iqr(&s), "88.49 / 10.00");
}

// ---------------------------------------------------------------- plots and overlays

/// Minimal XML well-formedness check: balanced tags, one root `<svg>`.
fn assert_well_formed_svg(svg: &str) {
    let body = svg.trim();
    assert!(body.ends_with("</svg>"), "SVG ends with </svg>");
    let mut stack: Vec<String> = Vec::new();
    let mut roots = 0;
    let mut rest = body;
    while let Some(start) = rest.find('<') {
        let after = &rest[start + 1..];
        if let Some(stripped) = after.strip_prefix("!--") {
            let end = stripped.find("-->").expect("comment closed");
            rest = &stripped[end + 3..];
            continue;
        }
        let end = after.find('>').expect("tag closed");
        let tag = &after[..end];
        rest = &after[end + 1..];
        if tag.starts_with('?') || tag.starts_with('!') {
            continue;
        }
        if let Some(name) = tag.strip_prefix('/') {
            let open = stack.pop().expect("closing tag has an opening tag");
            assert_eq!(open, name.trim(), "tags nest");
        } else {
            let name: String = tag
                .chars()
                .take_while(|c| !c.is_whitespace() && *c != '/')
                .collect();
            if stack.is_empty() {
                roots += 1;
                assert_eq!(name, "svg", "root element");
            }
            if !tag.ends_with('/') {
                stack.push(name);
            }
        }
        assert!(!tag.contains('<'), "no '<' inside a tag");
    }
    assert!(stack.is_empty(), "unclosed tags: {stack:?}");
    assert_eq!(roots, 1);
}

#[test]
fn box_plots_are_valid_svg_and_png() {
    let dir = tempfile::tempdir().unwrap();
    let r = sample_report();
    let opts = BoxPlotOptions::default();
    let svg_path = dir.path().join("box.svg");
    let png_path = dir.path().join("box.png");
    write_box_plot(&r, &Subset::clean(), &svg_path, &opts).unwrap();
    write_box_plot(&r, &Subset::smoke(), &png_path, &opts).unwrap();
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    assert_well_formed_svg(&svg);
    for label in [
        "video_2",
        "video_10",
        "overall",
        "TernausNet",
        "RASNet",
        "proposed",
        "IoU (%)",
    ] {
        assert!(
            svg.contains(&format!(">{label}<")) || svg.contains(label),
            "SVG names {label}"
        );
    }
    assert!(svg.contains("<rect"), "boxes are drawn");
    let png = image::open(&png_path).unwrap().to_rgb8();
    assert_eq!(png.dimensions(), (opts.width, opts.height));
    // Not blank: some pixels in each method colour, and some dark (text, axes).
    for c in &PALETTE[..3] {
        assert!(png.pixels().any(|p| p == c), "colour {c:?} present");
    }
    assert!(
        png.pixels().filter(|p| p.0.iter().all(|&v| v < 60)).count() > 500,
        "text and axes drawn"
    );
    // Deterministic.
    assert_eq!(box_plot_svg(&r, &Subset::clean(), &opts).unwrap(), svg);
    assert!(matches!(
        write_box_plot(&r, &Subset::clean(), &dir.path().join("box.jpg"), &opts),
        Err(MetricsError::UnsupportedFormat(_))
    ));
}

#[test]
fn box_stats_follow_tukey() {
    let b = BoxStats::of(&[1.0, 2.0, 3.0, 4.0, 5.0, 100.0]).unwrap();
    assert_eq!((b.q1, b.median, b.q3), (2.25, 3.5, 4.75));
    assert_eq!((b.whisker_low, b.whisker_high), (1.0, 5.0));
    assert_eq!(b.outliers, [100.0]);
}

fn square_mask(w: u32, h: u32, x0: u32, y0: u32, x1: u32, y1: u32) -> GrayImage {
    GrayImage::from_fn(w, h, |x, y| {
        Luma([if (x0..x1).contains(&x) && (y0..y1).contains(&y) {
            255
        } else {
            0
        }])
    })
}

#[test]
fn overlay_draws_outlines_in_each_colour() {
    let (w, h) = (120, 80);
    let frame = RgbImage::from_pixel(w, h, Rgb([90, 90, 90]));
    let a = square_mask(w, h, 60, 30, 100, 70);
    let b = square_mask(w, h, 70, 10, 110, 40);
    let red = Rgb([255, 0, 0]);
    let green = Rgb([0, 255, 0]);
    let layers = [
        OverlayLayer {
            name: "proposed",
            mask: &a,
            colour: red,
        },
        OverlayLayer {
            name: "ground truth",
            mask: &b,
            colour: green,
        },
    ];
    let opts = OverlayOptions {
        legend: false,
        ..OverlayOptions::default()
    };
    let img = overlay(&frame, &layers, &opts).unwrap();
    assert_eq!(*img.get_pixel(60, 50), red, "left edge of a");
    assert_eq!(*img.get_pixel(61, 50), red, "2 px thick");
    assert_eq!(
        *img.get_pixel(62, 50),
        frame.get_pixel(62, 50).to_owned(),
        "inside untouched"
    );
    assert_eq!(
        *img.get_pixel(59, 50),
        Rgb([90, 90, 90]),
        "outside untouched"
    );
    assert_eq!(*img.get_pixel(90, 10), green, "top edge of b");
    assert_eq!(*img.get_pixel(5, 5), Rgb([90, 90, 90]));
    // Outline thickness 2 of a 40x40 square: 40*40 - 36*36 pixels.
    let outline = mask_outline(&a, Threshold::default(), 2);
    assert_eq!(
        outline.pixels().filter(|p| p.0[0] == 255).count(),
        40 * 40 - 36 * 36
    );
    // A mask cut by the border is not outlined along the border.
    let cut = square_mask(w, h, 0, 0, 20, 20);
    let o = mask_outline(&cut, Threshold::default(), 1);
    assert_eq!(o.get_pixel(0, 5).0[0], 0);
    assert_eq!(o.get_pixel(19, 5).0[0], 255);

    // With the legend, written as PNG atomically, decodes back.
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("overlay.png");
    write_overlay(&path, &frame, &layers, &OverlayOptions::default()).unwrap();
    let back = image::open(&path).unwrap().to_rgb8();
    assert_eq!(back.dimensions(), (w, h));
    assert!(
        back.pixels().any(|p| p.0.iter().all(|&v| v > 200)),
        "legend text drawn in white"
    );
    let wrong = GrayImage::new(10, 10);
    let bad = [OverlayLayer {
        name: "x",
        mask: &wrong,
        colour: red,
    }];
    assert!(overlay(&frame, &bad, &opts).is_err());
}

// ---------------------------------------------------------------- folder evaluation

fn save(img: &GrayImage, path: &Path) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    img.save(path).unwrap();
}

#[test]
fn evaluate_dirs_scores_and_orders_frames() {
    let dir = tempfile::tempdir().unwrap();
    let (pred, gt) = (dir.path().join("pred"), dir.path().join("gt"));
    for (video, frame, shift) in [("v2", "10", 0), ("v2", "9", 2), ("v10", "0", 4)] {
        save(
            &square_mask(16, 16, 4, 4, 12, 12),
            &gt.join(video).join(format!("{frame}.png")),
        );
        save(
            &square_mask(16, 16, 4 + shift, 4, 12 + shift, 12),
            &pred.join(video).join(format!("{frame}.png")),
        );
    }
    std::fs::write(pred.join("v2/notes.txt"), "ignored").unwrap();
    let e = evaluate_dirs(&pred, &gt, Threshold::default(), &eval_metrics()).unwrap();
    assert_eq!(e.metrics, ["iou", "dice"]);
    let order: Vec<(&str, &str)> = e
        .frames
        .iter()
        .map(|f| (f.video.as_str(), f.frame.as_str()))
        .collect();
    assert_eq!(order, [("v2", "9"), ("v2", "10"), ("v10", "0")]);
    assert_eq!(e.frames[1].scores, [1.0, 1.0]);
    // shift 2: tp 6 * 8 = 48, fp = fn = 16: IoU 48 / 80, Dice 96 / 128.
    assert_eq!(e.frames[0].scores, [48.0 / 80.0, 96.0 / 128.0]);
    assert_eq!(
        e.frames[2].counts,
        Confusion {
            tp: 32,
            fp: 32,
            fn_: 32,
            tn: 160
        }
    );
    let json: Value = serde_json::from_str(&e.to_json().unwrap()).unwrap();
    let keys: Vec<&String> = json["per_video"].as_object().unwrap().keys().collect();
    assert_eq!(keys.len(), 2);
    assert_eq!(json["overall"]["iou"]["n"], 3);
    let md = e.to_markdown("prediction").unwrap();
    assert!(md.contains("### iou (%): all frames") && md.contains("### dice (%): all frames"));
}

#[test]
fn evaluate_dirs_names_every_unpaired_file() {
    let dir = tempfile::tempdir().unwrap();
    let (pred, gt) = (dir.path().join("pred"), dir.path().join("gt"));
    let m = square_mask(8, 8, 2, 2, 6, 6);
    save(&m, &pred.join("a/0.png"));
    save(&m, &gt.join("a/0.png"));
    save(&m, &pred.join("a/1.png")); // no ground truth
    save(&m, &gt.join("b/0.png")); // no prediction
    save(&m, &pred.join("a/2.png"));
    save(&square_mask(9, 8, 2, 2, 6, 6), &gt.join("a/2.png")); // size mismatch
    let err = evaluate_dirs(&pred, &gt, Threshold::default(), &eval_metrics()).unwrap_err();
    let MetricsError::Unpaired { problems } = &err else {
        panic!("expected Unpaired, got {err}");
    };
    assert_eq!(problems.len(), 3);
    let text = err.to_string();
    for needle in ["a/1.png", "b/0.png", "a/2.png", "8x8", "9x8"] {
        assert!(text.contains(needle), "{needle} named in:\n{text}");
    }
    let empty = tempfile::tempdir().unwrap();
    assert!(matches!(
        evaluate_dirs(
            empty.path(),
            empty.path(),
            Threshold::default(),
            &eval_metrics()
        ),
        Err(MetricsError::NoFrames { .. })
    ));
}

// ---------------------------------------------------------------- metric registry, image metrics

#[test]
fn registry_has_one_lowercase_name_per_metric() {
    for name in METRIC_NAMES {
        assert_eq!(metric_by_name(name).unwrap().name(), name);
    }
    let names: Vec<String> = standard_metrics()
        .iter()
        .map(|m| m.name().to_string())
        .collect();
    assert_eq!(names, ["iou", "dice", "precision", "recall"]);
    assert_eq!(EVAL_METRICS, ["iou", "dice"]);
    let err = metric_by_name("IoU").err().unwrap();
    assert_eq!(
        err.to_string(),
        "unknown metric \"IoU\"; known metrics: iou, dice, precision, recall, boundary-f1"
    );
    let err = metrics_by_name(&["dice", "iou", "dice"]).err().unwrap();
    assert_eq!(err.to_string(), "metric \"dice\" is given more than once");
    let picked = metrics_by_name(&["boundary-f1", "recall"]).unwrap();
    let picked: Vec<&str> = picked.iter().map(|m| m.name()).collect();
    assert_eq!(picked, ["boundary-f1", "recall"]);
}

/// A 12×9 mask with a 5×5 square on rows 2..=6 and columns 2 + dx ..= 6 + dx.
fn shifted_square(dx: u32) -> GrayImage {
    square_mask(12, 9, 2 + dx, 2, 7 + dx, 7)
}

#[test]
fn boundary_f1_of_shifted_squares_by_hand() {
    // A 5×5 square's boundary is its outer ring: 5·4 − 4 = 16 pixels. gt: columns 2..=6; pred: the same
    // square shifted right by s columns. Rows 2 and 6 of each ring are full (5 pixels), rows 3..=5 hold the
    // ring's two side columns.
    let gt = shifted_square(0);
    let th = Threshold::default();
    let f1 = |tol: u32, pred: &GrayImage| {
        BoundaryF1 { tolerance_px: tol }
            .score_images(pred, &gt, th)
            .unwrap()
    };
    // Identical masks: every boundary pixel matched at any tolerance.
    assert_eq!(f1(0, &gt), 1.0);
    // s = 1, tolerance 0 (same pixel): the pred ring's rows 2 and 6 hold columns 3..=7, of which 3..=6 are on
    // the gt ring (4 + 4 pixels); its side columns 3 and 7 on rows 3..=5 are not (gt's sides are 2 and 6).
    // P = 8/16, and by symmetry R = 8/16: F = 0.5.
    let s1 = shifted_square(1);
    assert_eq!(f1(0, &s1), 0.5);
    // s = 1, tolerance 1 (the 4-neighbourhood): pred (7, 2) and (7, 6) touch gt (6, ·); the side column 3 touches
    // gt column 2 and column 7 touches gt column 6. P = R = 16/16: F = 1.
    assert_eq!(f1(1, &s1), 1.0);
    // s = 2, tolerance 1: pred ring rows 2 and 6 hold columns 4..=8: 4..=6 on the gt ring, 7 next to gt's 6,
    // 8 two away: 4 + 4 matched. Side column 4 on rows 3 and 5 is next to gt's rows 2 and 6 (columns 2..=6):
    // 2 matched; (4, 4) is two away from everything; side column 8 on rows 3..=5 is two away from gt's column
    // 6. P = 10/16, R = 10/16 by mirror symmetry, F = 2PR / (P + R) = 10/16 = 0.625.
    let s2 = shifted_square(2);
    assert_eq!(f1(1, &s2), 0.625);
    // tolerance 2 reaches column 8 from column 6: everything matches.
    assert_eq!(f1(2, &s2), 1.0);
    // The registry's default is 2 px.
    assert_eq!(BoundaryF1::default().tolerance_px, 2);
    assert_eq!(
        metric_by_name("boundary-f1")
            .unwrap()
            .score_images(&s2, &gt, th)
            .unwrap(),
        1.0
    );
}

#[test]
fn boundary_f1_edge_cases() {
    let th = Threshold::default();
    let m = BoundaryF1 { tolerance_px: 0 };
    let empty = GrayImage::new(6, 4);
    let full = square_mask(6, 4, 0, 0, 6, 4);
    let square = square_mask(6, 4, 1, 1, 4, 3);
    // Both boundaries empty: 1. The image border is not a boundary, so a full mask has none.
    assert_eq!(m.score_images(&empty, &empty, th).unwrap(), 1.0);
    assert_eq!(m.score_images(&full, &full, th).unwrap(), 1.0);
    // One boundary empty: 0.
    assert_eq!(m.score_images(&full, &square, th).unwrap(), 0.0);
    assert_eq!(m.score_images(&square, &empty, th).unwrap(), 0.0);
    // Disjoint boundaries beyond the tolerance: P = R = 0, F = 0.
    let far = square_mask(12, 4, 8, 1, 11, 3);
    let near = square_mask(12, 4, 1, 1, 4, 3);
    assert_eq!(m.score_images(&far, &near, th).unwrap(), 0.0);
    // The prediction is thresholded like every metric: 76 is background, 77 tool at 0.3.
    let faint = GrayImage::from_fn(6, 4, |x, y| {
        Luma([if square.get_pixel(x, y)[0] != 0 {
            77
        } else {
            76
        }])
    });
    assert_eq!(m.score_images(&faint, &square, th).unwrap(), 1.0);
    let err = m
        .score_images(&GrayImage::new(3, 2), &GrayImage::new(2, 3), th)
        .unwrap_err();
    assert_eq!(
        err.to_string(),
        "prediction is 3x2 pixels but ground truth is 2x3"
    );
}

/// A metric of the images only: the fraction of prediction pixels whose byte equals the ground truth's.
#[derive(Debug)]
struct SameBytes;

impl Metric for SameBytes {
    fn name(&self) -> &str {
        "same-bytes"
    }
    fn score_images(&self, pred: &GrayImage, gt: &GrayImage, _: Threshold) -> Result<f64> {
        let same = pred.iter().zip(gt.iter()).filter(|(a, b)| a == b).count();
        Ok(same as f64 / pred.len() as f64)
    }
}

/// A metric with neither score.
#[derive(Debug)]
struct Nothing;

impl Metric for Nothing {
    fn name(&self) -> &str {
        "nothing"
    }
}

#[test]
fn image_only_metrics_keep_their_score_through_boxes_and_score_all() {
    // 3 of 4 bytes equal; the masks' IoU at 0.3 is 1 (both tool at pixel 0 only).
    let pred = gray(2, 2, &[200, 0, 0, 5]);
    let gt = gray(2, 2, &[200, 0, 0, 0]);
    let th = Threshold::default();
    assert_eq!(SameBytes.score_images(&pred, &gt, th).unwrap(), 0.75);
    assert_eq!(SameBytes.score_counts(&Confusion::default()), None);
    let boxed: Box<dyn Metric + Send + Sync> = Box::new(SameBytes);
    assert_eq!(boxed.score_images(&pred, &gt, th).unwrap(), 0.75);
    let arc: std::sync::Arc<dyn Metric> = std::sync::Arc::new(SameBytes);
    assert_eq!(arc.score_images(&pred, &gt, th).unwrap(), 0.75);
    let by_ref: &dyn Metric = &SameBytes;
    assert_eq!(Metric::score_images(&by_ref, &pred, &gt, th).unwrap(), 0.75);
    let metrics: Vec<Box<dyn Metric + Send + Sync>> = vec![
        Box::new(Iou),
        Box::new(SameBytes),
        Box::new(BoundaryF1 { tolerance_px: 0 }),
        Box::new(Dice),
    ];
    // Boundary: a single tool pixel is its own boundary in both masks: F = 1.
    assert_eq!(
        score_all(&metrics, &pred, &gt, th).unwrap(),
        [1.0, 0.75, 1.0, 1.0]
    );
    // A metric with neither score fails naming itself, directly and through score_all.
    let err = Nothing.score_images(&pred, &gt, th).unwrap_err();
    assert_eq!(
        err.to_string(),
        "metric \"nothing\" implements neither score_images nor score_counts"
    );
    assert!(matches!(
        score_all(&[Box::new(Nothing) as Box<dyn Metric>], &pred, &gt, th),
        Err(MetricsError::MetricWithoutScore(name)) if name == "nothing"
    ));
    assert!(score_all(&metrics, &pred, &GrayImage::new(1, 1), th).is_err());
}

#[test]
fn evaluate_dirs_with_chosen_metrics_names_them_everywhere() {
    let dir = tempfile::tempdir().unwrap();
    let (pred, gt) = (dir.path().join("pred"), dir.path().join("gt"));
    save(&shifted_square(0), &gt.join("v/0.png"));
    save(&shifted_square(1), &pred.join("v/0.png"));
    let metrics = metrics_by_name(&["boundary-f1", "precision"]).unwrap();
    let e = evaluate_dirs(&pred, &gt, Threshold::default(), &metrics).unwrap();
    assert_eq!(e.metrics, ["boundary-f1", "precision"]);
    // Boundary F1 at 2 px: 1 (see boundary_f1_of_shifted_squares_by_hand); precision 20/25.
    assert_eq!(e.frames[0].scores, [1.0, 20.0 / 25.0]);
    assert_eq!(e.scores("precision").unwrap(), [0.8]);
    let text = e.to_json().unwrap();
    let json: Value = serde_json::from_str(&text).unwrap();
    let frame_keys: Vec<&String> = json["per_frame"][0].as_object().unwrap().keys().collect();
    assert_eq!(frame_keys.len(), 4);
    // Keys in the evaluation's order (serde_json's Value sorts them: look at the text).
    let frame_text = &text[text.find("\"per_frame\"").unwrap()..];
    let at: Vec<usize> = ["\"video\"", "\"frame\"", "\"boundary-f1\"", "\"precision\""]
        .iter()
        .map(|k| frame_text.find(k).unwrap())
        .collect();
    assert!(at.windows(2).all(|w| w[0] < w[1]), "{frame_text}");
    assert_eq!(json["per_frame"][0]["precision"], 0.8);
    assert_eq!(json["overall"]["boundary-f1"]["median"], 1.0);
    assert_eq!(json["per_video"]["v"]["precision"]["n"], 1);
    let md = e.to_markdown("p").unwrap();
    let first = md.find("### boundary-f1 (%): all frames").unwrap();
    let second = md.find("### precision (%): all frames").unwrap();
    assert!(first < second, "{md}");
    assert!(md.contains("| overall | 1 | 80.00 / 0.00 |"), "{md}");
    assert!(matches!(
        e.report("iou", "p"),
        Err(MetricsError::UnknownMetric { name, .. }) if name == "iou"
    ));
    // No metrics, or one twice, is refused.
    let none: [Box<dyn Metric + Send + Sync>; 0] = [];
    assert!(evaluate_dirs(&pred, &gt, Threshold::default(), &none).is_err());
    assert!(matches!(
        evaluate_dirs(&pred, &gt, Threshold::default(), &[Iou, Iou]),
        Err(MetricsError::DuplicateMetric(name)) if name == "iou"
    ));
}

#[test]
fn evaluation_from_counts_needs_the_fast_path() {
    let c = Confusion {
        tp: 1,
        fp: 1,
        fn_: 2,
        tn: 0,
    };
    let frames = || vec![("v".to_string(), "0".to_string(), c)];
    let e = Evaluation::from_counts(Threshold::default(), &eval_metrics(), frames()).unwrap();
    // IoU 1 / 4, Dice 2 / 5.
    assert_eq!(e.frames[0].scores, [0.25, 0.4]);
    assert_eq!(e.overall().unwrap().get("dice").unwrap().median, 0.4);
    let err = Evaluation::from_counts(Threshold::default(), &[BoundaryF1::default()], frames())
        .unwrap_err();
    assert!(matches!(err, MetricsError::MetricWithoutScore(name) if name == "boundary-f1"));
}
