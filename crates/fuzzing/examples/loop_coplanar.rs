//! Random inputs through the `coplanar` fuzz target on stable Rust (a quick loop between
//! fuzzing runs): `cargo run --release -p linespace-fuzzing --example loop_coplanar -- N [SEED]`.
fn main() {
    let n: usize = std::env::args().nth(1).and_then(|s| s.parse().ok()).unwrap_or(200);
    let seed: u64 = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(7);
    let mut rng = linespace_geom::rng::SplitMix64::new(seed);
    let (mut ran, mut failed) = (0, 0);
    for k in 0..n {
        let len = 40 + rng.below(120);
        let data: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
        if linespace_fuzzing::config(&data, 4).is_some() {
            ran += 1;
        }
        if std::panic::catch_unwind(|| linespace_fuzzing::coplanar(&data)).is_err() {
            failed += 1;
            let path = std::env::temp_dir().join(format!("coplanar-failure-{k}.bin"));
            std::fs::write(&path, &data).expect("write the failing input");
            eprintln!("input {k} failed: {}", path.display());
        }
    }
    println!("{ran} of {n} inputs made a configuration; {failed} failed");
}
