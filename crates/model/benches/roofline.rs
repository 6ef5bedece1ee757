//! The roofline of kinseg's CPU convolutions: how many GFLOP/s the main convolution shapes of the networks reach
//! (forward, gradient of the input, gradient of the weights, through kinseg's custom ops at batch 2), against what
//! this machine can do: the f32 matrix product of the `gemm` crate (through candle, 2048³, all cores, the better of
//! a measurement before and one after the convolutions) for the
//! compute roof and a streaming copy for the memory roof. Prints a Markdown table and writes an SVG
//! (log-log: arithmetic intensity in FLOP per byte moved at least once, GFLOP/s), so the remaining distance is
//! visible.
//!
//! `cargo bench -p kinseg-model --bench roofline [-- OUT.svg]` (default `docs/figures/roofline.svg` at the workspace
//! root). Best of 5 timed repetitions after one untimed; run it on a quiet machine.
//!
//! # Past runs
//! 2026-12-21, the 2-core AMD EPYC development VM (AVX-512), release, nothing else running. The first run: gemm f32
//! 2048³ 183.3 GFLOP/s, copy 22.2 GB/s, so every shape here is compute-bound (the knee is at 8.3 FLOP/byte; the
//! shapes have 25–518). GFLOP/s, and their share of that gemm rate:
//!
//! | convolution (batch 2) | forward | grad input | grad weight |
//! |---|---:|---:|---:|
//! | 3×3 64→64 @128×160 | 148.3 (81 %) | 157.6 (86 %) | 120.1 (66 %) |
//! | 3×3 256→256 @64×80 | 104.3 (57 %) | 100.3 (55 %) | 149.3 (81 %) |
//! | 1×1 256→64 @64×80 | 121.7 (66 %) | 124.7 (68 %) | 56.1 (31 %) |
//! | 7×7/2 3→64 @256×320 | 77.4 (42 %) | 81.1 (44 %) | 71.6 (39 %) |
//! | 3×3/2 128→128 @64×80 | 107.5 (59 %) | 111.4 (61 %) | 102.6 (56 %) |
//! | T4×4/2 128→32 @128×160 | 118.3 (65 %) | 110.2 (60 %) | 108.8 (59 %) |
//! | T3×3/2 256→32 @128×160 | 140.0 (76 %) | 99.1 (54 %) | 129.9 (71 %) |
//!
//! Three more runs over the next ten minutes measured the gemm at 67–87 GFLOP/s. In them single passes ran
//! between 11 and 157 GFLOP/s, some above the gemm rate of the same run. The VM's throughput moves by 2× from
//! minute to minute, so on it the shares are not trustworthy, and no figure was committed that day.
//!
//! 2026-12-22, a 2-core AMD EPYC VM with AVX2 but no AVX-512 (the VM's CPU changes between days), quiet: gemm f32 2048³ 159.8 GFLOP/s before the convolutions and 162.5 after (stable),
//! copy 27.3 GB/s. `docs/figures/roofline.svg` is this run's figure.
//!
//! | convolution (batch 2) | forward | grad input | grad weight |
//! |---|---:|---:|---:|
//! | 3×3 64→64 @128×160 | 136.5 (84 %) | 127.8 (79 %) | 125.7 (77 %) |
//! | 3×3 256→256 @64×80 | 159.4 (98 %) | 160.0 (99 %) | 160.5 (99 %) |
//! | 1×1 256→64 @64×80 | 160.1 (99 %) | 148.3 (91 %) | 116.2 (72 %) |
//! | 7×7/2 3→64 @256×320 | 101.7 (63 %) | 106.3 (65 %) | 95.1 (59 %) |
//! | 3×3/2 128→128 @64×80 | 129.1 (79 %) | 126.3 (78 %) | 120.6 (74 %) |
//! | T4×4/2 128→32 @128×160 | 81.0 (50 %) | 79.7 (49 %) | 86.3 (53 %) |
//! | T3×3/2 256→32 @128×160 | 132.2 (81 %) | 102.7 (63 %) | 142.4 (88 %) |
//!
//! Run this on a machine whose gemm rate is stable from run to run (the before and after rates say so).

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use candle_core::{Device, Tensor};
use kinseg_model::ops::conv::{ConvGeom, Job, Kernel};

