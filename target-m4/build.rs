//! Puts memory.x on the linker path, rebuilds when the recorded scenario changes, and compiles
//! the operator keys the image trusts into it.
//!
//! `CKMFLY_TRUSTED_KEYS`: one or more public-key files (`ckmfly keygen` writes `operator.pub`,
//! SubjectPublicKeyInfo PEM), separated by `:`. A release image needs at least one; only the
//! `accept-unsigned` development image may be built without.
use std::path::PathBuf;

use ed25519_dalek::VerifyingKey;
use ed25519_dalek::pkcs8::DecodePublicKey;

fn main() {
    let out = PathBuf::from(std::env::var_os("OUT_DIR").expect("cargo sets OUT_DIR"));
    std::fs::copy("memory.x", out.join("memory.x")).expect("copy memory.x");
    println!("cargo:rustc-link-search={}", out.display());
    println!("cargo:rerun-if-changed=memory.x");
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
    if keys.is_empty() && !development {
        panic!(
            "no trusted operator key: build with CKMFLY_TRUSTED_KEYS=path/to/operator.pub \
             (`ckmfly keygen` makes one), or with --features accept-unsigned for a development \
             image that flies unsigned packages"
        );
    }
    let rows: Vec<String> = keys.iter().map(|k| format!("    {k:?},\n")).collect();
    let source = format!(
        "/// Operator keys this image flies packages from (build.rs, CKMFLY_TRUSTED_KEYS).\n\
         pub static TRUSTED_KEYS: [[u8; 32]; {}] = [\n{}];\n",
        keys.len(),
        rows.concat()
    );
    std::fs::write(out.join("trusted_keys.rs"), source).expect("write trusted_keys.rs");
}
