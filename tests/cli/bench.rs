//! `kinseg bench --infer`: one JSON line per network and batch size (frames per second = batch / median
//! forward time), then the dual network's end-to-end latency from joint values (its parts add up to the total
//! with one run); `--model` restricts it to one network; options that make no sense with it are refused.

#![allow(clippy::unwrap_used)]

use crate::common::kinseg;

fn lines(out: &str) -> Vec<serde_json::Value> {
    out.lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l}: {e}")))
        .collect()
}

#[test]
fn infer_reports_every_network_at_both_batch_sizes_and_the_dual_end_to_end() {
    let small = [
        "--width", "0.125", "--size", "64x64", "--runs", "1", "--warmup", "0",
    ];
    let mut args = vec!["bench", "--infer"];
    args.extend(small);
    let (code, out, err) = kinseg(&args);
    assert_eq!(code, 0, "{err}");
    let rows = lines(&out);
    assert_eq!(
        rows.len(),
        13,
        "5 networks × 2 batch sizes + 3 end to end (the three mask readers):\n{out}"
    );
    let mut seen = Vec::new();
    for r in &rows[..10] {
        let batch = r["batch"].as_u64().unwrap() as f64;
        let ms = r["forward_ms_median"].as_f64().unwrap();
        let fps = r["frames_per_s"].as_f64().unwrap();
        assert!(ms > 0.0, "{r}");
        assert!((fps - batch * 1e3 / ms).abs() <= 1e-9 * fps, "{r}");
        assert_eq!(r["size"], "64x64");
        seen.push((
            r["model"].as_str().unwrap().to_string(),
            r["batch"].as_u64().unwrap(),
        ));
    }
    for model in ["ternausnet11", "rasnet", "dual", "dual-paper", "dual-vgg"] {
        for batch in [1, 8] {
            assert!(
                seen.contains(&(model.to_string(), batch)),
                "{model} batch {batch}: {seen:?}"
            );
        }
    }
    for (row, model) in [(11, "dual-paper"), (12, "dual-vgg")] {
        assert_eq!(rows[row]["model"], model);
        assert_eq!(rows[row]["end_to_end"], true);
    }
    let e = &rows[10];
    assert_eq!(e["model"], "dual");
    assert_eq!(e["end_to_end"], true);
    assert_eq!(e["frame_size"], "720x576");
    let (render, network, total) = (
        e["render_ms_median"].as_f64().unwrap(),
        e["network_ms_median"].as_f64().unwrap(),
        e["total_ms_median"].as_f64().unwrap(),
    );
    assert!(render > 0.0 && network > 0.0, "{e}");
    // One run: the medians are the run's own times, and the parts add up to the whole.
    assert!((render + network - total).abs() <= 1e-9 * total, "{e}");
    assert!(
        (e["frames_per_s"].as_f64().unwrap() - 1e3 / total).abs() <= 1e-9 / total * 1e3,
        "{e}"
    );

    let mut args = vec![
        "bench",
        "--infer",
        "--model",
        "rasnet",
        "--infer-batches",
        "2",
    ];
    args.extend(small);
    let (code, out, err) = kinseg(&args);
    assert_eq!(code, 0, "{err}");
    let rows = lines(&out);
    assert_eq!(rows.len(), 1, "{out}");
    assert_eq!(rows[0]["model"], "rasnet");
    assert_eq!(rows[0]["batch"], 2);
}

#[test]
fn infer_refuses_what_it_does_not_use() {
    let (code, _, err) = kinseg(&["bench", "--infer", "--train"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--train"), "{err}");
    let (code, _, err) = kinseg(&["bench", "--infer", "--infer-batches", "1,0"]);
    assert_ne!(code, 0, "{err}");
    assert!(err.contains("--infer-batches 0"), "{err}");
    let (code, _, err) = kinseg(&["bench", "--infer-batches", "1"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--infer"), "{err}");
    let (code, _, err) = kinseg(&["bench"]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("--model"), "{err}");
}
