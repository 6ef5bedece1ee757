//! Resampling onto one time grid: the grid [`super::read_recording`] samples every arm's topics at.

use crate::error::{KinematicsError, Result};
use crate::readers::csv::ns_to_seconds;

use super::{ArmSeries, TopicSeries, MAX_GRID_STEPS};

/// The common time grid (ns) of all arms' topics (see the module docs).
pub(super) fn time_grid(arms: &[ArmSeries], period_s: Option<f64>, file: &str) -> Result<Vec<u64>> {
    let topics: Vec<&TopicSeries> = arms.iter().flat_map(ArmSeries::topics).collect();
    let first = |s: &TopicSeries| s.first_ns();
    let last = |s: &TopicSeries| s.last_ns();
    let t0 = topics.iter().map(|s| first(s)).max().unwrap_or(0);
    let t1 = topics.iter().map(|s| last(s)).min().unwrap_or(0);
    if t0 > t1 {
        let ranges: Vec<String> = topics
            .iter()
            .map(|s| {
                format!(
                    "{} {:.3} … {:.3} s",
                    s.topic(),
                    ns_to_seconds(first(s)),
                    ns_to_seconds(last(s))
                )
            })
            .collect();
        return Err(KinematicsError::parse(
            file,
            format!("the topics have no time in common: {}", ranges.join("; ")),
        ));
    }
    match period_s {
        Some(p) => {
            if !(p.is_finite() && p > 0.0) {
                return Err(KinematicsError::invalid(
                    "period_s",
                    format!("{p} s is not a positive period"),
                ));
            }
            let step = (p * 1e9).round();
            if step < 1.0 {
                return Err(KinematicsError::invalid(
                    "period_s",
                    format!("{p} s is shorter than 1 ns"),
                ));
            }
            let span = t1 - t0;
            let steps = if step > span as f64 {
                1
            } else {
                span / (step as u64) + 1
            };
            if steps > MAX_GRID_STEPS as u64 {
                return Err(KinematicsError::invalid(
                    "period_s",
                    format!(
                        "{p} s over {:.1} s of recording gives {steps} time steps, more than {MAX_GRID_STEPS}",
                        span as f64 * 1e-9
                    ),
                ));
            }
            let step = step as u64;
            Ok((0..steps).map(|k| t0 + k * step).collect())
        }
        None => {
            let mut grid: Vec<u64> = arms
                .first()
                .map(|a| {
                    let mut t: Vec<u64> = a
                        .joints
                        .times_ns()
                        .iter()
                        .copied()
                        .filter(|&t| t0 <= t && t <= t1)
                        .collect();
                    t.sort_unstable();
                    t
                })
                .unwrap_or_default();
            grid.dedup();
            Ok(grid)
        }
    }
}

// ---------------------------------------------------------------------------------------------------------------