#[path = "common/shapes.rs"]
mod shapes;
use shapes::CASES;

const BATCH: usize = 2;

/// `3×3/2 128→128 @64×80` (T for a transposed convolution).
fn label(c: &shapes::Case) -> String {
    let t = if c.transposed { "T" } else { "" };
    let s = if c.stride > 1 {
        format!("/{}", c.stride)
    } else {
        String::new()
    };
    format!(
        "{t}{0}×{0}{s} {1}→{2} @{3}×{4}",
        c.k, c.cin, c.cout, c.hw.0, c.hw.1
    )
}
const RUNS: usize = 5;

/// Best time (s) of `RUNS` calls after one untimed.
fn best_s(mut f: impl FnMut()) -> f64 {
    f();
    (0..RUNS)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min)
}

fn randn(shape: &[usize]) -> Tensor {
    Tensor::randn(0f32, 1.0, shape, &Device::Cpu).expect("randn")
}

/// A measured point: (label, job, FLOP per byte, GFLOP/s).
struct Point {
    case: String,
    job: &'static str,
    intensity: f64,
    gflops: f64,
}

fn main() {
    let out = std::env::args()
        .skip(1)
        .find(|a| !a.starts_with('-'))
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(concat!(
                env!("CARGO_MANIFEST_DIR"),
                "/../../docs/figures/roofline.svg"
            ))
        });
    let threads = rayon::current_num_threads();

    // Compute roof: the f32 gemm at 2048³, measured before and after the convolutions (the better of the two, so
    // that a moment of load or a clock change during one measurement does not lower the roof).
    let n = 2048;
    let (a, b) = (randn(&[n, n]), randn(&[n, n]));
    let gemm_gflops = || {
        let t = best_s(|| {
            std::hint::black_box(a.matmul(&b).expect("matmul"));
        });
        2.0 * (n as f64).powi(3) / t / 1e9
    };
    let peak_before = gemm_gflops();

    // Memory roof: copy 256 MiB (read + write).
    let len = 64 << 20;
    let src = vec![1.0f32; len];
    let mut dst = vec![0.0f32; len];
    let t = best_s(|| {
        dst.copy_from_slice(std::hint::black_box(&src));
        std::hint::black_box(&dst);
    });
    let bandwidth_gbs = 2.0 * (len * 4) as f64 / t / 1e9;

    let mut points = Vec::new();
    for c in CASES {
        let (layer, _vars) = c.layer();
        let x = randn(&[BATCH, c.cin, c.hw.0, c.hw.1]);
        let y = candle_core::Module::forward(&layer, &x).expect("forward");
        let dy = randn(y.dims());
        // The equivalent forward convolution (for a transposed one: from its output back to its input).
        let geom = if c.transposed {
            let (ho, wo) = (y.dim(2).expect("h"), y.dim(3).expect("w"));
            ConvGeom::new(BATCH, c.cout, ho, wo, c.cin, c.k, c.stride, c.pad).expect("geom")
        } else {
            ConvGeom::new(BATCH, c.cin, c.hw.0, c.hw.1, c.cout, c.k, c.stride, c.pad).expect("geom")
        };
        let g = geom;
        let flops = 2.0 * (g.n * g.cout * g.ho * g.wo * g.cin * g.k * g.k) as f64;
        // Bytes every job must move at least once: its input, output and weights, f32.
        let bytes = 4.0
            * (g.n * g.cin * g.h * g.w + g.n * g.cout * g.ho * g.wo + g.cout * g.cin * g.k * g.k)
                as f64;
        let kernel = |job| Kernel { job, geom };
        let w = layer.weight();
        let mut time = |job: &'static str, f: &mut dyn FnMut()| {
            let t = best_s(f);
            points.push(Point {
                case: label(c),
                job,
                intensity: flops / bytes,
                gflops: flops / t / 1e9,
            });
        };
        // For a transposed layer, its forward pass is the equivalent convolution's input gradient and vice versa;
        // the jobs here are named after the layer's own passes.
        if c.transposed {
            time("forward", &mut || {
                std::hint::black_box(
                    x.apply_op2_no_bwd(w, &kernel(Job::BackwardInput))
                        .expect("fwd"),
                );
            });
            time("grad input", &mut || {
                std::hint::black_box(dy.apply_op2_no_bwd(w, &kernel(Job::Forward)).expect("dx"));
            });
            time("grad weight", &mut || {
                std::hint::black_box(
                    dy.apply_op2_no_bwd(&x, &kernel(Job::BackwardWeight))
                        .expect("dw"),
                );
            });
        } else {
            time("forward", &mut || {
                std::hint::black_box(x.apply_op2_no_bwd(w, &kernel(Job::Forward)).expect("fwd"));
            });
            time("grad input", &mut || {
                std::hint::black_box(
                    dy.apply_op2_no_bwd(w, &kernel(Job::BackwardInput))
                        .expect("dx"),
                );
            });
            time("grad weight", &mut || {
                std::hint::black_box(
                    x.apply_op2_no_bwd(&dy, &kernel(Job::BackwardWeight))
                        .expect("dw"),
                );
            });
        }
    }

    let peak_after = gemm_gflops();
    let peak_gflops = peak_before.max(peak_after);
    println!(
        "{threads} threads; gemm f32 2048³: {peak_gflops:.1} GFLOP/s (before the convolutions {peak_before:.1}, after \
         {peak_after:.1}); copy: {bandwidth_gbs:.1} GB/s\n"
    );
    println!("| convolution (batch {BATCH}) | pass | FLOP/byte | GFLOP/s | of the gemm peak | of the roof |");
    println!("|---|---|---:|---:|---:|---:|");
    for p in &points {
        let roof = peak_gflops.min(bandwidth_gbs * p.intensity);
        println!(
            "| {} | {} | {:.1} | {:.1} | {:.0} % | {:.0} % |",
            p.case,
            p.job,
            p.intensity,
            p.gflops,
            100.0 * p.gflops / peak_gflops,
            100.0 * p.gflops / roof
        );
    }
    let svg = roofline_svg(&points, peak_gflops, bandwidth_gbs, threads);
    if let Some(dir) = out.parent() {
        std::fs::create_dir_all(dir).expect("figure folder");
    }
    let tmp = out.with_extension("svg.tmp");
    std::fs::write(&tmp, svg).expect("write the figure");
    std::fs::rename(&tmp, &out).expect("move the figure into place");
    println!("\nwrote {}", out.display());
}

