//! Dataset manifests: kinseg's layout, user manifests pointing anywhere, EndoVis 2017, and every problem at once.

use std::collections::BTreeMap;
use std::path::Path;

use image::{GrayImage, Luma, RgbImage};
use kinseg_data::{load_ground_truth, natural_cmp, open_endovis2017, DataError, Dataset, Split};

fn video(root: &Path, name: &str, frames: usize, size: (u32, u32)) {
    for sub in ["frames", "ground_truth", "simulation", "kinematics"] {
        std::fs::create_dir_all(root.join(name).join(sub)).unwrap();
    }
    for i in 0..frames {
        let f = format!("{i:03}.png");
        RgbImage::new(size.0, size.1)
            .save(root.join(name).join("frames").join(&f))
            .unwrap();
        GrayImage::new(size.0, size.1)
            .save(root.join(name).join("ground_truth").join(&f))
            .unwrap();
        GrayImage::new(size.0, size.1)
            .save(root.join(name).join("simulation").join(&f))
            .unwrap();
    }
    let psm = (0..7)
        .map(|j| vec![if j == 2 { "0.1" } else { "0" }; frames].join(" "))
        .collect::<Vec<_>>()
        .join("\n");
    std::fs::write(root.join(name).join("kinematics/psm1.txt"), psm).unwrap();
}

fn entry(name: &str, split: &str) -> String {
    format!(
        "[[videos]]\nname = \"{name}\"\nsplit = \"{split}\"\nframes = \"{name}/frames\"\nground_truth = \"{name}/ground_truth\"\n\
         simulation = \"{name}/simulation\"\n[videos.kinematics]\npsm1 = \"{name}/kinematics/psm1.txt\"\n"
    )
}

#[test]
fn a_good_dataset_opens_with_its_splits_in_natural_order() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    video(d, "v1", 3, (16, 8));
    video(d, "v2", 2, (16, 8));
    let manifest = format!(
        "name = \"t\"\nframe_width = 16\nframe_height = 8\n{}{}",
        entry("v1", "train"),
        entry("v2", "test")
    );
    std::fs::write(d.join("manifest.toml"), manifest).unwrap();
    let ds = Dataset::open(d).unwrap();
    assert_eq!(ds.videos.len(), 2);
    assert_eq!(ds.split(Split::Train).count(), 1);
    assert_eq!(ds.split(Split::Test).next().unwrap().name, "v2");
    let v1 = &ds.videos[0];
    assert_eq!(
        v1.frames
            .iter()
            .map(|f| f.name.as_str())
            .collect::<Vec<_>>(),
        ["000", "001", "002"]
    );
    assert_eq!(v1.frame_size, (16, 8));
    assert!(v1.frames[0]
        .simulation
        .as_ref()
        .unwrap()
        .ends_with("v1/simulation/000.png"));
    assert!(v1
        .kinematics
        .as_ref()
        .unwrap()
        .psm1
        .as_ref()
        .unwrap()
        .is_file());
    // Opening the manifest file itself works the same.
    assert_eq!(Dataset::open(&d.join("manifest.toml")).unwrap(), ds);
}

#[test]
fn every_problem_is_reported_at_once_with_its_path() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    video(d, "v1", 3, (16, 8));
    video(d, "v2", 2, (16, 8));
    // v1: a frame without ground truth, a mask of another size; v2: kinematics shorter than its frames,
    // a frame of another size; v3: a missing folder.
    std::fs::remove_file(d.join("v1/ground_truth/001.png")).unwrap();
    GrayImage::new(4, 4)
        .save(d.join("v1/simulation/002.png"))
        .unwrap();
    std::fs::write(d.join("v2/kinematics/psm1.txt"), "0\n0\n0.1\n0\n0\n0\n0\n").unwrap();
    RgbImage::new(20, 8)
        .save(d.join("v2/frames/002.png"))
        .unwrap();
    GrayImage::new(20, 8)
        .save(d.join("v2/ground_truth/002.png"))
        .unwrap();
    GrayImage::new(20, 8)
        .save(d.join("v2/simulation/002.png"))
        .unwrap();
    let manifest = format!(
        "name = \"t\"\nframe_width = 16\nframe_height = 8\n{}{}{}",
        entry("v1", "train"),
        entry("v2", "val"),
        entry("v3", "test")
    );
    std::fs::write(d.join("manifest.toml"), manifest).unwrap();
    let err = Dataset::open(d).unwrap_err();
    let DataError::Dataset { problems, .. } = &err else {
        panic!("{err}")
    };
    let text = err.to_string();
    let expect = [
        "v1/ground_truth/001.png: ground truth of frame",
        "v1/simulation/002.png: simulated mask is 4×4 but its frame",
        "v2/frames/002.png: frame is 20×8, expected 16×8",
        "v2/kinematics/psm1.txt: 1 time steps for the 3 frames of video v2",
        "v3/frames: cannot read frames folder of video v3",
        "v3/ground_truth: folder of video v3 does not exist",
    ];
    for e in expect {
        assert!(
            problems.iter().any(|p| p.contains(e)),
            "missing {e:?} in:\n{text}"
        );
    }
    assert!(
        text.starts_with(&format!("{} problem(s) in", problems.len())),
        "{text}"
    );
}

