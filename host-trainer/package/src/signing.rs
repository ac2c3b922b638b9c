//! Operator keys and package signatures on the host (Ed25519, `ed25519-dalek`).
//!
//! Keys are PKCS#8 / SubjectPublicKeyInfo PEM files, the format OpenSSL writes
//! (`openssl genpkey -algorithm ed25519`), so an operator's existing tooling can make, inspect
//! or store them. `operator.key` is the secret half (mode 0600), `operator.pub` the public half
//! that a flight image is built to trust. The trailer layout is `ckmfly_shared::signature`.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use ckmfly_shared::signature::{SIGNED_TRAILER_LEN, TRAILER_LEN, Trailer};
pub use ed25519_dalek::SigningKey;
use ed25519_dalek::pkcs8::{DecodePrivateKey, DecodePublicKey, EncodePrivateKey, EncodePublicKey};
use ed25519_dalek::{Signer, VerifyingKey};

/// The public half's path for a secret key at `key`: the same name with `.pub`.
pub fn public_key_path(key: &Path) -> PathBuf {
    key.with_extension("pub")
}

/// A new operator key from the operating system's random source.
pub fn generate() -> anyhow::Result<SigningKey> {
    use rand::TryRngCore;
    let mut seed = [0u8; 32];
    rand::rngs::OsRng
        .try_fill_bytes(&mut seed)
        .context("reading the operating system's random source")?;
    Ok(SigningKey::from_bytes(&seed))
}

/// Writes `key` to `path` (PKCS#8 PEM, owner-only) and its public half beside it. Refuses to
/// replace an existing key unless `force`: a lost operator key cannot be recovered.
pub fn write_key_pair(key: &SigningKey, path: &Path, force: bool) -> anyhow::Result<PathBuf> {
    let public = public_key_path(path);
    for existing in [path, public.as_path()] {
        if existing.exists() && !force {
            bail!(
                "{} exists; pass --force to replace it (packages signed by the old key will \
                 no longer fly on images built to trust the new one)",
                existing.display()
            );
        }
    }
    // PKCS#8 v1 (no embedded public key): the form OpenSSL 3.0 reads and writes.
    let secret_pem = ed25519_dalek::pkcs8::KeypairBytes {
        secret_key: key.to_bytes(),
        public_key: None,
    }
    .to_pkcs8_pem(Default::default())
    .context("encoding the secret key as PKCS#8 PEM")?;
    let public_pem = key
        .verifying_key()
        .to_public_key_pem(Default::default())
        .context("encoding the public key as PEM")?;
    write_secret(path, secret_pem.as_bytes())?;
    ckmfly_radio::files::write_atomic(&public, public_pem.as_bytes())?;
    Ok(public)
}

fn write_secret(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    ckmfly_radio::files::write_atomic(path, bytes)?;
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o600))
            .with_context(|| format!("making {} readable by its owner only", path.display()))?;
    }
    Ok(())
}

/// Reads an operator's secret key (PKCS#8 PEM).
pub fn read_signing_key(path: &Path) -> anyhow::Result<SigningKey> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the signing key {}", path.display()))?;
    SigningKey::from_pkcs8_pem(&text).map_err(|e| {
        anyhow::anyhow!(
            "{} is not an Ed25519 private key in PKCS#8 PEM ({e}); make one with `ckmfly keygen`",
            path.display()
        )
    })
}

/// Reads a public key (SubjectPublicKeyInfo PEM, as `ckmfly keygen` writes beside the key).
pub fn read_public_key(path: &Path) -> anyhow::Result<[u8; 32]> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the public key {}", path.display()))?;
    let key = VerifyingKey::from_public_key_pem(&text).map_err(|e| {
        anyhow::anyhow!(
            "{} is not an Ed25519 public key in PEM ({e}); `ckmfly keygen` writes one beside \
             the secret key",
            path.display()
        )
    })?;
    Ok(key.to_bytes())
}

/// The package part of a package file: the whole file, or the file without its trailer.
/// Refuses anything else, so a truncated or padded file is not signed by mistake.
pub fn unsigned_part(bytes: &[u8]) -> anyhow::Result<&[u8]> {
    // The aircraft's own split (header length, trailer form), without the signature check.
    let (package, _) = ckmfly_firmware::signature::split_signed(bytes)
        .map_err(|e| anyhow::anyhow!("package file: {e}"))?;
    Ok(package)
}

/// Signs a package: returns the package followed by its trailer. An already signed package is
/// re-signed (its old trailer dropped).
pub fn sign_package(bytes: &[u8], key: &SigningKey) -> anyhow::Result<Vec<u8>> {
    let package = unsigned_part(bytes)?;
    let public_key = key.verifying_key().to_bytes();
    let mut signed = Vec::with_capacity(package.len() + TRAILER_LEN);
    signed.extend_from_slice(package);
    signed.extend_from_slice(&Trailer::signed_prefix(&public_key));
    let signature = key.sign(&signed).to_bytes();
    debug_assert_eq!(signed.len(), package.len() + SIGNED_TRAILER_LEN);
    signed.extend_from_slice(&signature);
    Ok(signed)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_round_trip_through_pem_and_are_not_overwritten() {
        let dir = std::env::temp_dir().join(format!("ckmfly-keys-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let path = dir.join("operator.key");
        let key = generate().unwrap();
        let public = write_key_pair(&key, &path, false).unwrap();
        assert_eq!(public, dir.join("operator.pub"));
        assert_eq!(read_signing_key(&path).unwrap().to_bytes(), key.to_bytes());
        assert_eq!(
            read_public_key(&public).unwrap(),
            key.verifying_key().to_bytes()
        );
        let refused = write_key_pair(&generate().unwrap(), &path, false).unwrap_err();
        assert!(refused.to_string().contains("--force"), "{refused}");
        assert_eq!(read_signing_key(&path).unwrap().to_bytes(), key.to_bytes());
        // A public key is not a secret key, and the error says what the file should be.
        let wrong = read_signing_key(&public).unwrap_err().to_string();
        assert!(wrong.contains("PKCS#8"), "{wrong}");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&path).unwrap().permissions().mode();
            assert_eq!(mode & 0o777, 0o600);
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }

    /// A key pair made by `openssl genpkey -algorithm ed25519` (OpenSSL 3.0.19) and its
    /// `openssl pkey -pubout`: an operator's existing keys work as they are. (OpenSSL reads the
    /// keys `write_key_pair` writes too: `openssl pkey -in operator.key -noout -text`.)
    #[test]
    fn openssl_keys_are_read() {
        let dir = std::env::temp_dir().join(format!("ckmfly-openssl-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let (secret, public) = (dir.join("op.key"), dir.join("op.pub"));
        std::fs::write(
            &secret,
            "-----BEGIN PRIVATE KEY-----\n\
             MC4CAQAwBQYDK2VwBCIEINuegln62q9phvd8cGYCCycrCzrzwPB1uVXz5OS1NSjp\n\
             -----END PRIVATE KEY-----\n",
        )
        .unwrap();
        std::fs::write(
            &public,
            "-----BEGIN PUBLIC KEY-----\n\
             MCowBQYDK2VwAyEA62es56+nWl1x1nty6GKjqaf9wrhGDLV8BIayRcJW94s=\n\
             -----END PUBLIC KEY-----\n",
        )
        .unwrap();
        let key = read_signing_key(&secret).unwrap();
        assert_eq!(key.to_bytes()[..3], [0xdb, 0x9e, 0x82]);
        assert_eq!(
            read_public_key(&public).unwrap(),
            key.verifying_key().to_bytes()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