/// Log-log roofline: x = FLOP/byte, y = GFLOP/s; the roof `min(peak, bandwidth · x)`, one marker per pass.
fn roofline_svg(points: &[Point], peak: f64, bandwidth: f64, threads: usize) -> String {
    let (w, h) = (820.0, 520.0);
    let (left, right, top, bottom) = (70.0, 200.0, 40.0, 60.0);
    let (x0, x1) = (1.0f64, 1000.0f64);
    let y1 = 10f64.powf((peak * 1.5).log10().ceil());
    let y0 = y1 / 1000.0;
    let px =
        |x: f64| left + (x.log10() - x0.log10()) / (x1.log10() - x0.log10()) * (w - left - right);
    let py =
        |y: f64| top + (y1.log10() - y.log10()) / (y1.log10() - y0.log10()) * (h - top - bottom);
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r#"<rect width="{w}" height="{h}" fill="white"/>"#);
    let _ = writeln!(
        s,
        r#"<text x="{}" y="22" font-size="14">Roofline of kinseg's CPU convolutions ({threads} threads, batch {BATCH})</text>"#,
        left
    );
    // Grid and axes (decades).
    let mut x = x0;
    while x <= x1 * 1.0001 {
        let _ = writeln!(
            s,
            r##"<line x1="{0:.1}" y1="{1:.1}" x2="{0:.1}" y2="{2:.1}" stroke="#ddd"/><text x="{0:.1}" y="{3:.1}" text-anchor="middle">{4}</text>"##,
            px(x),
            top,
            h - bottom,
            h - bottom + 16.0,
            x
        );
        x *= 10.0;
    }
    let mut y = y0;
    while y <= y1 * 1.0001 {
        let _ = writeln!(
            s,
            r##"<line x1="{0:.1}" y1="{1:.1}" x2="{2:.1}" y2="{1:.1}" stroke="#ddd"/><text x="{3:.1}" y="{4:.1}" text-anchor="end">{5}</text>"##,
            left,
            py(y),
            w - right,
            left - 6.0,
            py(y) + 4.0,
            y
        );
        y *= 10.0;
    }
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">arithmetic intensity (FLOP per byte moved at least once)</text>"#,
        left + (w - left - right) / 2.0,
        h - 18.0
    );
    let _ = writeln!(
        s,
        r#"<text transform="translate(18 {:.1}) rotate(-90)" text-anchor="middle">GFLOP/s</text>"#,
        top + (h - top - bottom) / 2.0
    );
    // The roof.
    let knee = peak / bandwidth;
    let mut path = format!("M {:.1} {:.1}", px(x0), py(bandwidth * x0));
    if knee > x0 && knee < x1 {
        let _ = write!(path, " L {:.1} {:.1}", px(knee), py(peak));
    }
    let _ = write!(path, " L {:.1} {:.1}", px(x1), py(peak.min(bandwidth * x1)));
    let _ = writeln!(
        s,
        r##"<path d="{path}" fill="none" stroke="#333" stroke-width="2"/>"##
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}">gemm f32 2048³: {peak:.0} GFLOP/s</text>"#,
        px(x1) - 170.0,
        py(peak) - 6.0
    );
    let _ = writeln!(
        s,
        r#"<text x="{:.1}" y="{:.1}">copy: {bandwidth:.1} GB/s</text>"#,
        px(x0) + 6.0,
        py(bandwidth * x0 * 1.6) - 4.0
    );
    // Points: colour by pass.
    let colours = [
        ("forward", "#1f77b4"),
        ("grad input", "#ff7f0e"),
        ("grad weight", "#2ca02c"),
    ];
    for p in points {
        let colour = colours
            .iter()
            .find(|(j, _)| *j == p.job)
            .map_or("#000", |(_, c)| *c);
        let _ = writeln!(
            s,
            r#"<circle cx="{:.1}" cy="{:.1}" r="4" fill="{colour}"><title>{} {}: {:.1} GFLOP/s</title></circle>"#,
            px(p.intensity.clamp(x0, x1)),
            py(p.gflops.clamp(y0, y1)),
            p.case,
            p.job,
            p.gflops
        );
    }
    // Legend: passes, then the shapes in order.
    for (i, (job, colour)) in colours.iter().enumerate() {
        let yy = top + 10.0 + 18.0 * i as f64;
        let _ = writeln!(
            s,
            r#"<circle cx="{:.1}" cy="{yy:.1}" r="4" fill="{colour}"/><text x="{:.1}" y="{:.1}">{job}</text>"#,
            w - right + 16.0,
            w - right + 26.0,
            yy + 4.0
        );
    }
    for (i, c) in CASES.iter().enumerate() {
        let yy = top + 80.0 + 16.0 * i as f64;
        let _ = writeln!(
            s,
            r#"<text x="{:.1}" y="{yy:.1}" font-size="10">{}</text>"#,
            w - right + 10.0,
            c.name
        );
    }
    s.push_str("</svg>\n");
    s
}
