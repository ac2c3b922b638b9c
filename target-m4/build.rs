//! Puts memory.x on the linker path and rebuilds when the recorded scenario changes.
use std::path::PathBuf;

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
    for file in ["inputs.bin", "commands.bin", "uav.bin", "bench_actor.ckmf"] {
        println!("cargo:rerun-if-changed=scenario/{file}");
    }
}
