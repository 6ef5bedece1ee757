//! `kinseg fk`: forward kinematics of a PSM (Large Needle Driver) or the ECM, or of any link of a URDF robot.
//!
//! Prints the tip pose in the arm's base (RCM) frame in metres, as a row-major 4×4 matrix: for the PSM the dVRK
//! `measured_cp` point on the wrist-yaw axis with the tool-tip offset applied; for the ECM the camera with the
//! scope offset applied (dVRK camera convention: X left, Y up, Z forward).

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::{bail, Context};
use clap::{Args, ValueEnum};
use kinseg_kinematics::dh::isometry_to_rows;
use kinseg_kinematics::dvrk_json::ecm_from_dvrk_json;
use kinseg_kinematics::readers::bag::read_arm_messages;
use kinseg_kinematics::readers::matrix::Layout;
use kinseg_kinematics::readers::{is_recording, read_trajectory};
use kinseg_kinematics::{
    ecm, ArmKind, ArmKinematics, DvrkJointMap, JointTrajectory, Psm, Scope, UrdfArm, UrdfRobot,
    DVRK_PSM_JOINTS,
};
use nalgebra::Isometry3;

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
    /// The arm (not with --urdf).
    #[arg(
        long,
        value_enum,
        required_unless_present = "urdf",
        conflicts_with = "urdf"
    )]
    arm: Option<ArmArg>,
    /// Joint values, comma-separated (rad, rad, m, rad, …): 6 (or 7 with the jaw) for the PSM, 4 for the ECM.
    #[arg(
        long,
        allow_hyphen_values = true,
        conflicts_with = "file",
        required_unless_present = "file"
    )]
    q: Option<String>,
    /// A recording: the paper's joint matrix (7×N / 6×N for the PSM, 4×N for the ECM; N×7 … detected, or set
    /// --layout), a `.csv` export of a `measured_js` topic, or a bag (ROS1 `.bag`, ROS 2 folder, `.mcap`,
    /// `.db3`: one pose per joint-state message of the arm, in message order).
    #[arg(long)]
    file: Option<PathBuf>,
    /// With a bag as --file: which arm (`PSM2`, `ECM`, …), needed only when the bag holds several of --arm's kind.
    #[arg(long, value_name = "NAME", requires = "file")]
    bag_arm: Option<String>,
    /// With a bag as --file: time messages by when the recorder received them, not by their header stamps.
    #[arg(long, requires = "file")]
    use_record_time: bool,
    /// The matrix layout, required when the shape is ambiguous (e.g. 7×7).
    #[arg(long, value_enum, requires = "file")]
    layout: Option<LayoutArg>,
    /// The ECM's endoscope.
    #[arg(long, value_enum, default_value = "straight")]
    scope: ScopeArg,
    /// Accept joint values outside the joint limits.
    #[arg(long)]
    allow_out_of_limits: bool,
    /// The dVRK's PSM kinematics for another PSM model: a 2.x arm file (sawIntuitiveResearchKit
    /// `share/kinematic/PSM.json`, `psm.json`, `PSM_Si.json`; needs --dvrk-tool), a 2.x arm configuration
    /// (`share/arm/*.json`; its fixed tool, if any, stands in for --dvrk-tool) or a 1.x combined file
    /// (`share/psm-large-needle-driver.json`, alone).
    #[arg(long)]
    dvrk_arm: Option<PathBuf>,
    /// The dVRK's 2.x instrument file (`share/tool/*.json`) for another instrument; needs --dvrk-arm.
    #[arg(long, requires = "dvrk_arm")]
    dvrk_tool: Option<PathBuf>,
    /// The dVRK's ECM kinematics file of any release (`share/kinematic/ECM.json`, `ecm.json`, `ECM_Si.json`, 1.x
    /// `share/ecm-straight.json`, or an arm configuration `share/arm/ECM_*.json`).
    #[arg(long)]
    dvrk_ecm: Option<PathBuf>,
    /// A robot description (URDF): prints the pose of --link in the URDF's root frame. --q takes the dVRK's joint
    /// order when the URDF's joints map to the dVRK's (recognised names or --urdf-joints), else the URDF's actuated
    /// joints in file order; or `NAME=VALUE,…` by URDF (or dVRK) joint name.
    #[arg(long, value_name = "FILE", conflicts_with_all = ["dvrk_arm", "dvrk_ecm", "layout"])]
    urdf: Option<PathBuf>,
    /// The URDF link whose pose to print (default: the tool-tip link of a dVRK arm).
    #[arg(long, value_name = "NAME", requires = "urdf")]
    link: Option<String>,
    /// Which URDF joint each dVRK joint drives, `outer_yaw=NAME,…,jaw=NAME*0.5`.
    #[arg(long, value_name = "MAP", requires = "urdf")]
    urdf_joints: Option<String>,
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
    if let Some(path) = &args.urdf {
        return run_urdf(args, path);
    }
    let Some(arm) = args.arm else {
        bail!("pass --arm psm|ecm (or --urdf FILE)");
    };
    let scope = match args.scope {
        ScopeArg::Straight => Scope::Straight,
        ScopeArg::Up => Scope::Up,
        ScopeArg::Down => Scope::Down,
    };
    if arm == ArmArg::Psm && args.scope != ScopeArg::Straight {
        bail!("--scope applies to the ECM only; the PSM's tip is its tool tip");
    }
    let psm = match &args.dvrk_arm {
        Some(arm) => Psm::from_dvrk_files(arm, args.dvrk_tool.as_deref())?,
        None => Psm::large_needle_driver(),
    };
    let ecm_chain = match &args.dvrk_ecm {
        Some(file) => ecm_from_dvrk_json(file, scope)?,
        None => ecm(scope),
    };
    let arm_name = match arm {
        ArmArg::Psm => "psm",
        ArmArg::Ecm => "ecm",
    };
    let pose_of = |q: &[f64]| -> anyhow::Result<[[f64; 4]; 4]> {
        let pose = match arm {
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
        match arm {
            ArmArg::Psm => psm.check_joints(&q, args.allow_out_of_limits, &loc)?,
            ArmArg::Ecm => ecm_chain.check_joints(&q, args.allow_out_of_limits, &loc)?,
        }
        let out = serde_json::json!({ "arm": arm_name, "tip_in_base": pose_of(&q)? });
        print_line(&out)?;
        return Ok(());
    }
    let Some(path) = &args.file else {
        bail!("pass --q or --file");
    };
    let layout = args.layout.map(|l| match l {
        LayoutArg::JointsByRows => Layout::JointsByRows,
        LayoutArg::JointsByColumns => Layout::JointsByColumns,
    });
    let kind = match arm {
        ArmArg::Psm => ArmKind::Psm,
        ArmArg::Ecm => ArmKind::Ecm,
    };
    let trajectory = read_recorded(args, path, kind, layout)?;
    match arm {
        ArmArg::Psm => trajectory.check_psm(&psm, args.allow_out_of_limits)?,
        ArmArg::Ecm => trajectory.check_chain(&ecm_chain, args.allow_out_of_limits)?,
    }
    let poses = (0..trajectory.num_steps())
        .map(|s| pose_of(trajectory.step(s).unwrap_or_default()))
        .collect::<anyhow::Result<Vec<_>>>()?;
    print_line(&serde_json::to_value(poses)?)?;
    Ok(())
}

