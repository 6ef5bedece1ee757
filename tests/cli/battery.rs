//! The bad-input battery: for every subcommand, each class of bad input (missing file, unreadable file, wrong
//! format, wrong size or shape, NaN/inf, empty input, mismatched sets, unwritable output, conflicting options)
//! exits with code 2 and one message that names the file (or option) and the problem, with no panic, and leaves
//! no output file behind. Then a full disk (a small tmpfs where this runs as root and may mount, and a
//! file-size limit everywhere), which must fail the same way and leave no file that looks complete, and a
//! batch size that does not fit in memory.
//!
//! Tests run as root on the project's machines, so "unwritable" is an output path whose parent is a regular
//! file (permissions do not stop root), and "unreadable" is a folder given where a file is expected.

#![allow(clippy::unwrap_used)]

use crate::common::{kinseg, kinseg_env, s, synth_args, synth_dataset, write};

use std::path::{Path, PathBuf};
use std::process::Command;

/// One bad invocation and what it must produce.
struct Case {
    /// Subcommand.
    cmd: &'static str,
    /// Class of bad input.
    class: &'static str,
    /// Arguments after the subcommand.
    args: Vec<String>,
    /// Substrings the message must contain (case-insensitive): the file or option, and the problem.
    expect: Vec<String>,
    /// Paths that must not hold any file afterwards (missing, or folders without files).
    outputs: Vec<PathBuf>,
    /// Extra environment.
    env: Vec<(&'static str, String)>,
}

fn case<S: AsRef<str>>(
    cmd: &'static str,
    class: &'static str,
    args: &[S],
    expect: &[&str],
    outputs: &[&Path],
) -> Case {
    Case {
        cmd,
        class,
        args: args.iter().map(|a| a.as_ref().to_string()).collect(),
        expect: expect.iter().map(|e| e.to_string()).collect(),
        outputs: outputs.iter().map(|p| p.to_path_buf()).collect(),
        env: Vec::new(),
    }
}

/// `base` with the options of `extra` replacing those of the same name (`--flag value` pairs, or a lone
/// `--flag`), new ones appended.
fn merged(base: &[&str], extra: &[&str]) -> Vec<String> {
    fn pairs<'a>(args: &[&'a str]) -> Vec<(&'a str, Option<&'a str>)> {
        let mut v = Vec::new();
        let mut k = 0;
        while k < args.len() {
            let value = args.get(k + 1).filter(|a| !a.starts_with("--")).copied();
            v.push((args[k], value));
            k += if value.is_some() { 2 } else { 1 };
        }
        v
    }
    let mut out = pairs(base);
    for (flag, value) in pairs(extra) {
        match out.iter_mut().find(|(f, _)| *f == flag) {
            Some(slot) => slot.1 = value,
            None => out.push((flag, value)),
        }
    }
    out.into_iter()
        .flat_map(|(f, v)| std::iter::once(f.to_string()).chain(v.map(str::to_string)))
        .collect()
}

/// Every file under `p` (recursively); `p` itself when it is a file.
fn files_under(p: &Path) -> Vec<PathBuf> {
    if p.is_file() {
        return vec![p.to_path_buf()];
    }
    let mut v = Vec::new();
    if let Ok(rd) = std::fs::read_dir(p) {
        for e in rd.flatten() {
            v.extend(files_under(&e.path()));
        }
    }
    v.sort();
    v
}

/// Checks a stderr for the shape every failure must have: one `error:` message, no panic or backtrace.
fn check_message(err: &str) -> Result<(), String> {
    for bad in ["panicked", "RUST_BACKTRACE", "stack backtrace", "Aborted"] {
        if err.contains(bad) {
            return Err(format!("{bad:?} in stderr"));
        }
    }
    let messages = err.lines().filter(|l| l.starts_with("error")).count();
    if messages != 1 {
        return Err(format!("{messages} error messages, expected 1"));
    }
    Ok(())
}

/// Runs every case and fails once, listing every case that misbehaved.
fn run_cases(cases: &[Case]) {
    let mut failures = Vec::new();
    for c in cases {
        let mut args = vec![c.cmd.to_string()];
        args.extend(c.args.iter().cloned());
        let argv: Vec<&str> = args.iter().map(String::as_str).collect();
        let env: Vec<(&str, &str)> = c.env.iter().map(|(k, v)| (*k, v.as_str())).collect();
        let (code, _, err) = kinseg_env(&argv, &env);
        let mut problems = Vec::new();
        if code != 2 {
            problems.push(format!("exit code {code}, expected 2"));
        }
        if let Err(p) = check_message(&err) {
            problems.push(p);
        }
        let lower = err.to_lowercase();
        for e in &c.expect {
            if !lower.contains(&e.to_lowercase()) {
                problems.push(format!("message lacks {e:?}"));
            }
        }
        for out in &c.outputs {
            let left = files_under(out);
            if !left.is_empty() {
                problems.push(format!("left output files {left:?}"));
            }
        }
        if !problems.is_empty() {
            failures.push(format!(
                "{} / {}: {}\n    args: {:?}\n    stderr: {}",
                c.cmd,
                c.class,
                problems.join("; "),
                c.args,
                err.trim()
            ));
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} cases failed:\n{}",
        failures.len(),
        cases.len(),
        failures.join("\n")
    );
}

fn write_rgb(path: &Path, w: u32, h: u32, v: u8) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    image::RgbImage::from_pixel(w, h, image::Rgb([v, v / 2, 255 - v]))
        .save(path)
        .unwrap();
}

fn write_gray(path: &Path, w: u32, h: u32, v: u8) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    image::GrayImage::from_pixel(w, h, image::Luma([v]))
        .save(path)
        .unwrap();
}

/// A 7×N PSM matrix (rows = joints) with the yaw swept, inside the joint limits.
fn psm_matrix(n: usize) -> String {
    let q = [0.7, 0.0, 0.16, 0.2, 0.3, -0.2, 0.4];
    let mut s = String::new();
    for (j, v) in q.iter().enumerate() {
        let row: Vec<String> = (0..n)
            .map(|k| format!("{}", if j == 0 { v + 0.02 * k as f64 } else { *v }))
            .collect();
        s.push_str(&row.join(" "));
        s.push('\n');
    }
    s
}

const SMALL_CAMERA: &str =
    "fx = 138.56\nfy = 138.56\ncx = 80\ncy = 64\nwidth = 160\nheight = 128\n";

/// Inputs shared by the cases of one test.
struct Inputs {
    dir: tempfile::TempDir,
    /// A regular file: `blocker/x` cannot be created, even by root.
    blocker: PathBuf,
    garbage: String,
    empty: String,
    folder: String,
}

impl Inputs {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let blocker = dir.path().join("blocker");
        std::fs::write(&blocker, b"a regular file").unwrap();
        let garbage = dir.path().join("garbage.bin");
        std::fs::write(&garbage, b"\x00\xff\x13\x37 not text, not an image \xfe").unwrap();
        let empty = write(dir.path(), "empty.txt", "");
        let folder = dir.path().join("a_folder");
        std::fs::create_dir_all(&folder).unwrap();
        Self {
            blocker,
            garbage: s(&garbage),
            empty,
            folder: s(&folder),
            dir,
        }
    }

    fn p(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }

    fn unwritable(&self, name: &str) -> PathBuf {
        self.blocker.join(name)
    }
}

