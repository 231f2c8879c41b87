//! `cargo run -p linespace-fuzzing --example describe -- FILE`: the engine configuration a fuzz
//! input builds, as JSON.
fn main() {
    let path = std::env::args().nth(1).expect("usage: describe FILE");
    println!("{}", linespace_fuzzing::describe(&std::fs::read(path).expect("read")));
}
