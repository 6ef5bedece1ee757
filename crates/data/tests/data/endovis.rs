//! EndoVis 2017 and 2018 in their released layouts: detection, the union tool masks, splits, and clear
//! errors. The datasets are tiny PNGs written here, in the layouts the challenges' releases use
//! (`instrument_dataset_K/left_frames` + `ground_truth/<Tool>_labels`; `seq_K/left_frames` + `labels` with
//! `labels.json`).

use std::collections::BTreeMap;
use std::path::Path;

use image::{GrayImage, Luma, Rgb, RgbImage};
use kinseg_data::{
    load_ground_truth, open_endovis2018, DatasetFormat, EndoVisSplit, Preprocess, Split,
    ENDOVIS2018_TOOL_CLASSES,
};
use kinseg_data::{Dataset, LabelEncoding};

const W: u32 = 8;
const H: u32 = 4;

/// `instrument_dataset_K` for each K in `ks`, two frames each: Left tool with part values 10 (x = 0) and 30
/// (x = 1), Right tool 20 at x = 7, Other_labels 255 at x = 4.
fn endovis2017(root: &Path, ks: &[u32]) {
    for &k in ks {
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
            RgbImage::from_pixel(W, H, Rgb([90, 40, 40]))
                .save(ds.join("left_frames").join(&name))
                .unwrap();
            let label = |pick: &dyn Fn(u32) -> u8| GrayImage::from_fn(W, H, |x, _| Luma([pick(x)]));
            label(&|x| match x {
                0 => 10,
                1 => 30,
                _ => 0,
            })
            .save(
                ds.join("ground_truth/Left_Large_Needle_Driver_labels")
                    .join(&name),
            )
            .unwrap();
            label(&|x| if x == 7 { 20 } else { 0 })
                .save(
                    ds.join("ground_truth/Right_Prograsp_Forceps_labels")
                        .join(&name),
                )
                .unwrap();
            label(&|x| if x == 4 { 255 } else { 0 })
                .save(ds.join("ground_truth/Other_labels").join(&name))
                .unwrap();
        }
    }
}

/// The colours of EndoVis 2018's released `labels.json` (typed from the challenge's file).
const SHAFT: [u8; 3] = [0, 255, 0];
const CLASPER: [u8; 3] = [0, 255, 255];
const WRIST: [u8; 3] = [125, 255, 12];
const KIDNEY: [u8; 3] = [255, 55, 0];
const CLAMPS: [u8; 3] = [0, 255, 125];
const PROBE: [u8; 3] = [12, 255, 141];

/// `seq_K` for each K in `ks`, two frames each; the label row is background, shaft, clasper, wrist, kidney,
/// clamps, ultrasound probe, background.
fn endovis2018(root: &Path, ks: &[u32]) {
    let row = [
        [0, 0, 0],
        SHAFT,
        CLASPER,
        WRIST,
        KIDNEY,
        CLAMPS,
        PROBE,
        [0, 0, 0],
    ];
    for &k in ks {
        let seq = root.join(format!("seq_{k}"));
        std::fs::create_dir_all(seq.join("left_frames")).unwrap();
        std::fs::create_dir_all(seq.join("labels")).unwrap();
        for f in 0..2 {
            let name = format!("frame{f:03}.png");
            RgbImage::from_pixel(W, H, Rgb([120, 60, 50]))
                .save(seq.join("left_frames").join(&name))
                .unwrap();
            RgbImage::from_fn(W, H, |x, _| Rgb(row[x as usize]))
                .save(seq.join("labels").join(&name))
                .unwrap();
        }
    }
}

/// The challenge's `labels.json`, with the shaft's colour changed to `shaft` (to see that the file is read).
fn labels_json(shaft: [u8; 3]) -> String {
    let classes = [
        ("background-tissue", [0, 0, 0]),
        ("instrument-shaft", shaft),
        ("instrument-clasper", CLASPER),
        ("instrument-wrist", WRIST),
        ("kidney-parenchyma", KIDNEY),
        ("covered-kidney", [24, 55, 125]),
        ("thread", [187, 155, 25]),
        ("clamps", CLAMPS),
        ("suturing-needle", [255, 255, 125]),
        ("suction-instrument", [123, 15, 175]),
        ("small-intestine", [124, 155, 5]),
        ("ultrasound-probe", PROBE),
    ];
    let items: Vec<String> = classes
        .iter()
        .enumerate()
        .map(|(i, (n, c))| {
            format!(
                "{{\"name\": \"{n}\", \"color\": [{}, {}, {}], \"classid\": {i}}}",
                c[0], c[1], c[2]
            )
        })
        .collect();
    format!("[\n{}\n]\n", items.join(",\n"))
}