#[test]
fn fk_and_render_refuse_bad_input() {
    let i = Inputs::new();
    let d = i.dir.path();
    let psm = write(d, "psm.txt", &psm_matrix(4));
    let psm_short = write(d, "psm_short.txt", &psm_matrix(3));
    let five_rows = write(d, "five_rows.txt", "0 0\n0 0\n0.1 0.1\n0 0\n0 0\n");
    let nan = write(
        d,
        "nan.txt",
        &psm_matrix(2).replacen("0.3 0.3", "0.3 NaN", 1),
    );
    let inf = write(
        d,
        "inf.txt",
        &psm_matrix(2).replacen("0.3 0.3", "0.3 inf", 1),
    );
    let camera = write(d, "camera.toml", SMALL_CAMERA);
    let camera_nan = write(
        d,
        "camera_nan.toml",
        &SMALL_CAMERA.replace("138.56\nfy", "nan\nfy"),
    );
    let camera_bad = write(d, "camera_bad.toml", "fx = \"wide\"\n");
    let rig_bad = write(d, "rig_bad.toml", "[psm1]\nbase_in_world = 3\n");
    let tool_missing_mesh = write(
        d,
        "tool.toml",
        "[[parts]]\nmesh = \"no_such_mesh.stl\"\nframe = \"link4\"\nlabel = \"shaft\"\n",
    );
    let json_bad = write(d, "arm.json", "{ \"DH\": [ 1, 2");
    let missing = s(&i.p("no_such_recording.txt"));
    let out = i.p("masks");
    let o = s(&out);
    let unwritable = i.unwritable("masks");
    let render = |extra: &[&str]| merged(&["--camera", &camera, "--out", &o], extra);
    let r = |class: &'static str, extra: &[&str], expect: &[&str]| -> Case {
        case("render", class, &render(extra), expect, &[&out])
    };
    let cases = vec![
        case(
            "fk",
            "missing file",
            &["--arm", "psm", "--file", &missing],
            &[&missing, "no such file"],
            &[],
        ),
        case(
            "fk",
            "unreadable file",
            &["--arm", "psm", "--file", &i.folder],
            &[&i.folder, "directory"],
            &[],
        ),
        case(
            "fk",
            "wrong format",
            &["--arm", "psm", "--file", &i.garbage],
            &[&i.garbage, "utf-8"],
            &[],
        ),
        case(
            "fk",
            "wrong shape",
            &["--arm", "psm", "--file", &five_rows],
            &[&five_rows, "5×2"],
            &[],
        ),
        case(
            "fk",
            "NaN",
            &["--arm", "psm", "--file", &nan],
            &[&nan, "NaN", "finite"],
            &[],
        ),
        case(
            "fk",
            "inf",
            &["--arm", "psm", "--file", &inf],
            &[&inf, "finite"],
            &[],
        ),
        case(
            "fk",
            "NaN option",
            &["--arm", "psm", "--q", "0,nan,0.1,0,0,0"],
            &["--q value 2", "NaN"],
            &[],
        ),
        case(
            "fk",
            "wrong size option",
            &["--arm", "ecm", "--q", "0,0,0.1"],
            &["--q", "4"],
            &[],
        ),
        case(
            "fk",
            "empty input",
            &["--arm", "psm", "--file", &i.empty],
            &[&i.empty, "no values"],
            &[],
        ),
        case(
            "fk",
            "wrong format (dVRK JSON)",
            &[
                "--arm",
                "psm",
                "--q",
                "0,0,0.1,0,0,0",
                "--dvrk-arm",
                &json_bad,
                "--dvrk-tool",
                &json_bad,
            ],
            &[&json_bad],
            &[],
        ),
        case(
            "fk",
            "conflicting options",
            &["--arm", "psm", "--q", "0,0,0.1,0,0,0", "--file", &psm],
            &["--q", "cannot be used with", "--file"],
            &[],
        ),
        case(
            "fk",
            "conflicting options (scope)",
            &["--arm", "psm", "--q", "0,0,0.1,0,0,0", "--scope", "up"],
            &["--scope", "ECM only"],
            &[],
        ),
        r(
            "missing file",
            &["--psm1", &missing],
            &[&missing, "no such file"],
        ),
        r(
            "unreadable file",
            &["--psm1", &i.folder],
            &[&i.folder, "directory"],
        ),
        r(
            "wrong format (recording)",
            &["--psm1", &i.garbage],
            &[&i.garbage, "utf-8"],
        ),
        r(
            "wrong format (rig)",
            &["--psm1", &psm, "--rig", &rig_bad],
            &[&rig_bad],
        ),
        r(
            "wrong format (camera)",
            &["--psm1", &psm, "--camera", &camera_bad],
            &[&camera_bad, "1:6", "expected f64"],
        ),
        r(
            "missing file (tool mesh)",
            &["--psm1", &psm, "--tool", &tool_missing_mesh],
            &["no_such_mesh.stl"],
        ),
        r("wrong shape", &["--psm1", &five_rows], &[&five_rows, "5×2"]),
        r("NaN (recording)", &["--psm1", &nan], &[&nan, "NaN"]),
        r(
            "NaN (camera)",
            &["--psm1", &psm, "--camera", &camera_nan],
            &[&camera_nan, "fx"],
        ),
        r(
            "NaN option",
            &["--psm1", &psm, "--z-near-m", "NaN"],
            &["z_near_m", "NaN"],
        ),
        r(
            "empty input",
            &["--psm1", &i.empty],
            &[&i.empty, "no values"],
        ),
        r(
            "mismatched sets",
            &["--psm1", &psm, "--psm2", &psm_short],
            &["different lengths", &psm, &psm_short],
        ),
        r(
            "conflicting options (shard)",
            &["--psm1", &psm, "--shard-index", "3", "--num-shards", "2"],
            &["shard index 3"],
        ),
        r(
            "bad option",
            &["--psm1", &psm, "--supersample", "0"],
            &["supersample", "0"],
        ),
        case(
            "render",
            "unwritable output",
            &[
                "--psm1",
                &psm,
                "--camera",
                &camera,
                "--out",
                &s(&unwritable),
            ],
            &[&s(&unwritable), "not a directory"],
            &[&unwritable],
        ),
    ];
    run_cases(&cases);
}

