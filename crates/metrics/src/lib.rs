//! kinseg-metrics: confusion counts, IoU/Dice, numpy-compatible statistics, the Wilcoxon signed-rank test,
//! tables in the layout of the paper's Table 1, box plots and overlay figures (SPEC §6).
//!
//! Numbers agree with numpy 2.x and scipy bit for bit where the algorithms allow it (see [`stats`] and
//! [`wilcoxon`](mod@wilcoxon)); the fixtures and the script that produced them live in `tests/fixtures/`.
//!
//! ```
//! use image::GrayImage;
//! use kinseg_metrics::{metric_by_name, score_all, Confusion, Metric, Iou, Threshold};
//!
//! let pred = GrayImage::from_raw(2, 2, vec![255, 200, 0, 0]).unwrap(); // 200/255 > 0.3: tool
//! let gt = GrayImage::from_raw(2, 2, vec![255, 0, 255, 0]).unwrap();
//! let c = Confusion::from_images(&pred, &gt, Threshold::default()).unwrap();
//! assert_eq!((c.tp, c.fp, c.fn_, c.tn), (1, 1, 1, 1));
//! assert_eq!(Iou.score_counts(&c), Some(1.0 / 3.0));
//! assert_eq!(Iou.score_images(&pred, &gt, Threshold::default()).unwrap(), 1.0 / 3.0);
//! let metrics = vec![metric_by_name("iou").unwrap(), metric_by_name("dice").unwrap()];
//! assert_eq!(score_all(&metrics, &pred, &gt, Threshold::default()).unwrap(), [1.0 / 3.0, 0.5]);
//! ```

#![warn(missing_docs)]

pub mod boundary;
pub mod confusion;
pub mod error;
pub mod eval;
pub mod io;
pub mod lines;
pub mod metric;
pub mod overlay;
pub mod plot;
pub mod report;
mod special;
pub mod stats;
pub mod wilcoxon;

pub use boundary::BoundaryF1;
pub use confusion::{Confusion, Threshold};
pub use error::{MetricsError, PairProblem, Result};
pub use eval::{eval_metrics, evaluate_dirs, Evaluation, FrameEval, MetricSummaries, EVAL_METRICS};
pub use io::{natural_cmp, write_atomic};
pub use lines::{
    line_plot_image, line_plot_svg, write_line_plot, Curve, CurveStyle, LinePlotOptions, Panel,
};
pub use metric::{
    metric_by_name, metrics_by_name, score_all, standard_metrics, Dice, Iou, Metric, Precision,
    Recall, METRIC_NAMES,
};
pub use overlay::{
    mask_outline, overlay, overlay_grid, write_overlay, GridOptions, OverlayLayer, OverlayOptions,
};
pub use plot::{
    box_plot_image, box_plot_svg, encode_png, method_colour, write_box_plot, write_png,
    BoxPlotOptions, BoxStats, PALETTE,
};
pub use report::{
    format_median_iqr, format_p, Cell, FrameInfo, Group, Report, Row, Section, Subset, Table,
    OVERALL,
};
pub use special::normal_cdf;
pub use stats::Summary;
pub use wilcoxon::{wilcoxon, wilcoxon_differences, Wilcoxon, WilcoxonMethod};