fn row(mask: &GrayImage, y: u32) -> Vec<u8> {
    (0..mask.width())
        .map(|x| mask.get_pixel(x, y).0[0])
        .collect()
}

fn split(text: &str) -> EndoVisSplit {
    text.parse().unwrap()
}

fn err(r: Result<Dataset, kinseg_data::DataError>) -> String {
    r.unwrap_err().to_string()
}

#[test]
fn endovis2017_is_detected_and_its_tools_are_unioned() {
    let dir = tempfile::tempdir().unwrap();
    endovis2017(dir.path(), &[1, 2]);
    assert_eq!(
        DatasetFormat::detect(dir.path()).unwrap(),
        DatasetFormat::EndoVis2017
    );
    let ds = Dataset::open_any(dir.path(), None, Some(&split("train=1;val=2"))).unwrap();
    assert_eq!(ds.name, "EndoVis 2017");
    let names: Vec<(&str, Split)> = ds
        .videos
        .iter()
        .map(|v| (v.name.as_str(), v.split))
        .collect();
    assert_eq!(
        names,
        [
            ("instrument_dataset_1", Split::Train),
            ("instrument_dataset_2", Split::Val)
        ]
    );
    assert_eq!(ds.videos[0].frame_size, (W, H));
    assert!(!ds.has_simulated_masks());
    let rec = &ds.videos[1].frames[1];
    assert_eq!(rec.name, "frame001");
    assert_eq!(rec.ground_truth.len(), 2, "Other_labels is left out");
    assert_eq!(rec.ground_truth_encoding, LabelEncoding::NonZero);
    // Hand-computed: Left tool at x = 0, 1; Right at x = 7; Other_labels' x = 4 stays background.
    let gt = load_ground_truth(rec).unwrap();
    for y in 0..H {
        assert_eq!(row(&gt, y), [255, 255, 0, 0, 0, 0, 0, 255]);
    }
    // The default split puts 1–6 in training.
    let ds = Dataset::open_any(dir.path(), Some(DatasetFormat::EndoVis2017), None).unwrap();
    assert!(ds.videos.iter().all(|v| v.split == Split::Train));
}

#[test]
fn endovis2017_inside_the_release_folders() {
    let dir = tempfile::tempdir().unwrap();
    endovis2017(&dir.path().join("instrument_1_4_training"), &[1, 2]);
    endovis2017(&dir.path().join("instrument_5_8_training"), &[7, 8]);
    // The testing release's folders (no ground truth) are not read.
    std::fs::create_dir_all(
        dir.path()
            .join("instrument_1_4_testing/instrument_dataset_1/left_frames"),
    )
    .unwrap();
    assert_eq!(
        DatasetFormat::detect(dir.path()).unwrap(),
        DatasetFormat::EndoVis2017
    );
    let ds = Dataset::open_any(dir.path(), None, None).unwrap();
    let names: Vec<(&str, Split)> = ds
        .videos
        .iter()
        .map(|v| (v.name.as_str(), v.split))
        .collect();
    assert_eq!(
        names,
        [
            ("instrument_dataset_1", Split::Train),
            ("instrument_dataset_2", Split::Train),
            ("instrument_dataset_7", Split::Val),
            ("instrument_dataset_8", Split::Test),
        ]
    );
}

