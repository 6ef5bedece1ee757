//! `kinseg fk`: forward kinematics of a PSM (Large Needle Driver) or the ECM.
//!
//! Prints the tip pose in the arm's base (RCM) frame in metres, as a row-major 4×4 matrix: for the PSM the dVRK
//! `measured_cp` point on the wrist-yaw axis with the tool-tip offset applied; for the ECM the camera with the
//! scope offset applied (dVRK camera convention: X left, Y up, Z forward).

use std::path::PathBuf;

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use kinseg_kinematics::dh::isometry_to_rows;
use kinseg_kinematics::dvrk_json::ecm_from_dvrk_json;
use kinseg_kinematics::readers::matrix::Layout;
use kinseg_kinematics::readers::read_trajectory;
use kinseg_kinematics::{ecm, ArmKind, Psm, Scope};

/// Which arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ArmArg {
    /// Patient-side manipulator with the Large Needle Driver: 6 joints (a 7th jaw value is accepted and ignored).
    Psm,
    /// Endoscope camera manipulator: 4 joints.
    Ecm,
}

/// Endoscope type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ScopeArg {
    /// 0° scope.
    Straight,
    /// 30° scope looking up.
    Up,
    /// 30° scope looking down.
    Down,
}

/// Matrix file layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LayoutArg {
    /// Rows are joints, columns are time steps (the paper's 7×N / 4×N).
    JointsByRows,
    /// Rows are time steps, columns are joints.
    JointsByColumns,
}

/// Arguments of `kinseg fk`.
#[derive(Debug, Args)]
pub struct FkArgs {
    /// The arm.
    #[arg(long, value_enum)]
    arm: ArmArg,
    /// Joint values, comma-separated (rad, rad, m, rad, …): 6 (or 7 with the jaw) for the PSM, 4 for the ECM.
    #[arg(
        long,
        allow_hyphen_values = true,
        conflicts_with = "file",
        required_unless_present = "file"
    )]
    q: Option<String>,
    /// A recording: the paper's joint matrix (7×N / 6×N for the PSM, 4×N for the ECM; N×7 … detected, or set
    /// --layout), or a `.csv` export of a `measured_js` topic.
    #[arg(long)]
    file: Option<PathBuf>,
    /// The matrix layout, required when the shape is ambiguous (e.g. 7×7).
    #[arg(long, value_enum, requires = "file")]
    layout: Option<LayoutArg>,
    /// The ECM's endoscope.
    #[arg(long, value_enum, default_value = "straight")]
    scope: ScopeArg,
    /// Accept joint values outside the joint limits.
    #[arg(long)]
    allow_out_of_limits: bool,
    /// The dVRK's arm kinematics file (sawIntuitiveResearchKit `share/kinematic/psm.json`) for another PSM model;
    /// needs --dvrk-tool.
    #[arg(long, requires = "dvrk_tool")]
    dvrk_arm: Option<PathBuf>,
    /// The dVRK's instrument file (`share/tool/*.json`) for another instrument; needs --dvrk-arm.
    #[arg(long, requires = "dvrk_arm")]
    dvrk_tool: Option<PathBuf>,
    /// The dVRK's ECM kinematics file (`share/kinematic/ecm.json`).
    #[arg(long)]
    dvrk_ecm: Option<PathBuf>,
}

fn parse_q(text: &str) -> anyhow::Result<Vec<f64>> {
    text.split(',')
        .enumerate()
        .map(|(i, s)| {
            let s = s.trim();
            s.parse::<f64>()
                .with_context(|| format!("--q value {}: {s:?} is not a number", i + 1))
        })
        .collect()
}

/// Runs `kinseg fk`.
pub fn run(args: &FkArgs) -> anyhow::Result<()> {
    let scope = match args.scope {
        ScopeArg::Straight => Scope::Straight,
        ScopeArg::Up => Scope::Up,
        ScopeArg::Down => Scope::Down,
    };
    if args.arm == ArmArg::Psm && args.scope != ScopeArg::Straight {
        bail!("--scope applies to the ECM only; the PSM's tip is its tool tip");
    }
    let psm = match (&args.dvrk_arm, &args.dvrk_tool) {
        (Some(arm), Some(tool)) => Psm::from_dvrk_json(arm, tool)?,
        _ => Psm::large_needle_driver(),
    };
    let ecm_chain = match &args.dvrk_ecm {
        Some(file) => ecm_from_dvrk_json(file, scope)?,
        None => ecm(scope),
    };
    let arm_name = match args.arm {
        ArmArg::Psm => "psm",
        ArmArg::Ecm => "ecm",
    };
    let pose_of = |q: &[f64]| -> anyhow::Result<[[f64; 4]; 4]> {
        let pose = match args.arm {
            ArmArg::Psm => psm.tip(q)?,
            ArmArg::Ecm => ecm_chain.forward(q)?,
        };
        Ok(isometry_to_rows(&pose))
    };
    if let Some(text) = &args.q {
        let q = parse_q(text)?;
        let loc = |i: Option<usize>| match i {
            Some(i) => format!("--q value {}", i + 1),
            None => "--q".to_string(),
        };
        match args.arm {
            ArmArg::Psm => psm.check_joints(&q, args.allow_out_of_limits, &loc)?,
            ArmArg::Ecm => ecm_chain.check_joints(&q, args.allow_out_of_limits, &loc)?,
        }
        let out = serde_json::json!({ "arm": arm_name, "tip_in_base": pose_of(&q)? });
        println!("{out}");
        return Ok(());
    }
    let Some(path) = &args.file else {
        bail!("pass --q or --file");
    };
    let layout = args.layout.map(|l| match l {
        LayoutArg::JointsByRows => Layout::JointsByRows,
        LayoutArg::JointsByColumns => Layout::JointsByColumns,
    });
    let kind = match args.arm {
        ArmArg::Psm => ArmKind::Psm,
        ArmArg::Ecm => ArmKind::Ecm,
    };
    let trajectory = read_trajectory(path, kind, layout)?;
    match args.arm {
        ArmArg::Psm => trajectory.check_psm(&psm, args.allow_out_of_limits)?,
        ArmArg::Ecm => trajectory.check_chain(&ecm_chain, args.allow_out_of_limits)?,
    }
    let poses = (0..trajectory.num_steps())
        .map(|s| pose_of(trajectory.step(s).unwrap_or_default()))
        .collect::<anyhow::Result<Vec<_>>>()?;
    println!("{}", serde_json::to_value(poses)?);
    Ok(())
}