/// The SurRoL PSM description the project ships.
fn surrol_urdf() -> String {
    s(&Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/data/surrol/psm/psm.urdf"))
}

#[test]
fn urdf_commands_refuse_bad_input() {
    let i = Inputs::new();
    let d = i.dir.path();
    let urdf = surrol_urdf();
    let psm = write(d, "psm.txt", &psm_matrix(4));
    let camera = write(d, "camera.toml", SMALL_CAMERA);
    let robot =
        |name: &str, body: &str| write(d, name, &format!("<robot name=\"r\">{body}</robot>"));
    let joint = |name: &str, ty: &str, parent: &str, child: &str, extra: &str| {
        format!(
            r#"<joint name="{name}" type="{ty}"><parent link="{parent}"/><child link="{child}"/>{extra}<limit lower="-1" upper="1" effort="1" velocity="1"/></joint>"#
        )
    };
    let links = r#"<link name="a"/><link name="b"/>"#;
    let cycle = robot(
        "cycle.urdf",
        &format!(
            "{links}{}{}",
            joint("ab", "revolute", "a", "b", ""),
            joint("ba", "revolute", "b", "a", "")
        ),
    );
    let floating = robot(
        "floating.urdf",
        &format!("{links}{}", joint("ab", "floating", "a", "b", "")),
    );
    let orphan = robot(
        "orphan.urdf",
        &format!("{links}{}", joint("xb", "revolute", "x", "b", "")),
    );
    let nan_origin = robot(
        "nan.urdf",
        &format!(
            "{links}{}",
            joint("ab", "revolute", "a", "b", r#"<origin xyz="0 nan 0"/>"#)
        ),
    );
    let plain = robot(
        "plain.urdf",
        &format!("{links}{}", joint("ab", "revolute", "a", "b", "")),
    );
    let base = Path::new(&urdf).parent().unwrap();
    let mesh_robot = |name: &str, mesh: &str, scale: &str| {
        write(
            d,
            name,
            &std::fs::read_to_string(&urdf)
                .unwrap()
                .replace(
                    "meshes/visual/tool_yaw_link.STL\"/>",
                    &format!("{mesh}\" scale=\"{scale}\"/>"),
                )
                .replace("\"meshes/", &format!("\"{}/meshes/", base.display())),
        )
    };
    // A copy of the shipped URDF whose yaw link names a mesh next to it: missing, absurdly scaled, or the
    // COLLADA file that trips mesh-loader's assertion.
    let repro = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("crates/render/tests/fixtures/collada-accessor-overrun.dae");
    std::fs::copy(&repro, d.join("overrun.dae")).unwrap();
    let missing_mesh = mesh_robot("missing_mesh.urdf", "no_such_link.stl", "1 1 1");
    let huge_scale = mesh_robot(
        "huge_scale.urdf",
        &s(&base.join("meshes/visual/tool_yaw_link.STL")),
        "1e6 1 1",
    );
    let overrun = mesh_robot("overrun.urdf", &s(&d.join("overrun.dae")), "1 1 1");
    let tool_overrun = write(
        d,
        "tool_overrun.toml",
        "[[parts]]\nmesh = \"overrun.dae\"\nframe = \"link4\"\nlabel = \"shaft\"\n",
    );
    let missing = s(&i.p("no_such_robot.urdf"));
    let out = i.p("masks");
    let o = s(&out);
    let fk =
        |class: &'static str, args: &[&str], expect: &[&str]| case("fk", class, args, expect, &[]);
    let r = |class: &'static str, extra: &[&str], expect: &[&str]| -> Case {
        case(
            "render",
            class,
            &merged(&["--psm1", &psm, "--camera", &camera, "--out", &o], extra),
            expect,
            &[&out],
        )
    };
    let q = "0,0,0.1,0,0,0";
    let cases = vec![
        fk(
            "missing file",
            &["--urdf", &missing, "--q", q],
            &[&missing, "no such file"],
        ),
        fk(
            "unreadable file",
            &["--urdf", &i.folder, "--q", q],
            &[&i.folder],
        ),
        fk(
            "wrong format",
            &["--urdf", &i.garbage, "--q", q],
            &[&i.garbage, "utf-8"],
        ),
        fk(
            "empty input",
            &["--urdf", &i.empty, "--q", q],
            &[&i.empty, "not a valid URDF"],
        ),
        fk(
            "cycle",
            &["--urdf", &cycle, "--link", "a", "--q", "0"],
            &[&cycle, "cycle"],
        ),
        fk(
            "unknown joint type",
            &["--urdf", &floating, "--link", "a", "--q", "0"],
            &[&floating, "type floating"],
        ),
        fk(
            "missing parent",
            &["--urdf", &orphan, "--link", "a", "--q", "0"],
            &[&orphan, "parent link \"x\""],
        ),
        fk(
            "NaN origin",
            &["--urdf", &nan_origin, "--link", "a", "--q", "0"],
            &[&nan_origin, "not finite"],
        ),
        fk(
            "unknown link",
            &["--urdf", &urdf, "--link", "elbow", "--q", q],
            &["no link \"elbow\""],
        ),
        fk(
            "wrong size option",
            &["--urdf", &urdf, "--q", "0,0"],
            &["--q", "6 or 7"],
        ),
        fk(
            "NaN option",
            &["--urdf", &urdf, "--q", "0,nan,0.1,0,0,0"],
            &["--q value 2", "NaN"],
        ),
        fk(
            "out of limits",
            &["--urdf", &urdf, "--q", "0,0,0.5,0,0,0"],
            &["outer_insertion", "outside its limits"],
        ),
        fk(
            "bad name",
            &["--urdf", &urdf, "--q", "outer_yaw=0,elbow=1"],
            &["elbow"],
        ),
        fk(
            "no tip link",
            &["--urdf", &plain, "--q", "0"],
            &[&plain, "--link"],
        ),
        fk(
            "no joint map for a recording",
            &["--urdf", &plain, "--link", "b", "--file", &psm],
            &[&plain, "--urdf-joints"],
        ),
        fk(
            "bad joint map",
            &["--urdf", &urdf, "--urdf-joints", "outer_yaw=nope", "--q", q],
            &["--urdf-joints", "nope"],
        ),
        fk(
            "conflicting options",
            &["--urdf", &urdf, "--arm", "psm", "--q", q],
            &["--urdf", "cannot be used with"],
        ),
        r(
            "missing file",
            &["--urdf", &missing],
            &[&missing, "no such file"],
        ),
        r(
            "missing file (mesh)",
            &["--urdf", &missing_mesh],
            &[
                &missing_mesh,
                "psm_tool_yaw_link",
                "no_such_link.stl",
                "does not exist",
            ],
        ),
        r(
            "absurd mesh scale",
            &["--urdf", &huge_scale],
            &[&huge_scale, "scale"],
        ),
        r(
            "mesh that trips the loader (URDF)",
            &["--urdf", &overrun],
            &["overrun.dae", "mesh loader failed"],
        ),
        r(
            "mesh that trips the loader (tool TOML)",
            &["--tool", &tool_overrun],
            &["overrun.dae", "mesh loader failed"],
        ),
        r(
            "unknown link",
            &["--urdf", &urdf, "--links", "elbow"],
            &["--links", "elbow"],
        ),
        r(
            "bad label",
            &["--urdf", &urdf, "--links", "psm_tool_yaw_link=blade"],
            &["--links", "blade"],
        ),
        r(
            "bad option",
            &["--urdf", &urdf, "--simplify-mm", "-1"],
            &["--simplify-mm", "-1"],
        ),
        r(
            "conflicting options",
            &["--urdf", &urdf, "--tool", &tool_overrun],
            &["--urdf", "--tool"],
        ),
        r(
            "no joint map",
            &["--urdf", &plain],
            &[&plain, "outer_yaw", "--urdf-joints"],
        ),
        case(
            "synth",
            "missing file",
            &[
                "--out",
                &s(&i.p("synth")),
                "--videos",
                "3",
                "--frames",
                "1",
                "--size",
                "64x64",
                "--urdf",
                &missing,
            ],
            &[&missing, "no such file"],
            &[&i.p("synth")],
        ),
    ];
    run_cases(&cases);
}

#[test]
fn image_commands_refuse_bad_input() {
    let i = Inputs::new();
    let d = i.dir.path();
    let bg = d.join("bg.png");
    write_rgb(&bg, 8, 8, 10);
    let bg_small = d.join("bg_small.png");
    write_rgb(&bg_small, 4, 4, 10);
    let frames = d.join("frames");
    write_rgb(&frames.join("f1.png"), 8, 8, 200);
    write_rgb(&frames.join("f2.png"), 8, 8, 10);
    let bad_frames = d.join("bad_frames");
    std::fs::create_dir_all(&bad_frames).unwrap();
    std::fs::write(bad_frames.join("f1.png"), b"not a png").unwrap();
    let empty_dir = d.join("empty_dir");
    std::fs::create_dir_all(&empty_dir).unwrap();
    let (ma, mb, mc) = (d.join("ma"), d.join("mb"), d.join("mc"));
    write_gray(&ma.join("f1.png"), 8, 8, 255);
    write_gray(&ma.join("f2.png"), 8, 8, 0);
    write_gray(&mb.join("f1.png"), 8, 8, 255);
    write_gray(&mb.join("f3.png"), 8, 8, 0);
    write_gray(&mc.join("f1.png"), 4, 4, 255);
    write_gray(&mc.join("f2.png"), 4, 4, 0);
    // eval layout: <video>/<frame>.png
    let (pred, gt, gt_other, pred_bad, pred_small) = (
        d.join("pred"),
        d.join("gt"),
        d.join("gt_other"),
        d.join("pred_bad"),
        d.join("pred_small"),
    );
    write_gray(&pred.join("v1/f1.png"), 8, 8, 255);
    write_gray(&gt.join("v1/f1.png"), 8, 8, 255);
    write_gray(&gt_other.join("v2/f1.png"), 8, 8, 255);
    std::fs::create_dir_all(pred_bad.join("v1")).unwrap();
    std::fs::write(pred_bad.join("v1/f1.png"), b"\x89PNG garbage").unwrap();
    write_gray(&pred_small.join("v1/f1.png"), 4, 4, 255);
    let (bg_s, frames_s, bad_s, empty_s) = (s(&bg), s(&frames), s(&bad_frames), s(&empty_dir));
    let missing = s(&i.p("no_such.png"));
    let missing_dir = s(&i.p("no_such_dir"));
    let out = i.p("out");
    let o = s(&out);
    let unwritable = i.unwritable("out");
    let u = s(&unwritable);
    let json = i.p("eval.json");
    let json_bad = i.unwritable("eval.json");
    let synth_out = i.p("synth");
    let so = s(&synth_out);
    let gt_case =
        |class, args: &[&str], expect: &[&str]| case("groundtruth", class, args, expect, &[&out]);
    let sm = |class, args: &[&str], expect: &[&str]| case("smoke", class, args, expect, &[&out]);
    let sy =
        |class, args: &[&str], expect: &[&str]| case("synth", class, args, expect, &[&synth_out]);
    let ev = |class, args: &[&str], expect: &[&str]| case("eval", class, args, expect, &[&json]);
    let cases = vec![
        gt_case(
            "missing file",
            &["--background", &missing, "--frames", &frames_s, "--out", &o],
            &[&missing, "no such file"],
        ),
        gt_case(
            "unreadable file",
            &[
                "--background",
                &i.folder,
                "--frames",
                &frames_s,
                "--out",
                &o,
            ],
            &[&i.folder, "directory"],
        ),
        gt_case(
            "wrong format",
            &[
                "--background",
                &i.garbage,
                "--frames",
                &frames_s,
                "--out",
                &o,
            ],
            &[&i.garbage, "png"],
        ),
        gt_case(
            "wrong format (frame)",
            &["--background", &bg_s, "--frames", &bad_s, "--out", &o],
            &["f1.png", "png"],
        ),
        gt_case(
            "wrong size",
            &[
                "--background",
                &s(&bg_small),
                "--frames",
                &frames_s,
                "--out",
                &o,
            ],
            &["f1.png", "8×8", "4×4"],
        ),
        gt_case(
            "missing folder",
            &["--background", &bg_s, "--frames", &missing_dir, "--out", &o],
            &[&missing_dir, "no such file"],
        ),
        gt_case(
            "empty input",
            &["--background", &bg_s, "--frames", &empty_s, "--out", &o],
            &[&empty_s, "no png"],
        ),
        case(
            "groundtruth",
            "unwritable output",
            &["--background", &bg_s, "--frames", &frames_s, "--out", &u],
            &[&u, "not a directory"],
            &[&unwritable],
        ),
        gt_case(
            "conflicting options (shard)",
            &[
                "--background",
                &bg_s,
                "--frames",
                &frames_s,
                "--out",
                &o,
                "--shard-index",
                "1",
            ],
            &["shard"],
        ),
        case(
            "agreement",
            "missing folder",
            &["--a", &missing_dir, "--b", &s(&mb)],
            &[&missing_dir, "no such file"],
            &[],
        ),
        case(
            "agreement",
            "mismatched sets",
            &["--a", &s(&ma), "--b", &s(&mb)],
            &["f2.png", "f3.png", "differ"],
            &[],
        ),
        case(
            "agreement",
            "wrong size",
            &["--a", &s(&ma), "--b", &s(&mc)],
            &["f1.png", "8"],
            &[],
        ),
        case(
            "agreement",
            "empty input",
            &["--a", &empty_s, "--b", &empty_s],
            &[&empty_s, "no png"],
            &[],
        ),
        case(
            "agreement",
            "wrong format",
            &["--a", &bad_s, "--b", &bad_s],
            &["f1.png", "png"],
            &[],
        ),
        sm(
            "missing folder",
            &["--in", &missing_dir, "--out", &o],
            &[&missing_dir, "no such file"],
        ),
        sm(
            "wrong format",
            &["--in", &bad_s, "--out", &o],
            &["f1.png", "png"],
        ),
        sm(
            "empty input",
            &["--in", &empty_s, "--out", &o],
            &[&empty_s, "no png"],
        ),
        sm(
            "NaN option",
            &["--in", &frames_s, "--out", &o, "--alpha", "NaN"],
            &["--alpha", "NaN"],
        ),
        sm(
            "conflicting options",
            &["--in", &frames_s, "--out", &frames_s],
            &["--out", "input folder"],
        ),
        case(
            "smoke",
            "unwritable output",
            &["--in", &frames_s, "--out", &u],
            &[&u, "not a directory"],
            &[&unwritable],
        ),
        sy(
            "wrong size",
            &["--out", &so, "--size", "0x64"],
            &["--size", "WIDTHxHEIGHT"],
        ),
        sy(
            "empty input",
            &["--out", &so, "--videos", "3", "--frames", "0"],
            &["--frames 0"],
        ),
        sy(
            "mismatched sets",
            &["--out", &so, "--videos", "2"],
            &["2 videos", "at least 3"],
        ),
        sy(
            "NaN option",
            &["--out", &so, "--base-error-mm", "NaN"],
            &["--base-error-mm", "NaN"],
        ),
        sy(
            "inf option",
            &["--out", &so, "--base-error-deg", "inf"],
            &["--base-error-deg", "inf"],
        ),
        sy(
            "conflicting options (shard)",
            &[
                "--out",
                &so,
                "--videos",
                "3",
                "--frames",
                "1",
                "--shard-index",
                "5",
                "--num-shards",
                "2",
            ],
            &["shard index 5"],
        ),
        case(
            "synth",
            "unwritable output",
            &[
                "--out",
                &s(&i.unwritable("synth")),
                "--videos",
                "3",
                "--frames",
                "1",
                "--size",
                "32x32",
            ],
            &[&s(&i.unwritable("synth")), "not a directory"],
            &[&i.unwritable("synth")],
        ),
        ev(
            "missing folder",
            &["--pred", &missing_dir, "--gt", &s(&gt), "--json", &s(&json)],
            &[&missing_dir, "no such file"],
        ),
        ev(
            "mismatched sets",
            &[
                "--pred",
                &s(&pred),
                "--gt",
                &s(&gt_other),
                "--json",
                &s(&json),
            ],
            &["cannot be paired", "v1/f1.png", "v2/f1.png"],
        ),
        ev(
            "wrong format",
            &[
                "--pred",
                &s(&pred_bad),
                "--gt",
                &s(&gt),
                "--json",
                &s(&json),
            ],
            &["v1/f1.png", "png"],
        ),
        ev(
            "wrong size",
            &[
                "--pred",
                &s(&pred_small),
                "--gt",
                &s(&gt),
                "--json",
                &s(&json),
            ],
            &["v1/f1.png", "4x4", "8x8"],
        ),
        ev(
            "empty input",
            &["--pred", &empty_s, "--gt", &empty_s, "--json", &s(&json)],
            &[&empty_s, "no `<video>/<frame>.png` frames"],
        ),
        ev(
            "NaN option",
            &[
                "--pred",
                &s(&pred),
                "--gt",
                &s(&gt),
                "--threshold",
                "NaN",
                "--json",
                &s(&json),
            ],
            &["--threshold", "NaN"],
        ),
        case(
            "eval",
            "unwritable output",
            &[
                "--pred",
                &s(&pred),
                "--gt",
                &s(&gt),
                "--json",
                &s(&json_bad),
            ],
            &[&s(&json_bad), "not a directory"],
            &[&json_bad],
        ),
    ];
    run_cases(&cases);
}

/// A safetensors file with one float32 tensor `key` of `shape` (zeros).
fn safetensors_file(path: &Path, key: &str, shape: &[usize]) {
    let n: usize = shape.iter().product();
    let header = format!(
        "{{\"{key}\":{{\"dtype\":\"F32\",\"shape\":{shape:?},\"data_offsets\":[0,{}]}}}}",
        4 * n
    );
    let mut bytes = (header.len() as u64).to_le_bytes().to_vec();
    bytes.extend_from_slice(header.as_bytes());
    bytes.extend(std::iter::repeat_n(0u8, 4 * n));
    std::fs::write(path, bytes).unwrap();
}

/// A tiny synthetic dataset and a trained checkpoint (TernausNet-11 at width 0.125, 64×64).
fn dataset_and_checkpoint(i: &Inputs) -> (PathBuf, PathBuf) {
    let data = i.p("data");
    synth_dataset(&data, 3, 2, "64x64", 1);
    let run = i.p("run");
    let (code, _, err) = kinseg(&[
        "train",
        "--data",
        &s(&data),
        "--model",
        "ternausnet11",
        "--width",
        "0.125",
        "--size",
        "64x64",
        "--epochs",
        "1",
        "--batch",
        "2",
        "--out",
        &s(&run),
    ]);
    assert_eq!(code, 0, "{err}");
    (data, run.join("best.safetensors"))
}

/// `checkpoint` (a safetensors file) with the header's `__metadata__["kinseg.meta"]` replaced by `edit(meta)`
/// (`None`: no metadata at all, as checkpoints were written before), the tensors' bytes unchanged.
fn with_header_meta(checkpoint: &[u8], edit: impl FnOnce(&str) -> Option<String>) -> Vec<u8> {
    let n = u64::from_le_bytes(checkpoint[..8].try_into().unwrap()) as usize;
    let mut header: serde_json::Map<String, serde_json::Value> =
        serde_json::from_slice(&checkpoint[8..8 + n]).unwrap();
    let meta = header
        .get("__metadata__")
        .and_then(|m| m.get("kinseg.meta"))
        .and_then(|m| m.as_str())
        .expect("the checkpoint has header metadata")
        .to_string();
    match edit(&meta) {
        Some(m) => {
            assert_ne!(m, meta, "the edit changed nothing");
            header.insert(
                "__metadata__".into(),
                serde_json::json!({ "kinseg.meta": m }),
            );
        }
        None => {
            header.remove("__metadata__");
        }
    }
    let text = serde_json::to_vec(&header).unwrap();
    let mut out = (text.len() as u64).to_le_bytes().to_vec();
    out.extend_from_slice(&text);
    out.extend_from_slice(&checkpoint[8 + n..]);
    out
}

#[test]
fn model_commands_refuse_bad_input() {
    let i = Inputs::new();
    let (data, best) = dataset_and_checkpoint(&i);
    let ds = s(&data);
    let d = i.dir.path();
    let fx = Path::new(env!("CARGO_MANIFEST_DIR")).join("crates/model/tests/fixtures");
    let weights = s(&fx.join("resnet50_weights.safetensors"));
    let io = s(&fx.join("resnet50_io.safetensors"));
    let one_channel = i.p("one_channel.safetensors");
    safetensors_file(&one_channel, "input", &[1, 1, 4, 4]);
    let one_channel = s(&one_channel);
    // Checkpoint variants: garbage weights, an old checkpoint without its sidecar, truncated weights, another
    // width or NaN in the header's metadata.
    let garbage_ck = d.join("garbage_ck");
    std::fs::create_dir_all(&garbage_ck).unwrap();
    std::fs::copy(&i.garbage, garbage_ck.join("best.safetensors")).unwrap();
    std::fs::copy(best.with_extension("json"), garbage_ck.join("best.json")).unwrap();
    // The metadata lives in the safetensors header (`__metadata__["kinseg.meta"]`): variants edit it there.
    let bytes = std::fs::read(&best).unwrap();
    let no_sidecar = d.join("no_sidecar");
    std::fs::create_dir_all(&no_sidecar).unwrap();
    // A checkpoint from before the header metadata (none in it) whose sidecar is missing.
    std::fs::write(
        no_sidecar.join("best.safetensors"),
        with_header_meta(&bytes, |_| None),
    )
    .unwrap();
    let cut = d.join("cut");
    std::fs::create_dir_all(&cut).unwrap();
    std::fs::write(cut.join("best.safetensors"), &bytes[..bytes.len() / 2]).unwrap();
    std::fs::copy(best.with_extension("json"), cut.join("best.json")).unwrap();
    let wide = d.join("wide");
    std::fs::create_dir_all(&wide).unwrap();
    std::fs::write(
        wide.join("best.safetensors"),
        with_header_meta(&bytes, |m| {
            Some(m.replace("\"width\":0.125", "\"width\":0.25"))
        }),
    )
    .unwrap();
    let nan_side = d.join("nan_side");
    std::fs::create_dir_all(&nan_side).unwrap();
    std::fs::write(
        nan_side.join("best.safetensors"),
        with_header_meta(&bytes, |m| {
            Some(m.replace("\"width\":0.125", "\"width\":NaN"))
        }),
    )
    .unwrap();
    // A manifest that names a frame folder that is not there.
    let broken = d.join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    let manifest = std::fs::read_to_string(data.join("manifest.toml")).unwrap();
    std::fs::write(
        broken.join("manifest.toml"),
        manifest.replace("video01/frames", "/no/such/frames"),
    )
    .unwrap();
    let missing = s(&i.p("no_such.safetensors"));
    let missing_dir = s(&i.p("no_such_dir"));
    let run = i.p("new_run");
    let r = s(&run);
    let pred = i.p("pred");
    let p = s(&pred);
    let enc_out = i.p("stages.safetensors");
    let eo = s(&enc_out);
    let t = |class, extra: &[&str], expect: &[&str]| {
        let args = vec![
            "--data",
            ds.as_str(),
            "--model",
            "ternausnet11",
            "--width",
            "0.125",
            "--size",
            "64x64",
            "--epochs",
            "1",
            "--batch",
            "2",
            "--out",
            r.as_str(),
        ];
        let args = merged(&args, extra);
        case("train", class, &args, expect, &[&run])
    };
    let pr = |class, ck: &Path, extra: &[&str], expect: &[&str]| {
        let ck = s(ck);
        let args = vec![
            "--checkpoint",
            ck.as_str(),
            "--data",
            ds.as_str(),
            "--out",
            p.as_str(),
        ];
        let args = merged(&args, extra);
        case("predict", class, &args, expect, &[&pred])
    };
    let b = |class, extra: &[&str], expect: &[&str]| {
        let args = vec![
            "--model",
            "ternausnet11",
            "--width",
            "0.125",
            "--size",
            "64x64",
            "--runs",
            "1",
            "--warmup",
            "0",
        ];
        let args = merged(&args, extra);
        case("bench", class, &args, expect, &[])
    };
    let e = |class, w: &str, x: &str, expect: &[&str]| {
        case(
            "encoder",
            class,
            &[
                "--arch",
                "resnet50",
                "--weights",
                w,
                "--input",
                x,
                "--out",
                &eo,
            ],
            expect,
            &[&enc_out],
        )
    };
    let mut cases = vec![
        case(
            "train",
            "missing folder",
            &["--data", &missing_dir, "--model", "dual", "--out", &r],
            &[&missing_dir, "no such file"],
            &[&run],
        ),
        case(
            "train",
            "wrong format",
            &["--data", &i.garbage, "--model", "dual", "--out", &r],
            &[&i.garbage, "utf-8"],
            &[&run],
        ),
        case(
            "train",
            "unreadable file",
            &["--data", &s(&broken), "--model", "dual", "--out", &r],
            &["/no/such/frames"],
            &[&run],
        ),
        t(
            "wrong size",
            &["--size", "100x96"],
            &["100×96", "divisible by 32"],
        ),
        t("NaN option (width)", &["--width", "NaN"], &["width", "NaN"]),
        t("NaN option (lr)", &["--lr", "NaN"], &["--lr", "NaN"]),
        t("inf option (lr)", &["--lr", "inf"], &["--lr", "inf"]),
        t(
            "NaN option (max minutes)",
            &["--max-minutes", "NaN"],
            &["--max-minutes", "NaN"],
        ),
        t(
            "NaN option (loss weight)",
            &["--loss-weight", "NaN"],
            &["--loss-weight", "NaN"],
        ),
        t("empty input (epochs)", &["--epochs", "0"], &["--epochs 0"]),
        t("empty input (batch)", &["--batch", "0"], &["batch size 0"]),
        t(
            "missing file (resume)",
            &["--resume"],
            &["last.safetensors", "nothing to resume"],
        ),
        t(
            "wrong format (encoder weights)",
            &["--encoder-weights", &i.garbage],
            &[&i.garbage, "not a valid safetensors file"],
        ),
        t(
            "wrong shape (encoder weights)",
            &["--encoder-weights", &weights],
            &[&weights, "features.0."],
        ),
        t(
            "bad option (model)",
            &["--model", "unet"],
            &["unet", "ternausnet11, rasnet, dual, dual-paper or dual-vgg"],
        ),
        case(
            "train",
            "unwritable output",
            &[
                "--data",
                &ds,
                "--model",
                "ternausnet11",
                "--width",
                "0.125",
                "--size",
                "64x64",
                "--epochs",
                "1",
                "--batch",
                "2",
                "--out",
                &s(&i.unwritable("run")),
            ],
            &[&s(&i.unwritable("run")), "not a directory"],
            &[&i.unwritable("run")],
        ),
        pr(
            "missing file",
            Path::new(&missing),
            &[],
            &["no_such.safetensors", "no such file"],
        ),
        pr(
            "wrong format",
            &garbage_ck.join("best.safetensors"),
            &[],
            &[
                "garbage_ck/best.safetensors",
                "not a valid safetensors file",
            ],
        ),
        pr(
            "missing file (sidecar)",
            &no_sidecar.join("best.safetensors"),
            &[],
            &["no_sidecar/best.json", "no such file"],
        ),
        pr(
            "wrong size (truncated)",
            &cut.join("best.safetensors"),
            &[],
            &["cut/best.safetensors", "not a valid safetensors file"],
        ),
        pr(
            "wrong shape",
            &wide.join("best.safetensors"),
            &[],
            &["wide/best.safetensors", "shape"],
        ),
        pr(
            "NaN (header metadata)",
            &nan_side.join("best.safetensors"),
            &[],
            &["nan_side/best.safetensors"],
        ),
        pr(
            "conflicting options (model)",
            &best,
            &["--model", "rasnet"],
            &["ternausnet11 checkpoint, not rasnet"],
        ),
        pr(
            "empty input (split)",
            &best,
            &["--batch", "0"],
            &["--batch 0"],
        ),
        pr(
            "NaN option",
            &best,
            &["--smoke", "1", "--alpha", "NaN"],
            &["--alpha", "NaN"],
        ),
        pr(
            "bad option (split)",
            &best,
            &["--split", "bogus"],
            &["bogus", "train, val or test"],
        ),
        pr(
            "missing folder (data)",
            &best,
            &["--data", &missing_dir],
            &[&missing_dir, "no such file"],
        ),
        case(
            "predict",
            "unwritable output",
            &[
                "--checkpoint",
                &s(&best),
                "--data",
                &ds,
                "--out",
                &s(&i.unwritable("pred")),
            ],
            &[&s(&i.unwritable("pred")), "not a directory"],
            &[&i.unwritable("pred")],
        ),
        b("NaN option", &["--width", "NaN"], &["width", "NaN"]),
        b(
            "wrong size",
            &["--size", "64x6"],
            &["64×6", "divisible by 32"],
        ),
        b("empty input", &["--batch", "0"], &["batch"]),
        b(
            "bad option",
            &["--size", "sixty"],
            &["--size", "HEIGHTxWIDTH"],
        ),
        e("missing file", &missing, &io, &[&missing, "no such file"]),
        e(
            "wrong format",
            &i.garbage,
            &io,
            &[&i.garbage, "not a valid safetensors file"],
        ),
        e("unreadable file", &i.folder, &io, &[&i.folder]),
        e(
            "wrong shape",
            &weights,
            &one_channel,
            &[&one_channel, "[1, 1, 4, 4]", "N×3×H×W"],
        ),
        e(
            "mismatched sets",
            &s(&fx.join("vgg11_weights.safetensors")),
            &io,
            &["conv1.weight", "missing"],
        ),
        case(
            "encoder",
            "unwritable output",
            &[
                "--arch",
                "resnet50",
                "--weights",
                &weights,
                "--input",
                &io,
                "--out",
                &s(&i.unwritable("x.safetensors")),
            ],
            &[&s(&i.unwritable("x.safetensors")), "not a directory"],
            &[&i.unwritable("x.safetensors")],
        ),
        case(
            "encoder",
            "bad option",
            &[
                "--arch",
                "alexnet",
                "--weights",
                &weights,
                "--input",
                &io,
                "--out",
                &eo,
            ],
            &["alexnet", "vgg11 or resnet50"],
            &[&enc_out],
        ),
    ];
    // A `best` checkpoint (no optimiser state) put where `--resume` looks: refused, not resumed from scratch.
    let old_run = i.p("old_run");
    std::fs::create_dir_all(&old_run).unwrap();
    std::fs::copy(&best, old_run.join("last.safetensors")).unwrap();
    std::fs::copy(best.with_extension("json"), old_run.join("last.json")).unwrap();
    let mut old = t(
        "wrong format (resume from a checkpoint without optimiser state)",
        &["--resume", "--out", &s(&old_run)],
        &[
            "old_run/last.safetensors",
            "not a `last` checkpoint with optimiser state",
        ],
    );
    old.outputs.clear();
    cases.push(old);
    // Memory: a batch that cannot fit is refused before anything is read or written.
    let mut oom = t(
        "batch too large for memory",
        &["--batch", "4096", "--size", "1024x1024"],
        &["batch 4096", "GiB", "lower --batch"],
    );
    oom.env.push(("KINSEG_MEMORY_BYTES", "1e9".into()));
    cases.push(oom);
    run_cases(&cases);
    // Without the override, the machine's own memory: a batch of a million 2048×2048 frames fits nowhere.
    let (code, _, err) = kinseg(&[
        "train",
        "--data",
        &ds,
        "--model",
        "dual",
        "--width",
        "1",
        "--size",
        "2048x2048",
        "--batch",
        "1000000",
        "--out",
        &r,
    ]);
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("GiB of memory is available") && check_message(&err).is_ok(),
        "{err}"
    );
    assert!(files_under(&run).is_empty());
}

