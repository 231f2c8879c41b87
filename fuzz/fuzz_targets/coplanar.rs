#![no_main]
// See crates/fuzzing: the body of this target, also replayed over the corpus by `cargo test`.
libfuzzer_sys::fuzz_target!(|data: &[u8]| linespace_fuzzing::coplanar(data));
