//! Random inputs through one engine fuzz target on stable Rust (a quick loop between fuzzing
//! runs): `cargo run --release -p linespace-fuzzing --example fuzz_loop -- TARGET N [SEED]`,
//! TARGET one of `coplanar`, `ao`, `shadows`, `clusters`. A failing input is written to the
//! temporary directory (replay it with `cargo fuzz run TARGET FILE`).
fn main() {
    let target = std::env::args().nth(1).unwrap_or_else(|| "coplanar".into());
    let n: usize = std::env::args().nth(2).and_then(|s| s.parse().ok()).unwrap_or(200);
    let seed: u64 = std::env::args().nth(3).and_then(|s| s.parse().ok()).unwrap_or(7);
    let run: fn(&[u8]) = match target.as_str() {
        "coplanar" => linespace_fuzzing::coplanar,
        "ao" => linespace_fuzzing::ao,
        "shadows" => linespace_fuzzing::shadows,
        "clusters" => linespace_fuzzing::clusters,
        t => {
            eprintln!("fuzz_loop: unknown target {t:?} (coplanar, ao, shadows or clusters)");
            std::process::exit(2);
        }
    };
    let mut rng = linespace_geom::rng::SplitMix64::new(seed);
    let (mut ran, mut failed) = (0, 0);
    for k in 0..n {
        let len = 40 + rng.below(120);
        let data: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
        if linespace_fuzzing::config(&data, 4).is_some() {
            ran += 1;
        }
        if std::panic::catch_unwind(|| run(&data)).is_err() {
            failed += 1;
            let path = std::env::temp_dir().join(format!("{target}-failure-{k}.bin"));
            std::fs::write(&path, &data).expect("write the failing input");
            eprintln!("input {k} failed: {}", path.display());
        }
    }
    println!("{target}: {ran} of {n} inputs made a configuration; {failed} failed");
    if failed > 0 {
        std::process::exit(1);
    }
}
