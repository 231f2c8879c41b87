//! Links Embree 3 for the stochastic baseline's shadow rays when it is installed (Debian:
//! `libembree-dev`), or when the `embree` feature asks for it. `LINESPACE_EMBREE=0` turns the
//! detection off; `EMBREE_LIB_DIR` names a non-standard folder.

use std::path::Path;

fn main() {
    println!("cargo::rustc-check-cfg=cfg(linespace_embree)");
    println!("cargo:rerun-if-env-changed=LINESPACE_EMBREE");
    println!("cargo:rerun-if-env-changed=EMBREE_LIB_DIR");
    let wanted = std::env::var_os("CARGO_FEATURE_EMBREE").is_some();
    let disabled = std::env::var("LINESPACE_EMBREE").map(|v| v == "0").unwrap_or(false);
    let mut dirs: Vec<String> = std::env::var("EMBREE_LIB_DIR").into_iter().collect();
    dirs.extend(["/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib", "/usr/local/lib"].map(String::from));
    let found = dirs.iter().find(|d| Path::new(d).join("libembree3.so").exists());
    match (found, wanted, disabled) {
        (Some(dir), _, false) | (Some(dir), true, _) => {
            println!("cargo:rustc-link-search=native={dir}");
            println!("cargo:rustc-link-lib=dylib=embree3");
            println!("cargo:rustc-cfg=linespace_embree");
        }
        (None, true, _) => panic!("the `embree` feature needs Embree 3 (apt-get install libembree-dev, or set EMBREE_LIB_DIR)"),
        _ => {}
    }
}
