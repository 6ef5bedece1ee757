//! `kinseg bench` without the binary: `cargo run --release -p kinseg-model --example bench_networks -- MODEL
//! [WIDTH] [HxW] [BATCH] [--train]` prints the same JSON line.

use kinseg_model::bench::{bench, BenchConfig};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let train = args.iter().any(|a| a == "--train");
    let pos: Vec<&String> = args.iter().filter(|a| !a.starts_with("--")).collect();
    let model = pos.first().map_or("rasnet", |s| s.as_str()).parse()?;
    let width = pos.get(1).map_or(Ok(1.0), |s| s.parse())?;
    let (h, w) = pos
        .get(2)
        .and_then(|s| s.split_once('x'))
        .map_or(Ok((256, 320)), |(h, w)| {
            Ok::<_, std::num::ParseIntError>((h.parse()?, w.parse()?))
        })?;
    let batch = pos.get(3).map_or(Ok(2), |s| s.parse())?;
    let r = bench(&BenchConfig {
        model,
        width,
        height: h,
        width_px: w,
        batch,
        train,
        runs: 5,
        warmup: 1,
    })?;
    println!("{}", serde_json::to_string(&r)?);
    Ok(())
}