#[test]
fn endovis2018_tool_colours_from_labels_json_or_the_challenge_table() {
    // Without labels.json: the challenge's instrument colours.
    let dir = tempfile::tempdir().unwrap();
    endovis2018(dir.path(), &[1, 2]);
    assert_eq!(
        DatasetFormat::detect(dir.path()).unwrap(),
        DatasetFormat::EndoVis2018
    );
    let ds = Dataset::open_any(dir.path(), None, Some(&split("train=1;test=2"))).unwrap();
    assert_eq!(ds.name, "EndoVis 2018");
    assert_eq!(ds.videos[1].split, Split::Test);
    let rec = &ds.videos[0].frames[0];
    assert_eq!(
        rec.ground_truth_encoding,
        LabelEncoding::Colours(vec![SHAFT, CLASPER, WRIST])
    );
    assert_eq!(
        ENDOVIS2018_TOOL_CLASSES.map(|(_, c)| c),
        [SHAFT, CLASPER, WRIST]
    );
    // Background, shaft, clasper, wrist, kidney, clamps, probe, background: the robotic parts only.
    let gt = load_ground_truth(rec).unwrap();
    assert_eq!(row(&gt, 0), [0, 255, 255, 255, 0, 0, 0, 0]);

    // A labels.json beside the sequence decides: here the shaft is drawn in the kidney's colour.
    std::fs::write(dir.path().join("seq_2/labels.json"), labels_json(KIDNEY)).unwrap();
    let ds = open_endovis2018(dir.path(), &BTreeMap::new()).unwrap();
    assert!(ds.videos.iter().all(|v| v.split == Split::Test));
    let gt = load_ground_truth(&ds.videos[1].frames[1]).unwrap();
    assert_eq!(row(&gt, 3), [0, 0, 255, 255, 255, 0, 0, 0]);
    // seq_1 has none beside it; the root's is used next (here the shaft is drawn in the probe's colour).
    std::fs::write(dir.path().join("labels.json"), labels_json(PROBE)).unwrap();
    let ds = open_endovis2018(dir.path(), &BTreeMap::new()).unwrap();
    assert_eq!(
        row(&load_ground_truth(&ds.videos[0].frames[0]).unwrap(), 1),
        [0, 0, 255, 255, 0, 0, 255, 0]
    );
    // The default split: 2 is a test sequence, 1 a training one.
    let ds = Dataset::open_any(dir.path(), None, None).unwrap();
    let splits: Vec<Split> = ds.videos.iter().map(|v| v.split).collect();
    assert_eq!(splits, [Split::Train, Split::Test]);
}

#[test]
fn endovis_split_syntax() {
    let s = split("train=1-3,5; val=4 ;test=6");
    assert_eq!(s.train, [1, 2, 3, 5]);
    assert_eq!(s.val, [4]);
    assert_eq!(s.test, [6]);
    assert_eq!(s.to_string(), "train=1,2,3,5;val=4;test=6");
    assert_eq!(s.split_of(5), Some(Split::Train));
    assert_eq!(s.split_of(7), None);
    let d = EndoVisSplit::default_for(DatasetFormat::EndoVis2017).unwrap();
    assert_eq!(d.to_string(), "train=1,2,3,4,5,6;val=7;test=8");
    assert_eq!(EndoVisSplit::default_for(DatasetFormat::Kinseg), None);
    for (text, expected) in [
        ("train=1;val=1", "folder 1 is in two splits"),
        ("train=1;train=2", "train is given twice"),
        ("training=1", "unknown split \"training\""),
        ("train=one", "\"one\" is not a folder number"),
        ("train=3-1", "range \"3-1\" is empty"),
        ("train", "has no '='"),
        ("", "lists no folder"),
    ] {
        let e = text.parse::<EndoVisSplit>().unwrap_err().to_string();
        assert!(
            e.contains(expected) && e.contains("train=1-6;val=7;test=8"),
            "{text}: {e}"
        );
    }
}

#[test]
fn format_names_and_detection_errors() {
    assert_eq!(
        "endovis2018".parse::<DatasetFormat>().unwrap(),
        DatasetFormat::EndoVis2018
    );
    assert_eq!(
        "kinseg".parse::<DatasetFormat>().unwrap().to_string(),
        "kinseg"
    );
    let e = "endovis2019"
        .parse::<DatasetFormat>()
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "unknown dataset format \"endovis2019\"; expected kinseg, endovis2017 or endovis2018"
    );
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir_all(dir.path().join("seq_1/left_frames")).unwrap();
    let e = err(Dataset::open_any(dir.path(), None, None));
    for wanted in [
        "not a dataset folder",
        "manifest.toml",
        "instrument_dataset_K/",
        "seq_K/ folders holding left_frames/ and labels/",
        "--format",
    ] {
        assert!(e.contains(wanted), "{wanted}: {e}");
    }
    // A kinseg manifest carries its own splits.
    std::fs::write(
        dir.path().join("manifest.toml"),
        "name = \"x\"\nvideos = []\n",
    )
    .unwrap();
    assert_eq!(
        DatasetFormat::detect(dir.path()).unwrap(),
        DatasetFormat::Kinseg
    );
    let e = err(Dataset::open_any(dir.path(), None, Some(&split("train=1"))));
    assert!(
        e.contains("applies to endovis2017 and endovis2018 only"),
        "{e}"
    );
}

