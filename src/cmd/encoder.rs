//! `kinseg encoder`: runs a torchvision encoder (VGG-11 or ResNet-50, weights as safetensors) in eval mode on
//! the tensor named `input` (N×3×H×W, already normalised) of a safetensors file and writes its stage outputs,
//! so users can check a weight conversion against PyTorch: resnet50 `stem` (after conv1, bn1, ReLU; before the
//! max-pool) and `layer1` … `layer4`; vgg11 `conv1` … `conv5` (each after its stage's last ReLU). The encoder's
//! width is read from the file (stem channels / 64).

use std::path::PathBuf;

use anyhow::Context;
use clap::Args;
use kinseg_model::{run_encoder_files, EncoderArch};

/// Arguments of `kinseg encoder`.
#[derive(Debug, Args)]
pub struct EncoderArgs {
    /// resnet50 or vgg11.
    #[arg(long)]
    arch: String,
    /// Torchvision weights (safetensors; a `module.` prefix is stripped).
    #[arg(long)]
    weights: PathBuf,
    /// safetensors file with a tensor `input` (N×3×H×W, ImageNet-normalised).
    #[arg(long)]
    input: PathBuf,
    /// Output safetensors file with one tensor per stage.
    #[arg(long)]
    out: PathBuf,
}

/// Runs `kinseg encoder`.
pub fn run(args: &EncoderArgs) -> anyhow::Result<()> {
    let arch: EncoderArch = args.arch.parse()?;
    let shapes =
        run_encoder_files(arch, &args.weights, &args.input, &args.out).with_context(|| {
            format!(
                "running the {} encoder of {} on {}",
                args.arch,
                args.weights.display(),
                args.input.display()
            )
        })?;
    let names: Vec<String> = shapes.iter().map(|(k, d)| format!("{k} {d:?}")).collect();
    eprintln!("wrote {}: {}", args.out.display(), names.join(", "));
    Ok(())
}
