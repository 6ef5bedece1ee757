//! No input makes a reader panic: seeded mutations (byte flips, insertions, truncations, splices) of valid
//! inputs of every text format, fed to every parser. Each must return Ok or Err, never unwind.

use kinseg_kinematics::dvrk_json::parse_dvrk_json;
use kinseg_kinematics::readers::csv::parse_csv;
use kinseg_kinematics::readers::matrix::{parse_matrix, Layout};
use kinseg_kinematics::{ArmKind, Psm, Rig};

use crate::common::fixture;

struct Rng(u64);
impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: usize) -> usize {
        (self.next() % n.max(1) as u64) as usize
    }
}

const ALPHABET: &[u8] = b"0123456789.,-+eE \t\n\r#%\"[]{}=:/*abcxyzNaNinf\xc3\xa9\xe2\x80\x94\x00";

fn mutate(rng: &mut Rng, seed: &[u8]) -> Vec<u8> {
    let mut v = seed.to_vec();
    for _ in 0..=rng.below(4) {
        match rng.below(5) {
            0 if !v.is_empty() => {
                let i = rng.below(v.len());
                v[i] = ALPHABET[rng.below(ALPHABET.len())];
            }
            1 => {
                let i = rng.below(v.len() + 1);
                v.insert(i, ALPHABET[rng.below(ALPHABET.len())]);
            }
            2 if !v.is_empty() => {
                let i = rng.below(v.len());
                v.truncate(i);
            }
            3 if v.len() > 2 => {
                let (a, b) = (rng.below(v.len()), rng.below(v.len()));
                let (a, b) = (a.min(b), a.max(b));
                let chunk = v[a..b].to_vec();
                let at = rng.below(v.len());
                v.splice(at..at, chunk);
            }
            _ if !v.is_empty() => {
                let i = rng.below(v.len());
                v.remove(i);
            }
            _ => {}
        }
    }
    v
}

fn seeds() -> Vec<(String, Vec<u8>)> {
    let mut out = vec![
        (
            "matrix".to_string(),
            b"# m\n0 0.1\n0 0\n0.1,0.12\n0 0\n0 0\n0 0\n0.5 0.6\n".to_vec(),
        ),
        (
            "rig".to_string(),
            Rig::default().to_toml_string().into_bytes(),
        ),
    ];
    for name in [
        "dvrk_json/psm.json",
        "dvrk_json/LARGE_NEEDLE_DRIVER_400006.json",
        "dvrk_json/ecm.json",
    ] {
        out.push(("json".into(), std::fs::read(fixture(name)).unwrap()));
    }
    if let Ok(entries) = std::fs::read_dir(fixture("csv")) {
        for e in entries.flatten() {
            if e.path().extension().is_some_and(|x| x == "csv") {
                out.push(("csv".into(), std::fs::read(e.path()).unwrap()));
            }
        }
    }
    out
}

#[test]
fn mutated_inputs_never_panic() {
    let psm = Psm::large_needle_driver();
    let mut rng = Rng(2020);
    let seeds = seeds();
    assert!(
        seeds.iter().any(|(k, _)| k == "csv"),
        "CSV fixtures missing"
    );
    let mut parsed_ok = 0;
    for round in 0..4000 {
        let (kind, seed) = &seeds[round % seeds.len()];
        let bytes = mutate(&mut rng, seed);
        let text = String::from_utf8_lossy(&bytes);
        let result = std::panic::catch_unwind(|| match kind.as_str() {
            "matrix" | "csv" => {
                for arm in [ArmKind::Psm, ArmKind::Ecm] {
                    let t = if kind == "csv" {
                        parse_csv(&text, "m", arm)
                    } else {
                        parse_matrix(
                            &text,
                            "m",
                            arm,
                            [None, Some(Layout::JointsByRows)][round % 2],
                        )
                    };
                    if let Ok(t) = t {
                        let _ = t.check_psm(&psm, round % 3 == 0);
                        for s in 0..t.num_steps() {
                            let q = t.step(s).unwrap_or_default();
                            let _ = psm.tip(q);
                            let _ = t.location(s, q.len());
                        }
                        return true;
                    }
                }
                false
            }
            "rig" => Rig::from_toml_str(&text, "r")
                .is_ok_and(|r| r.psm_base_in_camera_cv("PSM1", None).is_ok()),
            _ => parse_dvrk_json(&text, "j").is_ok(),
        });
        match result {
            Ok(ok) => parsed_ok += usize::from(ok),
            Err(_) => panic!("{kind} parser panicked on {:?}", text),
        }
    }
    // The mutations are mild enough that a fair share still parses (the test exercises the success paths too).
    assert!(
        parsed_ok > 150,
        "only {parsed_ok} of 4000 mutated inputs parsed"
    );
}
