//! The default rig and the procedural Large Needle Driver: where the tools land, labels, depth, stereo.

use std::sync::Arc;

use kinseg_kinematics::{Psm, Rig};
use kinseg_render::{
    Camera, MaskRenderer, RasterOptions, Rasteriser, RenderTarget, SceneBuilder, StereoView,
    ToolModel,
};

const PSM1_Q: [f64; 6] = [0.75, 0.0, 0.16, 0.0, 0.0, 0.0];
const PSM2_Q: [f64; 6] = [-0.65, -0.05, 0.16, 0.0, 0.0, 0.0];

fn builder() -> SceneBuilder {
    SceneBuilder::new(
        Rig::default(),
        Psm::large_needle_driver(),
        Arc::new(ToolModel::large_needle_driver()),
    )
}

struct Render {
    mask: Vec<u8>,
    labels: Vec<u8>,
    depth: Vec<f32>,
}

fn render_full(builder: &SceneBuilder, arms: &[(&str, &[f64])], camera: &Camera) -> Render {
    let scene = builder.build(arms, None).unwrap();
    let n = camera.pixel_count();
    let mut out = Render {
        mask: vec![0; n],
        labels: vec![0; n],
        depth: vec![0.0; n],
    };
    let mut r = Rasteriser::new(RasterOptions::default()).unwrap();
    r.render(
        &scene,
        camera,
        &mut RenderTarget {
            mask: &mut out.mask,
            labels: Some(&mut out.labels),
            depth_m: Some(&mut out.depth),
        },
    )
    .unwrap();
    out
}

fn centroid(mask: &[u8], w: usize) -> (f64, f64, usize) {
    let (mut sx, mut sy, mut n) = (0.0, 0.0, 0usize);
    for (p, v) in mask.iter().enumerate() {
        if *v != 0 {
            sx += (p % w) as f64;
            sy += (p / w) as f64;
            n += 1;
        }
    }
    (sx / n.max(1) as f64, sy / n.max(1) as f64, n)
}

#[test]
fn both_tools_appear_near_the_image_centre() {
    let camera = Camera::default();
    let b = builder();
    for (arm, q) in [("PSM1", &PSM1_Q), ("PSM2", &PSM2_Q)] {
        let scene = b.build(&[(arm, q)], None).unwrap();
        let tip = scene.tools[0].frames.tip.translation.vector;
        let [u, v] = camera.project(&tip).unwrap();
        let out = render_full(&b, &[(arm, q)], &camera);
        let (cx, cy, n) = centroid(&out.mask, 720);
        println!("{arm}: tip at ({u:.1}, {v:.1}) px, z = {:.4} m; mask {n} px, centroid ({cx:.1}, {cy:.1})", tip.z);
        // The tool tip (measured_cp) within the central half of the image.
        assert!(
            (u - 360.0).abs() < 180.0 && (v - 288.0).abs() < 144.0,
            "{arm} tip at ({u}, {v})"
        );
        assert!(n > 2_000, "{arm}: only {n} px");
        // The projected measured_cp lands on the wrist or jaws.
        let p = v.round() as usize * 720 + u.round() as usize;
        assert!(
            matches!(out.labels[p], 20 | 30),
            "{arm}: label {} at the tip",
            out.labels[p]
        );
        // Depth there: the surface in front of the tip, within the tool's half-width (seen obliquely).
        let depth = f64::from(out.depth[p]);
        assert!(
            depth <= tip.z + 1e-4 && depth > tip.z - 0.008,
            "{arm}: depth {depth} vs {}",
            tip.z
        );
    }
}

#[test]
fn labels_mask_and_depth_agree() {
    let camera = Camera::default().resized(320, 256).unwrap();
    let b = builder();
    let q1 = [0.6, 0.2, 0.12, 0.8, 0.4, -0.3, 0.7];
    let out = render_full(&b, &[("PSM1", &q1[..]), ("PSM2", &PSM2_Q[..])], &camera);
    let mut seen = [false; 3];
    for p in 0..out.mask.len() {
        let set = out.mask[p] == 255;
        assert!(out.mask[p] == 0 || set);
        assert_eq!(set, out.labels[p] != 0, "pixel {p}");
        assert_eq!(set, out.depth[p] > 0.0, "pixel {p}");
        if set {
            assert!(out.depth[p] > 0.0 && out.depth[p] < 0.5);
        }
        match out.labels[p] {
            10 => seen[0] = true,
            20 => seen[1] = true,
            30 => seen[2] = true,
            _ => {}
        }
    }
    assert_eq!(seen, [true, true, true]);
    // The binary-only path gives the same mask.
    let scene = b
        .build(&[("PSM1", &q1[..]), ("PSM2", &PSM2_Q[..])], None)
        .unwrap();
    let mask = Rasteriser::new(RasterOptions::default())
        .unwrap()
        .render_mask(&scene, &camera)
        .unwrap();
    assert_eq!(mask.as_raw(), &out.mask);
}