/// `kinseg fk --urdf`: the pose of one link in the URDF's root frame, for `--q` (in order or by name) or every step
/// of a recording (dVRK order).
fn run_urdf(args: &FkArgs, path: &Path) -> anyhow::Result<()> {
    if args.scope != ScopeArg::Straight {
        bail!("--scope applies to the ECM's DH chain only, not to --urdf");
    }
    let robot = Arc::new(UrdfRobot::from_file(path)?);
    let map = match &args.urdf_joints {
        Some(text) => Some(DvrkJointMap::parse(&robot, text)?),
        None => DvrkJointMap::detect(&robot).ok(),
    };
    let arm = map
        .map(|m| UrdfArm::new(Arc::clone(&robot), m, Isometry3::identity()))
        .transpose()?;
    let link = match (&args.link, &arm) {
        (Some(name), _) => robot.require_link(name)?,
        (None, Some(arm)) => arm.tip_link,
        (None, None) => bail!(
            "{}: its joints are not the dVRK's, so there is no default tip link: pass --link NAME",
            path.display()
        ),
    };
    let link_name = robot.links()[link].name.clone();
    let pose_of = |urdf_q: &[f64]| -> anyhow::Result<[[f64; 4]; 4]> {
        Ok(isometry_to_rows(&robot.link_pose(urdf_q, link)?))
    };
    if let Some(text) = &args.q {
        let loc = |i: Option<usize>| match i {
            Some(i) => format!("--q value {}", i + 1),
            None => "--q".to_string(),
        };
        let urdf_q = if text.contains('=') {
            let pairs = parse_named_q(text)?;
            // dVRK names go through the joint map, URDF names straight in.
            let mut urdf_pairs = Vec::with_capacity(pairs.len());
            let mut dvrk = [None; 7];
            for (name, value) in pairs {
                match (DVRK_PSM_JOINTS.iter().position(|n| *n == name), &arm) {
                    (Some(k), Some(_)) => dvrk[k] = Some(value),
                    _ => urdf_pairs.push((name, value)),
                }
            }
            if dvrk.iter().any(Option::is_some) {
                let Some(arm) = &arm else {
                    bail!("--q: dVRK joint names need a URDF whose joints map to the dVRK's");
                };
                if let Some((name, _)) = urdf_pairs.first() {
                    bail!(
                        "--q: {name:?} is not one of the dVRK's joints ({}); give either dVRK joint names or the \
                         URDF's ({}), not both",
                        DVRK_PSM_JOINTS.join(", "),
                        robot.actuated_names().join(", ")
                    );
                }
                let missing: Vec<&str> = (0..6)
                    .filter(|&k| dvrk[k].is_none())
                    .map(|k| DVRK_PSM_JOINTS[k])
                    .collect();
                if !missing.is_empty() {
                    bail!("--q: no value for {}", missing.join(", "));
                }
                let q: Vec<f64> = dvrk.iter().map_while(|v| *v).collect();
                arm.check_joints(&q, args.allow_out_of_limits, &loc)?;
                arm.urdf_q(&q)?
            } else {
                let q = robot.q_from_names(&urdf_pairs)?;
                robot.check_q(&q, args.allow_out_of_limits, &loc)?;
                q
            }
        } else {
            let q = parse_q(text)?;
            match &arm {
                Some(arm) => {
                    arm.check_joints(&q, args.allow_out_of_limits, &loc)?;
                    arm.urdf_q(&q)?
                }
                None => {
                    robot.check_q(&q, args.allow_out_of_limits, &loc)?;
                    q
                }
            }
        };
        let out = serde_json::json!({
            "urdf": robot.name,
            "link": link_name,
            "link_in_root": pose_of(&urdf_q)?,
        });
        print_line(&out)?;
        return Ok(());
    }
    let Some(file) = &args.file else {
        bail!("pass --q or --file");
    };
    let Some(arm) = &arm else {
        bail!(
            "--file holds dVRK joint values; {} has no dVRK joint map (pass --urdf-joints)",
            path.display()
        );
    };
    let trajectory = read_recorded(args, file, ArmKind::Psm, None)?;
    trajectory.check_psm(arm, args.allow_out_of_limits)?;
    let poses = (0..trajectory.num_steps())
        .map(|s| pose_of(&arm.urdf_q(trajectory.step(s).unwrap_or_default())?))
        .collect::<anyhow::Result<Vec<_>>>()?;
    print_line(&serde_json::to_value(poses)?)?;
    Ok(())
}