#[test]
fn malformed_manifests_name_the_line() {
    let dir = tempfile::tempdir().unwrap();
    let m = dir.path().join("m.toml");
    std::fs::write(
        &m,
        "name = \"t\"\n[[videos]]\nname = \"a\"\nsplit = \"training\"\n",
    )
    .unwrap();
    let e = Dataset::open(&m).unwrap_err().to_string();
    assert!(e.contains("m.toml:4"), "{e}");
    std::fs::write(&m, "name = \"t\"\nvideos = []\n").unwrap();
    assert!(Dataset::open(&m)
        .unwrap_err()
        .to_string()
        .contains("lists no videos"));
    let e = Dataset::open(&dir.path().join("none"))
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("none/manifest.toml: cannot read") || e.contains("none: cannot read"),
        "{e}"
    );
}

#[test]
fn user_manifests_map_frame_names_to_mask_names() {
    // A layout that is not ours: frames/img_7.png with masks gt/img_7_mask.png, pointed at by absolute paths.
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir_all(d.join("raw/frames")).unwrap();
    std::fs::create_dir_all(d.join("raw/gt")).unwrap();
    for i in [7, 10, 9] {
        RgbImage::new(4, 4)
            .save(d.join(format!("raw/frames/img_{i}.png")))
            .unwrap();
        GrayImage::new(4, 4)
            .save(d.join(format!("raw/gt/img_{i}_mask.png")))
            .unwrap();
    }
    let manifest = format!(
        "name = \"ucl\"\n[[videos]]\nname = \"a\"\nsplit = \"test\"\nframes = \"{}\"\nground_truth = \"{}\"\nground_truth_name = \"{{stem}}_mask.png\"\n",
        d.join("raw/frames").display(),
        d.join("raw/gt").display()
    );
    let m = d.join("elsewhere.toml");
    std::fs::write(&m, manifest).unwrap();
    let ds = Dataset::open(&m).unwrap();
    let names: Vec<_> = ds.videos[0].frames.iter().map(|f| f.name.clone()).collect();
    assert_eq!(names, ["img_7", "img_9", "img_10"]);
    assert!(ds.videos[0].frames[2].ground_truth[0].ends_with("img_10_mask.png"));
    assert_eq!(natural_cmp("frame2", "frame10"), std::cmp::Ordering::Less);
    // Equal numbers: the plain string order decides ('0' < '7'), the one rule of kinseg-io.
    assert_eq!(natural_cmp("a007", "a7"), std::cmp::Ordering::Less);
}

