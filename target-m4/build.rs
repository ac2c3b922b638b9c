//! Gives each image its memory layout (the flight image `flight-memory.x`, the boot stage
//! `boot-memory.x`, each as `memory.x` in a folder of its own on that binary's linker path),
//! rebuilds when the recorded scenario changes, and compiles the operator keys the boot stage
//! trusts on a blank aircraft into it.
//!
//! `CKMFLY_TRUSTED_KEYS`: one to four public-key files (`ckmfly keygen` writes `operator.pub`,
//! SubjectPublicKeyInfo PEM), separated by `:`. A release boot stage needs at least one; only
//! the `accept-unsigned` development boot stage may be built without.
use std::path::PathBuf;

use ed25519_dalek::VerifyingKey;
use ed25519_dalek::pkcs8::DecodePublicKey;

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    for (bin, layout) in [
        ("ckmfly-target-m4", "flight-memory.x"),
        ("ckmfly-boot", "boot-memory.x"),
    ] {
        let dir = out.join(bin);
        std::fs::create_dir_all(&dir).expect("create the layout folder");
        std::fs::copy(layout, dir.join("memory.x")).expect("copy the memory layout");
        println!("cargo:rustc-link-arg-bin={bin}=-L{}", dir.display());
        println!("cargo:rerun-if-changed={layout}");
    }
    for file in ["inputs.bin", "commands.bin", "uav.bin", "bench_actor.ckmf"] {
        println!("cargo:rerun-if-changed=scenario/{file}");
    }
    println!("cargo:rerun-if-env-changed=CKMFLY_TRUSTED_KEYS");
    let development = std::env::var_os("CARGO_FEATURE_ACCEPT_UNSIGNED").is_some();
    let listed = std::env::var("CKMFLY_TRUSTED_KEYS").unwrap_or_default();
    let mut keys = Vec::new();
    for path in listed.split(':').filter(|p| !p.is_empty()) {
        println!("cargo:rerun-if-changed={path}");
        let text = std::fs::read_to_string(path)
            .unwrap_or_else(|e| panic!("CKMFLY_TRUSTED_KEYS: reading {path}: {e}"));
        let key = VerifyingKey::from_public_key_pem(&text).unwrap_or_else(|e| {
            panic!("CKMFLY_TRUSTED_KEYS: {path} is not an Ed25519 public key in PEM: {e}")
        });
        keys.push(key.to_bytes());
    }
    if keys.len() > 4 {
        panic!(
            "CKMFLY_TRUSTED_KEYS: {} keys; the boot stage trusts at most 4",
            keys.len()
        );
    }
    if keys.is_empty() && !development {
        panic!(
            "no trusted operator key: build with CKMFLY_TRUSTED_KEYS=path/to/operator.pub \
             (`ckmfly keygen` makes one), or with --features accept-unsigned for a development \
             image that flies unsigned packages"
        );
    }
    let rows: Vec<String> = keys.iter().map(|k| format!("    {k:?},\n")).collect();
    let source = format!(
        "/// Operator keys a blank aircraft trusts (build.rs, CKMFLY_TRUSTED_KEYS); key updates\n\
         /// change the set from there (ckmfly_firmware::boot).\n\
         pub static TRUSTED_KEYS: [[u8; 32]; {}] = [\n{}];\n",
        keys.len(),
        rows.concat()
    );
    std::fs::write(out.join("trusted_keys.rs"), source).expect("write trusted_keys.rs");
}