/// Prints one line to stdout; a reader that closed the pipe early (`kinseg fk … | head`) is not an error.
fn print_line(value: &impl std::fmt::Display) -> anyhow::Result<()> {
    use std::io::Write;
    match writeln!(std::io::stdout().lock(), "{value}") {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => Err(e).context("writing to stdout"),
        _ => Ok(()),
    }
}

/// One arm's recording from `--file`: a bag (that arm's joint-state messages in message order, `--bag-arm` choosing
/// among several arms of its kind) or a matrix / CSV export.
fn read_recorded(
    args: &FkArgs,
    path: &Path,
    kind: ArmKind,
    layout: Option<Layout>,
) -> anyhow::Result<JointTrajectory> {
    if is_recording(path) {
        if layout.is_some() {
            bail!(
                "--layout is for joint matrices; {} is a bag",
                path.display()
            );
        }
        return Ok(read_arm_messages(path, kind, args.bag_arm.as_deref(), args.use_record_time)?.1);
    }
    if args.bag_arm.is_some() || args.use_record_time {
        bail!(
            "--bag-arm and --use-record-time are for bags; {} is not one (.bag, .mcap, .db3 or a ROS 2 bag folder)",
            path.display()
        );
    }
    Ok(read_trajectory(path, kind, layout)?)
}

/// Parses `NAME=VALUE,…`.
fn parse_named_q(text: &str) -> anyhow::Result<Vec<(String, f64)>> {
    text.split(',')
        .map(str::trim)
        .filter(|s| !s.is_empty())
        .map(|item| {
            let (name, value) = item
                .split_once('=')
                .with_context(|| format!("--q {item:?}: expected NAME=VALUE"))?;
            let v: f64 = value
                .trim()
                .parse()
                .with_context(|| format!("--q {item:?}: {:?} is not a number", value.trim()))?;
            Ok((name.trim().to_string(), v))
        })
        .collect()
}
