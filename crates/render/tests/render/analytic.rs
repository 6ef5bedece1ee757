//! The rasteriser against analytic ray–cylinder silhouettes (the independent reference).

use kinseg_render::{
    Camera, Distortion, Downsample, MaskRenderer, RasterOptions, Rasteriser, RenderTarget,
};
use nalgebra::Vector3;

use crate::common::{count, iou, Cylinder};

fn render(cyl: &Cylinder, camera: &Camera, options: RasterOptions, segments: u32) -> Vec<u8> {
    let mut r = Rasteriser::new(options).unwrap();
    let mut mask = vec![0u8; camera.pixel_count()];
    r.render(
        &cyl.scene(segments),
        camera,
        &mut RenderTarget::mask_only(&mut mask),
    )
    .unwrap();
    mask
}

/// A 10 mm × 80 mm cylinder, oblique, 12 cm in front of the default camera (720×576).
fn oblique() -> Cylinder {
    let c = Vector3::new(0.012, -0.006, 0.12);
    let axis = Vector3::new(0.8, 0.3, 0.52).normalize() * 0.04;
    Cylinder::between(c - axis, c + axis, 0.005)
}

#[test]
fn lone_cylinder_matches_its_analytic_silhouette() {
    let camera = Camera::default();
    let cyl = oblique();
    let reference = cyl.reference(&camera, 1e-3);
    let mask = render(&cyl, &camera, RasterOptions::default(), 32);
    let v = iou(&mask, &reference);
    println!(
        "cylinder IoU at 720×576 (32 segments): {v:.5}, {} px",
        count(&reference)
    );
    assert!(count(&reference) > 10_000);
    assert!(v >= 0.995, "IoU {v}");
    // Finer tessellation converges further.
    let fine = iou(
        &render(&cyl, &camera, RasterOptions::default(), 128),
        &reference,
    );
    println!("cylinder IoU at 720×576 (128 segments): {fine:.5}");
    assert!(fine >= 0.998, "IoU {fine}");
}

#[test]
fn cylinder_cut_by_the_near_plane_is_clipped_not_dropped() {
    // The near plane at 5 cm cuts a 1 cm-radius cylinder running from behind the camera plane to 15 cm: the cut
    // face (seen from inside, through the far wall) and the rest of the silhouette must both match.
    let camera = Camera::default();
    let cyl = Cylinder::between(
        Vector3::new(-0.02, 0.01, -0.02),
        Vector3::new(0.03, -0.01, 0.15),
        0.01,
    );
    let z_near_m = 0.05;
    let reference = cyl.reference(&camera, z_near_m);
    let options = RasterOptions {
        z_near_m,
        ..RasterOptions::default()
    };
    let mask = render(&cyl, &camera, options, 64);
    let v = iou(&mask, &reference);
    println!("near-plane cylinder IoU: {v:.5}, {} px", count(&reference));
    assert!(count(&reference) > 50_000);
    assert!(v >= 0.995, "IoU {v}");
}

#[test]
fn shaft_crossing_the_camera_plane_does_not_smear() {
    // A shaft from 30 cm behind the camera plane to 10 cm in front of it, off to the side: with the default 1 mm
    // near plane the part behind the camera must not be projected through it.
    let camera = Camera::default();
    let cyl = Cylinder::between(
        Vector3::new(0.12, 0.06, -0.3),
        Vector3::new(0.005, 0.002, 0.1),
        0.0042,
    );
    let reference = cyl.reference(&camera, 1e-3);
    let mask = render(&cyl, &camera, RasterOptions::default(), 32);
    let v = iou(&mask, &reference);
    println!("camera-plane shaft IoU: {v:.5}, {} px", count(&reference));
    assert!(count(&reference) > 5_000);
    assert!(v >= 0.995, "IoU {v}");
}

#[test]
fn entirely_behind_the_camera_is_empty() {
    let camera = Camera::default();
    let cyl = Cylinder::between(
        Vector3::new(0.0, 0.0, -0.3),
        Vector3::new(0.01, 0.0, -0.05),
        0.0042,
    );
    assert_eq!(
        count(&render(&cyl, &camera, RasterOptions::default(), 32)),
        0
    );
}

#[test]
fn distorted_camera_bends_edges() {
    let camera = Camera {
        distortion: Some(Distortion {
            k1: -0.28,
            k2: 0.09,
            p1: 0.001,
            p2: -0.0015,
            k3: 0.0,
        }),
        ..Camera::default()
    };
    // Long cylinder across the image, where barrel distortion bends it visibly.
    let cyl = Cylinder::between(
        Vector3::new(-0.09, 0.05, 0.11),
        Vector3::new(0.08, 0.04, 0.12),
        0.004,
    );
    let reference = cyl.reference(&camera, 1e-3);
    let pinhole = cyl.reference(&camera.pinhole(), 1e-3);
    let bend = iou(&reference, &pinhole);
    for s in [1, 2, 3] {
        let options = RasterOptions {
            supersample: s,
            ..RasterOptions::default()
        };
        let mask = render(&cyl, &camera, options, 32);
        // Against the reference sampled the same way: pixel centres, or the majority of s × s sub-pixel centres.
        let reference = cyl.reference_supersampled(&camera, s, 1e-3);
        let v = iou(&mask, &reference);
        println!(
            "distorted cylinder IoU (supersample {s}): {v:.5} (pinhole vs distorted: {bend:.3})"
        );
        assert!(v >= 0.99, "supersample {s}: IoU {v}");
    }
    assert!(bend < 0.8, "the test distortion should matter: {bend}");
}

#[test]
fn supersampling_majority_and_coverage() {
    let camera = Camera::default().resized(320, 256).unwrap();
    let cyl = oblique();
    let reference = cyl.reference(&camera, 1e-3);
    let fine_reference = cyl.reference(&Camera::default().resized(1280, 1024).unwrap(), 1e-3);
    let area_px = count(&fine_reference) as f64 / 16.0;
    let majority = render(
        &cyl,
        &camera,
        RasterOptions {
            supersample: 4,
            ..RasterOptions::default()
        },
        32,
    );
    assert!(majority.iter().all(|v| *v == 0 || *v == 255));
    let v = iou(&majority, &reference);
    assert!(v >= 0.97, "IoU {v}");
    let coverage = render(
        &cyl,
        &camera,
        RasterOptions {
            supersample: 4,
            downsample: Downsample::Coverage,
            ..RasterOptions::default()
        },
        32,
    );
    let soft_area: f64 = coverage.iter().map(|v| f64::from(*v) / 255.0).sum();
    println!("coverage area {soft_area:.1} px vs analytic {area_px:.1} px");
    assert!((soft_area / area_px - 1.0).abs() < 0.01);
    assert!(coverage.iter().any(|v| *v > 0 && *v < 255));
}