#[test]
fn stereo_right_view_shifts_left() {
    let camera = Camera {
        baseline_m: Some(0.0055),
        ..Camera::default()
    };
    let left = builder();
    let right = builder().with_view(&camera, StereoView::Right).unwrap();
    let arms: &[(&str, &[f64])] = &[("PSM1", &PSM1_Q)];
    let (tl, tr) = (
        left.build(arms, None).unwrap(),
        right.build(arms, None).unwrap(),
    );
    let (pl, pr) = (
        tl.tools[0].frames.tip.translation.vector,
        tr.tools[0].frames.tip.translation.vector,
    );
    let [ul, vl] = camera.project(&pl).unwrap();
    let [ur, vr] = camera.project(&pr).unwrap();
    // Rectified pair: same row, disparity f·b/z, the right view sees the tool further left.
    assert!((vl - vr).abs() < 1e-9);
    assert!(
        (ul - ur - camera.fx_px * 0.0055 / pl.z).abs() < 1e-9,
        "{ul} {ur}"
    );
    let (xl, _, _) = centroid(&render_full(&left, arms, &camera).mask, 720);
    let (xr, _, _) = centroid(&render_full(&right, arms, &camera).mask, 720);
    println!(
        "stereo: tip disparity {:.1} px, mask centroid shift {:.1} px",
        ul - ur,
        xl - xr
    );
    assert!(xl > xr);
    assert!(builder()
        .with_view(&Camera::default(), StereoView::Right)
        .is_err());
}

#[test]
fn rig_without_the_arm_is_a_clear_error() {
    let mut rig = Rig::default();
    rig.arms.remove("PSM2");
    let b = SceneBuilder::new(
        rig,
        Psm::large_needle_driver(),
        Arc::new(ToolModel::large_needle_driver()),
    );
    let err = b.build(&[("PSM2", &PSM2_Q)], None).unwrap_err().to_string();
    assert!(err.contains("PSM2") && err.contains("PSM1"), "{err}");
    assert!(b.check_arms(["PSM1"]).is_ok());
    assert!(b.check_arms(["PSM1", "PSM2"]).is_err());
}

#[test]
fn ecm_motion_moves_the_view() {
    let camera = Camera::default().resized(320, 256).unwrap();
    let b = builder();
    let s0 = b.build(&[("PSM1", &PSM1_Q)], None).unwrap();
    let s1 = b
        .build(&[("PSM1", &PSM1_Q)], Some(&[0.1, 0.0, 0.0, 0.0]))
        .unwrap();
    let mut r = Rasteriser::new(RasterOptions::default()).unwrap();
    let m0 = r.render_mask(&s0, &camera).unwrap();
    let m1 = r.render_mask(&s1, &camera).unwrap();
    assert_ne!(m0, m1);
}

#[test]
fn supersampled_mask_is_the_same_with_or_without_labels() {
    let camera = Camera::default().resized(320, 256).unwrap();
    let b = builder();
    let q1 = [0.6, 0.2, 0.12, 0.8, 0.4, -0.3, 0.7];
    let scene = b
        .build(&[("PSM1", &q1[..]), ("PSM2", &PSM2_Q[..])], None)
        .unwrap();
    for s in [2, 3] {
        let options = RasterOptions {
            supersample: s,
            ..RasterOptions::default()
        };
        let mut r = Rasteriser::new(options).unwrap();
        let mask_only = r.render_mask(&scene, &camera).unwrap();
        let n = camera.pixel_count();
        let (mut mask, mut labels) = (vec![0u8; n], vec![0u8; n]);
        r.render(
            &scene,
            &camera,
            &mut RenderTarget {
                mask: &mut mask,
                labels: Some(&mut labels),
                depth_m: None,
            },
        )
        .unwrap();
        assert_eq!(mask_only.as_raw(), &mask, "supersample {s}");
        assert!(mask
            .iter()
            .zip(&labels)
            .all(|(m, l)| (*m == 255) == (*l != 0)));
    }
}