#[test]
fn endovis_problems_are_reported_with_their_paths() {
    let dir = tempfile::tempdir().unwrap();
    let root = dir.path();
    endovis2017(root, &[1, 2]);
    // A split naming a folder that is not there.
    let e = err(Dataset::open_any(
        root,
        None,
        Some(&split("train=1;val=2;test=3")),
    ));
    assert!(
        e.contains("the split names instrument_dataset 3, which is not there (found: 1, 2)"),
        "{e}"
    );
    // A folder the split leaves out is not read, even when broken.
    std::fs::remove_file(
        root.join("instrument_dataset_2/ground_truth/Right_Prograsp_Forceps_labels/frame001.png"),
    )
    .unwrap();
    let ds = Dataset::open_any(root, None, Some(&split("train=1"))).unwrap();
    assert_eq!(ds.videos.len(), 1);
    // A missing label image.
    let e = err(Dataset::open_any(root, None, Some(&split("train=1;val=2"))));
    assert!(
        e.contains(
            "instrument_dataset_2/ground_truth/Right_Prograsp_Forceps_labels/frame001.png: label image of \
             frame"
        ) && e.contains("is missing"),
        "{e}"
    );
    // A frame of another size, and a label image not of its frame's size.
    let root18 = dir.path().join("e18");
    endovis2018(&root18, &[1, 2]);
    RgbImage::new(W + 2, H)
        .save(root18.join("seq_2/left_frames/frame001.png"))
        .unwrap();
    RgbImage::new(W, H + 1)
        .save(root18.join("seq_1/labels/frame000.png"))
        .unwrap();
    let e = err(Dataset::open_any(
        &root18,
        Some(DatasetFormat::EndoVis2018),
        Some(&split("train=1,2")),
    ));
    assert!(
        e.contains("seq_2/left_frames/frame001.png: frame is 10×4, the video's first frame is 8×4"),
        "{e}"
    );
    assert!(
        e.contains("seq_1/labels/frame000.png: label image is 8×5 but its frame"),
        "{e}"
    );
    // A labels.json without instrument classes.
    std::fs::write(
        root18.join("labels.json"),
        "[{\"name\": \"kidney\", \"color\": [1, 2, 3]}]",
    )
    .unwrap();
    let e = err(Dataset::open_any(&root18, None, Some(&split("train=1"))));
    assert!(e.contains("labels.json: no class named instrument-"), "{e}");
    std::fs::write(
        root18.join("labels.json"),
        "[{\"name\": \"instrument-shaft\", \"color\": [1, 2]}]",
    )
    .unwrap();
    let e = err(Dataset::open_any(&root18, None, Some(&split("train=1"))));
    assert!(
        e.contains("\"color\" must be three integers in 0…255"),
        "{e}"
    );
}

#[test]
fn endovis_frames_preprocess_sensibly() {
    // 2017: the challenge's crop, 1280×1024 from (320, 28), takes off the black side borders.
    let p = Preprocess {
        height: 256,
        width: 320,
        ..Preprocess::for_frame_size(1920, 1080)
    };
    let c = p.crop.unwrap();
    assert_eq!((c.x, c.y, c.width, c.height), (320, 28, 1280, 1024));
    let frame = RgbImage::from_fn(1920, 1080, |x, _| {
        if (320..1600).contains(&x) {
            Rgb([150, 80, 70])
        } else {
            Rgb([0, 0, 0])
        }
    });
    let out = p.frame(&frame).unwrap();
    assert_eq!(out.dimensions(), (320, 256));
    // No border pixel reaches the output (Catmull–Rom of a constant region is that constant, ±1 rounding).
    assert!(out.pixels().all(|px| px
        .0
        .iter()
        .zip([150u8, 80, 70])
        .all(|(a, b)| a.abs_diff(b) <= 1)));
    // 2018: already 1280×1024, kept whole; the mask resizes by exactly 4 (output x takes input 4x + 2).
    let p = Preprocess::for_frame_size(1280, 1024);
    assert_eq!(p.crop, None);
    let mask = GrayImage::from_fn(1280, 1024, |x, _| Luma([if x == 6 { 255 } else { 0 }]));
    let m = p.mask(&mask).unwrap();
    assert_eq!(m.dimensions(), (320, 256));
    let on: Vec<u32> = (0..320)
        .filter(|&x| m.get_pixel(x, 0).0[0] == 255)
        .collect();
    assert_eq!(on, [1]);
}
