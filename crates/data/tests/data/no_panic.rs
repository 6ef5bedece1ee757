//! No manifest or camera file makes a reader panic: seeded mutations of valid files.

use kinseg_data::Dataset;
use kinseg_render::Camera;

fn next(state: &mut u64) -> u64 {
    *state = state.wrapping_add(0x9E37_79B9_7F4A_7C15);
    let mut z = *state;
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

fn mutate(state: &mut u64, seed: &str) -> String {
    const ALPHABET: &[u8] = b"0123456789.-+ \n\"[]{}=,abz#\xc3\xa9";
    let mut v = seed.as_bytes().to_vec();
    for _ in 0..=(next(state) % 3) {
        let i = (next(state) as usize) % (v.len() + 1);
        match next(state) % 3 {
            0 if i < v.len() => v[i] = ALPHABET[(next(state) as usize) % ALPHABET.len()],
            1 => v.insert(i, ALPHABET[(next(state) as usize) % ALPHABET.len()]),
            _ => v.truncate(i),
        }
    }
    String::from_utf8_lossy(&v).into_owned()
}

#[test]
fn mutated_manifests_and_cameras_never_panic() {
    let dir = tempfile::tempdir().unwrap();
    let manifest = "name = \"t\"\nframe_width = 16\nframe_height = 8\n[[videos]]\nname = \"v1\"\nsplit = \"train\"\n\
                    frames = \"v1/frames\"\nground_truth = \"v1/gt\"\n[videos.kinematics]\npsm1 = \"v1/k.txt\"\nlayout = \"joints-by-rows\"\n";
    std::fs::create_dir_all(dir.path().join("v1/frames")).unwrap();
    std::fs::create_dir_all(dir.path().join("v1/gt")).unwrap();
    image::RgbImage::new(16, 8)
        .save(dir.path().join("v1/frames/000.png"))
        .unwrap();
    image::GrayImage::new(16, 8)
        .save(dir.path().join("v1/gt/000.png"))
        .unwrap();
    std::fs::write(dir.path().join("v1/k.txt"), "0\n0\n0.1\n0\n0\n0\n0\n").unwrap();
    let camera = Camera::default().to_toml_string();
    let mut state = 7u64;
    let path = dir.path().join("manifest.toml");
    let mut opened = 0;
    for round in 0..1500 {
        if round % 2 == 0 {
            let text = mutate(&mut state, manifest);
            std::fs::write(&path, &text).unwrap();
            let r = std::panic::catch_unwind(|| Dataset::open(dir.path()).is_ok());
            opened +=
                usize::from(r.unwrap_or_else(|_| panic!("manifest reader panicked on {text:?}")));
        } else {
            let text = mutate(&mut state, &camera);
            let r =
                std::panic::catch_unwind(|| Camera::from_toml_str(&text, "camera.toml").is_ok());
            opened +=
                usize::from(r.unwrap_or_else(|_| panic!("camera reader panicked on {text:?}")));
        }
    }
    assert!(
        opened > 50,
        "only {opened} of 1500 mutated files were accepted"
    );
}