#[test]
fn boxed_renderer_and_parallel_steps_match_serial() {
    use kinseg_render::{render_steps_par, Outputs};
    use std::sync::Mutex;
    let camera = Camera::default().resized(160, 128).unwrap();
    let b = builder();
    let q_at = |k: usize| {
        [
            0.75 + 0.01 * k as f64,
            0.0,
            0.15,
            0.1 * k as f64,
            0.0,
            0.0,
            0.3,
        ]
    };
    let mut serial: Box<dyn MaskRenderer> =
        Box::new(Rasteriser::new(RasterOptions::default()).unwrap());
    let expected: Vec<_> = (0..12)
        .map(|k| {
            let q = q_at(k);
            let scene = b.build(&[("PSM1", &q[..])], None).unwrap();
            serial.render_mask(&scene, &camera).unwrap()
        })
        .collect();
    let got = Mutex::new(vec![None; 12]);
    render_steps_par(
        || Rasteriser::new(RasterOptions::default()),
        &camera,
        Outputs::default(),
        12,
        |k, scene| {
            let q = q_at(k);
            b.build_into(&[("PSM1", &q[..])], None, scene)
        },
        |k, frame| {
            got.lock().unwrap()[k] = Some(frame.mask.clone());
            Ok(())
        },
    )
    .unwrap();
    for (k, (e, g)) in expected.iter().zip(got.into_inner().unwrap()).enumerate() {
        assert_eq!(Some(e), g.as_ref(), "step {k}");
    }
}

#[test]
fn scenes_from_a_kinematic_source_match_the_joint_pairs() {
    use kinseg_kinematics::{ArmKind, JointTrajectory, Recording};
    use kinseg_render::{psm_arms, Scene};
    // Two PSMs and a moving ECM over 3 steps; the scene of each step must be the one built from the same values
    // handed over as raw pairs (the ECM as `ecm_q`).
    let psm1: Vec<f64> = (0..3)
        .flat_map(|k| [0.7 + 0.02 * k as f64, 0.0, 0.15, 0.1, 0.0, 0.0, 0.3])
        .collect();
    let psm2: Vec<f64> = (0..3)
        .flat_map(|k| [-0.6, 0.05 * k as f64, 0.14, 0.0, 0.1, 0.0, 0.2])
        .collect();
    let ecm: Vec<f64> = (0..3)
        .flat_map(|k| [0.01 * k as f64, -0.02, 0.0, 0.0])
        .collect();
    let mut rec = Recording::new();
    rec.insert(
        "PSM2",
        JointTrajectory::new(ArmKind::Psm, "psm2", 7, psm2.clone(), None).unwrap(),
    )
    .unwrap();
    rec.insert(
        "PSM1",
        JointTrajectory::new(ArmKind::Psm, "psm1", 7, psm1.clone(), None).unwrap(),
    )
    .unwrap();
    rec.insert(
        "ECM",
        JointTrajectory::new(ArmKind::Ecm, "ecm", 4, ecm.clone(), None).unwrap(),
    )
    .unwrap();
    assert_eq!(psm_arms(&rec), vec!["PSM1".to_string(), "PSM2".to_string()]);
    let b = builder();
    let camera = Camera::default().resized(160, 128).unwrap();
    let mut r = Rasteriser::new(RasterOptions::default()).unwrap();
    let mut scene = Scene::default();
    for k in 0..3 {
        b.build_step_into(&rec, k, &["PSM1", "PSM2"], &mut scene)
            .unwrap();
        let e: [f64; 4] = ecm[4 * k..4 * k + 4].try_into().unwrap();
        let pairs = b
            .build(
                &[
                    ("PSM1", &psm1[7 * k..7 * k + 7]),
                    ("PSM2", &psm2[7 * k..7 * k + 7]),
                ],
                Some(&e),
            )
            .unwrap();
        assert_eq!(scene.tools.len(), 2);
        for (a, p) in scene.tools.iter().zip(&pairs.tools) {
            assert_eq!(a.frames.links, p.frames.links, "step {k}");
            assert_eq!(a.frames.blades, p.frames.blades, "step {k}");
        }
        assert_eq!(
            r.render_mask(&scene, &camera).unwrap(),
            r.render_mask(&pairs, &camera).unwrap()
        );
    }
    // A step past the end names the arm and the step.
    let err = b
        .build_step_into(&rec, 3, &["PSM1"], &mut scene)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("PSM1 at time step 4") && err.contains("3 time steps"),
        "{err}"
    );
}
