//! Progress bars for long commands: on stderr, hidden when stderr is not a terminal (CI, pipes).

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A bar of `total` steps labelled `what`; hidden when stderr is not a terminal.
pub fn progress_bar(total: u64, what: &str) -> ProgressBar {
    if !std::io::IsTerminal::is_terminal(&std::io::stderr()) {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::with_draw_target(Some(total), ProgressDrawTarget::stderr());
    if let Ok(style) =
        ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} ({per_sec}, eta {eta})")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar.set_message(what.to_string());
    bar
}

/// The progress of a training run: a bar per epoch, then one line per finished epoch, prefixed with
/// `prefix` (e.g. the network's name when several are trained in one command).
#[derive(Debug)]
pub struct TrainProgress {
    bar: ProgressBar,
    prefix: String,
    epochs: usize,
    /// The bars of trainings that run at the same time, drawn together.
    group: Option<MultiProgress>,
}

impl TrainProgress {
    /// A reporter for a run of `epochs` epochs.
    pub fn new(prefix: &str, epochs: usize) -> Self {
        Self {
            bar: ProgressBar::hidden(),
            prefix: prefix.to_string(),
            epochs,
            group: None,
        }
    }

    /// A reporter whose bars are drawn in `group`, with those of other trainings running at the same time.
    pub fn in_group(group: &MultiProgress, prefix: &str, epochs: usize) -> Self {
        Self {
            group: Some(group.clone()),
            ..Self::new(prefix, epochs)
        }
    }

    /// Shows one training event.
    pub fn on(&mut self, event: kinseg_model::TrainEvent) {
        use kinseg_model::TrainEvent;
        match event {
            TrainEvent::EpochStart { epoch, steps } => {
                self.bar.finish_and_clear();
                let bar = progress_bar(
                    steps as u64,
                    &format!("{}epoch {}/{}", self.prefix, epoch + 1, self.epochs),
                );
                self.bar = match &self.group {
                    Some(g) if !bar.is_hidden() => g.add(bar),
                    _ => bar,
                };
            }
            TrainEvent::Step { loss, iou, .. } => {
                self.bar.set_message(format!("loss {loss:.4} IoU {iou:.3}"));
                self.bar.inc(1);
            }
            TrainEvent::Epoch {
                epoch,
                train_loss,
                val_iou,
                improved,
            } => {
                self.bar.finish_and_clear();
                let line = format!(
                    "{}epoch {}: train loss {train_loss:.4}, validation IoU {val_iou:.4}{}",
                    self.prefix,
                    epoch + 1,
                    if improved { " (best)" } else { "" }
                );
                // Above the group's bars when they are drawn; a plain line otherwise (and in logs).
                match &self.group {
                    Some(g) if !g.is_hidden() && g.println(&line).is_ok() => {}
                    _ => eprintln!("{line}"),
                }
            }
        }
    }

    /// Clears the last bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
