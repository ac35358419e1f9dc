//! With the `learn` feature, bakes libtorch's library folder into the binaries' rpath, so that
//! `sgdor` runs with no LD_LIBRARY_PATH. `.ci/env` sets `LIBTORCH` (tch's own variable).

fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    println!("cargo:rerun-if-changed=build.rs");
    if std::env::var_os("CARGO_FEATURE_LEARN").is_none() {
        return;
    }
    if let Some(dir) = std::env::var_os("LIBTORCH") {
        let lib = std::path::Path::new(&dir).join("lib");
        println!("cargo:rustc-link-arg=-Wl,-rpath,{}", lib.display());
    }
}