#[test]
fn endovis_2017_layout_unions_labels_except_other() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    for k in [1, 2] {
        let ds = root.join(format!("instrument_dataset_{k}"));
        std::fs::create_dir_all(ds.join("left_frames")).unwrap();
        for tool in [
            "Left_Large_Needle_Driver_labels",
            "Right_Prograsp_Forceps_labels",
            "Other_labels",
        ] {
            std::fs::create_dir_all(ds.join("ground_truth").join(tool)).unwrap();
        }
        for f in 0..2 {
            let name = format!("frame{f:03}.png");
            RgbImage::new(8, 4)
                .save(ds.join("left_frames").join(&name))
                .unwrap();
            // Part values 10 (shaft), 20 (wrist), 30 (clasper) in the tools' label images; Other_labels non-zero.
            let left = GrayImage::from_fn(8, 4, |x, _| {
                Luma([if x == 0 {
                    10
                } else if x == 1 {
                    30
                } else {
                    0
                }])
            });
            let right = GrayImage::from_fn(8, 4, |x, _| Luma([if x == 7 { 20 } else { 0 }]));
            let other = GrayImage::from_fn(8, 4, |x, _| Luma([if x == 4 { 255 } else { 0 }]));
            left.save(
                ds.join("ground_truth/Left_Large_Needle_Driver_labels")
                    .join(&name),
            )
            .unwrap();
            right
                .save(
                    ds.join("ground_truth/Right_Prograsp_Forceps_labels")
                        .join(&name),
                )
                .unwrap();
            other
                .save(ds.join("ground_truth/Other_labels").join(&name))
                .unwrap();
        }
    }
    let splits = BTreeMap::from([("instrument_dataset_1".to_string(), Split::Train)]);
    let ds = open_endovis2017(root, &splits).unwrap();
    assert_eq!(ds.videos.len(), 2);
    assert_eq!(ds.videos[0].split, Split::Train);
    assert_eq!(ds.videos[1].split, Split::Test);
    let rec = &ds.videos[0].frames[1];
    assert_eq!(rec.name, "frame001");
    assert_eq!(rec.ground_truth.len(), 2);
    let gt = load_ground_truth(rec).unwrap();
    let row: Vec<u8> = (0..8).map(|x| gt.get_pixel(x, 2).0[0]).collect();
    assert_eq!(row, [255, 255, 0, 0, 0, 0, 0, 255]);
    // A frame without any label image is reported.
    std::fs::remove_file(
        root.join("instrument_dataset_2/ground_truth/Left_Large_Needle_Driver_labels/frame000.png"),
    )
    .unwrap();
    std::fs::remove_file(
        root.join("instrument_dataset_2/ground_truth/Right_Prograsp_Forceps_labels/frame000.png"),
    )
    .unwrap();
    let e = open_endovis2017(root, &splits).unwrap_err().to_string();
    assert!(
        e.contains(
            "instrument_dataset_2/ground_truth/Left_Large_Needle_Driver_labels/frame000.png: label image of \
             frame"
        ) && e.contains("instrument_dataset_2/left_frames/frame000.png is missing"),
        "{e}"
    );
}

#[test]
fn the_manifest_crop_rule_resolves_per_video_and_is_checked() {
    use kinseg_data::{Crop, CropRule, DVRK_SD_CROP};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    video(d, "v1", 1, (720, 576));
    let open = |crop_line: &str| {
        std::fs::write(
            d.join("manifest.toml"),
            format!("name = \"t\"\n{crop_line}\n{}", entry("v1", "test")),
        )
        .unwrap();
        Dataset::open(d)
    };
    // No rule: by frame size (720×576 is the dVRK SD frame).
    assert_eq!(open("").unwrap().videos[0].crop, Some(DVRK_SD_CROP));
    assert_eq!(
        open("crop = \"auto\"").unwrap().videos[0].crop,
        Some(DVRK_SD_CROP)
    );
    assert_eq!(open("crop = \"none\"").unwrap().videos[0].crop, None);
    let rect = Crop {
        x: 10,
        y: 20,
        width: 100,
        height: 80,
    };
    let ds = open("crop = { x = 10, y = 20, width = 100, height = 80 }").unwrap();
    assert_eq!(ds.videos[0].crop, Some(rect));
    let pre = ds.videos[0].preprocess(64, 80);
    assert_eq!((pre.crop, pre.height, pre.width), (Some(rect), 64, 80));
    // A crop that does not fit and an unknown name are refused, naming what was given.
    let err = open("crop = { x = 700, y = 0, width = 100, height = 80 }")
        .unwrap_err()
        .to_string();
    assert!(err.contains("does not fit its 720×576 frames"), "{err}");
    let err = open("crop = \"dvrk\"").unwrap_err().to_string();
    assert!(err.contains("unknown crop \"dvrk\""), "{err}");
    // The rule round-trips through the manifest's TOML.
    for rule in [
        CropRule::None,
        CropRule::Rect(DVRK_SD_CROP),
        CropRule::Rect(rect),
    ] {
        #[derive(serde::Serialize, serde::Deserialize, PartialEq, Debug)]
        struct W {
            crop: CropRule,
        }
        let text = toml::to_string(&W { crop: rule }).unwrap();
        assert_eq!(
            toml::from_str::<W>(&text).unwrap(),
            W { crop: rule },
            "{text}"
        );
    }
}

#[test]
fn split_names_pad_like_strings() {
    // The synth summary's split column: "val" padded to the width of "train".
    assert_eq!(format!("{:5}|", Split::Val), "val  |");
    assert_eq!(
        format!("{:>5}|{}", Split::Test, Split::Train),
        " test|train"
    );
}