/// A small tmpfs, unmounted on drop. `None` where mounting is not possible (not root, no CAP_SYS_ADMIN).
struct Tmpfs {
    dir: tempfile::TempDir,
}

impl Tmpfs {
    fn new(size: &str) -> Option<Self> {
        let dir = tempfile::tempdir().ok()?;
        let ok = Command::new("mount")
            .args(["-t", "tmpfs", "-o", &format!("size={size}"), "tmpfs"])
            .arg(dir.path())
            .stderr(std::process::Stdio::null())
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        ok.then_some(Self { dir })
    }

    fn path(&self) -> &Path {
        self.dir.path()
    }
}

impl Drop for Tmpfs {
    fn drop(&mut self) {
        let _ = Command::new("umount").arg(self.dir.path()).status();
    }
}

/// Every PNG under `dir` decodes (an atomic writer never leaves a truncated one under its final name) and no
/// temporary file is left.
fn only_complete_files(dir: &Path) -> Result<usize, String> {
    let files = files_under(dir);
    for f in &files {
        let name = f.file_name().unwrap().to_string_lossy();
        if name.contains(".tmp") {
            return Err(format!("temporary file left: {}", f.display()));
        }
        if name.ends_with(".png") && image::open(f).is_err() {
            return Err(format!(
                "truncated PNG under its final name: {}",
                f.display()
            ));
        }
    }
    Ok(files.len())
}

