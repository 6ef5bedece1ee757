//! The `kinseg` command-line tool: a thin shell over the workspace's crates.
//!
//! Each subcommand lives in its own module under `cmd/`; `main` only parses, dispatches and prints the error
//! chain once. Every failure exits with code 2 and one message naming the file, value and expectation.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;

/// Kinematics-informed surgical tool segmentation for the da Vinci Research Kit.
#[derive(Debug, Parser)]
#[command(name = "kinseg", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Forward kinematics of a PSM (Large Needle Driver) or the ECM: tip pose in the arm's base frame.
    Fk(cmd::fk::FkArgs),
    /// Simulated tool masks from recorded kinematics: one PNG per time step (optionally part labels, depth).
    Render(cmd::render::RenderArgs),
    /// A real recording (ROS1 or ROS 2 bag) as a dataset: frames, joint values at each image's stamp, simulated
    /// masks and a manifest.
    Ingest(cmd::ingest::IngestArgs),
    /// IoU and Dice of predicted masks against ground truth, per video and overall (median / IQR).
    Eval(cmd::eval::EvalArgs),
    /// Green-screen ground truth: tool masks from the L1 difference of each frame to a tool-free background.
    Groundtruth(cmd::groundtruth::GroundTruthArgs),
    /// Agreement (IoU per frame, median / IQR) of two mask folders of the same motion.
    Agreement(cmd::groundtruth::AgreementArgs),
    /// Per video and PSM, the base pose (optionally joint-zero offsets) fitted so the rendered tool silhouettes
    /// agree with target masks (ground truth or predictions): corrected rig.toml files and a summary.
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// Seeded fBm smoke over a folder of frames.
    Smoke(cmd::smoke::SmokeArgs),
    /// A synthetic dVRK dataset: frames, green-screen ground truth, recorded kinematics, simulated masks.
    Synth(cmd::synth::SynthArgs),
    /// Train TernausNet-11, RASNet or the dual network; keeps the best checkpoint (safetensors + JSON sidecar).
    Train(cmd::train::TrainArgs),
    /// Probability PNGs of a checkpoint on a dataset split, at the ground truth's resolution.
    Predict(cmd::predict::PredictArgs),
    /// The paper's experiment end to end: train each network, test clean and with smoke, write the report.
    Compare(cmd::compare::CompareArgs),
    /// Median forward and training-step times of a network, as one JSON line.
    Bench(cmd::bench::BenchArgs),
    /// Stage outputs of a torchvision encoder (VGG-11, ResNet-50) on a given input, to check a conversion.
    Encoder(cmd::encoder::EncoderArgs),
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Fk(args) => cmd::fk::run(&args),
        Command::Render(args) => cmd::render::run(&args),
        Command::Ingest(args) => cmd::ingest::run(&args),
        Command::Eval(args) => cmd::eval::run(&args),
        Command::Groundtruth(args) => cmd::groundtruth::run(&args),
        Command::Agreement(args) => cmd::groundtruth::run_agreement(&args),
        Command::Calibrate(args) => cmd::calibrate::run(&args),
        Command::Smoke(args) => cmd::smoke::run(&args),
        Command::Synth(args) => cmd::synth::run(&args),
        Command::Train(args) => cmd::train::run(&args),
        Command::Predict(args) => cmd::predict::run(&args),
        Command::Compare(args) => cmd::compare::run(&args),
        Command::Bench(args) => cmd::bench::run(&args),
        Command::Encoder(args) => cmd::encoder::run(&args),
    }
}

/// The error and its causes joined by ": ", each cause once: library errors that print their `source` in their
/// own message (`{path}: {source}`) would otherwise repeat it.
fn error_chain(err: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in err.chain() {
        let text = cause.to_string();
        if out.contains(&text) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&text);
    }
    out
}

fn main() -> ExitCode {
    // Training and inference free and reallocate the same buffers every step: keep them in the process.
    kinseg_model::alloc::retain_freed_memory();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(err) => {
            // Help and version go to stdout with exit 0; usage errors exit 2 like every other failure.
            let code = if err.use_stderr() { 2 } else { 0 };
            let _ = err.print();
            return ExitCode::from(code);
        }
    };
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(err) => {
            eprintln!("error: {}", error_chain(&err));
            ExitCode::from(2)
        }
    }
}
