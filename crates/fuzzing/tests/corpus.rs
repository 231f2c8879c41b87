//! Every file of `fuzz/corpus/<target>/` and `fuzz/regressions/<target>/` through its target
//! (on stable Rust, in `cargo test`): the fuzzers' seeds and every input that once failed.

use std::path::PathBuf;

#[test]
fn corpus_and_regressions_pass() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../fuzz");
    let mut ran = 0;
    for (name, target) in linespace_fuzzing::TARGETS {
        for dir in ["corpus", "regressions"] {
            let Ok(entries) = std::fs::read_dir(root.join(dir).join(name)) else { continue };
            let mut files: Vec<PathBuf> = entries.filter_map(|e| e.ok()).map(|e| e.path()).filter(|p| p.is_file()).collect();
            files.sort();
            for f in files {
                let data = std::fs::read(&f).unwrap();
                let r = std::panic::catch_unwind(|| target(&data));
                assert!(r.is_ok(), "{name}: {} fails", f.display());
                ran += 1;
            }
        }
    }
    assert!(ran >= 16, "only {ran} corpus files found");
}