/// `kinseg args` with the file-size limit set to `blocks` × 512 bytes and SIGXFSZ ignored, so that a write past
/// the limit fails with EFBIG ("File too large") as a full disk fails a write: an injected write error that
/// needs no privileges.
fn kinseg_file_limit(args: &[&str], blocks: u64) -> (i32, String) {
    let bin = env!("CARGO_BIN_EXE_kinseg");
    let out = Command::new("sh")
        .arg("-c")
        .arg(format!(
            "trap '' XFSZ; ulimit -f {blocks} && exec \"$0\" \"$@\""
        ))
        .arg(bin)
        .args(args)
        .env_remove("SLURM_ARRAY_TASK_ID")
        .env_remove("JOB_COMPLETION_INDEX")
        .output()
        .unwrap();
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_full_disk_fails_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let psm = write(dir.path(), "psm.txt", &psm_matrix(5));
    let camera = write(dir.path(), "camera.toml", SMALL_CAMERA);
    let mut exercised = 0;

    // 1. Write errors injected by a file-size limit (works everywhere): synth, render, eval --json.
    let synth = dir.path().join("synth_limited");
    let (code, err) = kinseg_file_limit(
        &[
            "synth",
            "--out",
            &s(&synth),
            "--videos",
            "3",
            "--frames",
            "2",
            "--size",
            "96x96",
            "--seed",
            "2",
        ],
        8,
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("File too large") && check_message(&err).is_ok(),
        "{err}"
    );
    assert!(
        !synth.join("manifest.toml").exists(),
        "a manifest after a failed synth"
    );
    only_complete_files(&synth).unwrap();
    let masks = dir.path().join("masks_limited");
    let (code, err) = kinseg_file_limit(
        &[
            "render",
            "--psm1",
            &psm,
            "--camera",
            &camera,
            "--out",
            &s(&masks),
        ],
        0,
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("File too large") && err.contains(&s(&masks)),
        "{err}"
    );
    only_complete_files(&masks).unwrap();
    let (pred, gt) = (dir.path().join("pred"), dir.path().join("gt"));
    write_gray(&pred.join("v1/f1.png"), 8, 8, 255);
    write_gray(&gt.join("v1/f1.png"), 8, 8, 255);
    let json = dir.path().join("eval.json");
    let (code, err) = kinseg_file_limit(
        &[
            "eval",
            "--pred",
            &s(&pred),
            "--gt",
            &s(&gt),
            "--json",
            &s(&json),
        ],
        0,
    );
    assert_eq!(code, 2, "{err}");
    assert!(
        err.contains("File too large") && err.contains(&s(&json)),
        "{err}"
    );
    assert!(!json.exists());
    only_complete_files(dir.path()).unwrap();
    exercised += 3;

    // 2. A real full disk: a 256 KiB tmpfs (root only; skipped, with a note, where mounting is refused).
    match Tmpfs::new("256k") {
        None => eprintln!(
            "note: cannot mount a tmpfs here; the real-ENOSPC half of this test is skipped"
        ),
        Some(fs) => {
            let out = fs.path().join("synth");
            let args = synth_args(&out, 3, 6, "160x128", 2);
            let (code, _, err) = kinseg(&args.iter().map(String::as_str).collect::<Vec<_>>());
            assert_eq!(code, 2, "{err}");
            assert!(
                err.contains("No space left on device") && check_message(&err).is_ok(),
                "{err}"
            );
            assert!(!out.join("manifest.toml").exists());
            only_complete_files(&out).unwrap();
            std::fs::remove_dir_all(&out).unwrap();
            // Fill the disk, then eval: the JSON is refused, no partial file.
            let filler = vec![0u8; 300 * 1024];
            let _ = std::fs::write(fs.path().join("filler"), &filler);
            let json = fs.path().join("eval.json");
            let (code, _, err) = kinseg(&[
                "eval",
                "--pred",
                &s(&pred),
                "--gt",
                &s(&gt),
                "--json",
                &s(&json),
            ]);
            assert_eq!(code, 2, "{err}");
            assert!(
                err.contains("No space left on device") && err.contains(&s(&json)),
                "{err}"
            );
            assert!(!json.exists());
            only_complete_files(fs.path()).unwrap();
            exercised += 2;
        }
    }
    assert!(exercised >= 3);
}

/// The bag fixtures: one two-arm recording in three containers, with camera topics.
fn bag_fixture(name: &str) -> String {
    s(&Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("crates/kinematics/tests/fixtures")
        .join(name))
}

#[test]
fn recording_commands_refuse_bad_input() {
    let i = Inputs::new();
    let d = i.dir.path();
    let bag = bag_fixture("bags/two_arms.bag");
    let ros2 = bag_fixture("bags/two_arms_mcap");
    let joints_only = bag_fixture("dvrk2x.bag");
    // A truncated MCAP file and a .db3 that is not SQLite.
    let mcap_bytes = std::fs::read(bag_fixture("bags/two_arms_mcap/two_arms_mcap.mcap")).unwrap();
    let truncated = i.p("truncated.mcap");
    std::fs::write(&truncated, &mcap_bytes[..mcap_bytes.len() / 3]).unwrap();
    let truncated = s(&truncated);
    let not_sqlite = write(d, "not_sqlite.db3", "SQLite? no: a text file\n");
    let garbage_bag = i.p("garbage.bag");
    std::fs::write(&garbage_bag, b"#ROSBAG V2.0\n\x00\x01garbage").unwrap();
    let garbage_bag = s(&garbage_bag);
    let missing = s(&i.p("no_such.bag"));
    let empty_ros2 = i.p("empty_ros2");
    std::fs::create_dir_all(&empty_ros2).unwrap();
    std::fs::write(
        empty_ros2.join("metadata.yaml"),
        "rosbag2_bagfile_information:\n  version: 5\n",
    )
    .unwrap();
    let empty_ros2 = s(&empty_ros2);
    let camera_bad = write(
        d,
        "camera_bad.yaml",
        "image_width: 16\ncamera_matrix: {rows: 3}\n",
    );
    let rig_bad = write(
        d,
        "rig_bad.json",
        "{ \"arms\": [ { \"name\": \"PSM1\", \"base-frame\": 3 } ] }",
    );
    let out = i.p("ds");
    let o = s(&out);
    let unwritable = s(&i.unwritable("ds"));
    let left = "/camera/left/image_raw";
    let ingest =
        |extra: &[&str]| merged(&["--bag", &bag, "--image-topic", left, "--out", &o], extra);
    let g = |class: &'static str, extra: &[&str], expect: &[&str]| -> Case {
        case("ingest", class, &ingest(extra), expect, &[&out])
    };
    let masks = i.p("masks");
    let m = s(&masks);
    let render = |extra: &[&str]| merged(&["--bag", &bag, "--out", &m], extra);
    let r = |class: &'static str, extra: &[&str], expect: &[&str]| -> Case {
        case("render", class, &render(extra), expect, &[&masks])
    };
    let fk = |file: &str, extra: &[&str]| -> Vec<String> {
        merged(
            &["--arm", "psm", "--file", file, "--bag-arm", "PSM1"],
            extra,
        )
    };
    let cases = vec![
        case("fk", "missing bag", &fk(&missing, &[]), &[&missing], &[]),
        case(
            "fk",
            "truncated mcap",
            &fk(&truncated, &[]),
            &[&truncated, "mcap"],
            &[],
        ),
        case(
            "fk",
            "not sqlite",
            &fk(&not_sqlite, &[]),
            &[&not_sqlite],
            &[],
        ),
        case(
            "fk",
            "garbage bag",
            &fk(&garbage_bag, &[]),
            &[&garbage_bag],
            &[],
        ),
        case(
            "fk",
            "ros2 folder without storage",
            &fk(&empty_ros2, &[]),
            &[&empty_ros2],
            &[],
        ),
        case(
            "fk",
            "unknown arm",
            &fk(&ros2, &["--bag-arm", "PSM3"]),
            &["PSM3", "PSM1", "PSM2"],
            &[],
        ),
        case(
            "fk",
            "layout with a bag",
            &fk(&bag, &["--layout", "joints-by-rows"]),
            &["--layout", &bag],
            &[],
        ),
        case(
            "fk",
            "ecm arm for a psm",
            &fk(&bag, &["--bag-arm", "ECM"]),
            &["ECM"],
            &[],
        ),
        r("missing bag", &["--bag", &missing], &[&missing]),
        r("truncated mcap", &["--bag", &truncated], &[&truncated]),
        r(
            "zero period",
            &["--period-ms", "0"],
            &["--period-ms", "positive"],
        ),
        r("NaN period", &["--period-ms", "NaN"], &["--period-ms"]),
        r("unknown arm", &["--bag-arms", "PSM9"], &["PSM9"]),
        r("bag and matrix", &["--psm1", &bag], &["--bag", "--psm1"]),
        r(
            "unwritable output",
            &["--out", &s(&i.unwritable("masks"))],
            &["blocker"],
        ),
        g("missing bag", &["--bag", &missing], &[&missing]),
        g("garbage bag", &["--bag", &garbage_bag], &[&garbage_bag]),
        g("not sqlite", &["--bag", &not_sqlite], &[&not_sqlite]),
        g(
            "no image topic",
            &["--bag", &joints_only],
            &[&joints_only, "image"],
        ),
        g(
            "several image topics",
            &["--image-topic", "/no/such/topic"],
            &["/no/such/topic", left],
        ),
        g(
            "a joint topic as images",
            &["--image-topic", "/PSM1/measured_js"],
            &["/PSM1/measured_js"],
        ),
        g("zero gap", &["--max-gap-ms", "0"], &["gap", "positive"]),
        g(
            "unknown split",
            &["--split", "holdout"],
            &["holdout", "train, val or test"],
        ),
        g(
            "bad video name",
            &["--video", "a/b"],
            &["a/b", "folder name"],
        ),
        g("bad camera", &["--camera", &camera_bad], &[&camera_bad]),
        g("bad rig", &["--rig", &rig_bad], &[&rig_bad]),
        g("unknown arm", &["--arms", "PSM9"], &["PSM9"]),
        g("ECM only", &["--arms", "ECM"], &["no PSM"]),
        g("unwritable output", &["--out", &unwritable], &["blocker"]),
    ];
    run_cases(&cases);
    // A non-empty output folder is refused and left as it was.
    std::fs::create_dir_all(&out).unwrap();
    std::fs::write(out.join("keep.txt"), "user data").unwrap();
    let (code, _, err) = kinseg(&["ingest", "--bag", &bag, "--image-topic", left, "--out", &o]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("not empty"), "{err}");
    assert_eq!(
        std::fs::read_to_string(out.join("keep.txt")).unwrap(),
        "user data"
    );
}
