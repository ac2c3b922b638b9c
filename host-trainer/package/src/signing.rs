//! Operator keys and package signatures on the host (Ed25519, `ed25519-dalek`).
//!
//! Keys are PKCS#8 / SubjectPublicKeyInfo PEM files, the format OpenSSL writes
//! (`openssl genpkey -algorithm ed25519`), so an operator's existing tooling can make, inspect
//! or store them. `operator.key` is the secret half (mode 0600), `operator.pub` the public half
//! that a flight image is built to trust. The trailer layout is `ckmfly_shared::signature`.
//!
//! Every signed package carries a sequence number and a validity window. The numbers come from
//! `operator.counter`, kept beside the key: `{"public_key": hex, "next_sequence": n}`, written
//! by `keygen`, advanced (under a lock file, atomically) *before* a package is signed, so a
//! number is never used twice even when a run dies half way. The aircraft refuses a number below
//! the highest it accepted, so a counter must never go back: when a key is replaced, the new
//! counter starts where the old one stopped (`keygen --first-sequence`).

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use ckmfly_shared::keyupdate::{KeyAction, KeyUpdate};
use ckmfly_shared::signature::{SIGNED_TRAILER_LEN, Stamp, TRAILER_LEN, Trailer, Validity};
use ckmfly_types::file::{FileAction, FileError, FileResult};
pub use ed25519_dalek::SigningKey;
use ed25519_dalek::pkcs8::{DecodePrivateKey, DecodePublicKey, EncodePrivateKey, EncodePublicKey};
use ed25519_dalek::{Signer as _, VerifyingKey};

/// The public half's path for a secret key at `key`: the same name with `.pub`.
pub fn public_key_path(key: &Path) -> PathBuf {
    key.with_extension("pub")
}

/// A new operator key from the operating system's random source.
pub fn generate() -> Result<SigningKey, SigningError> {
    use rand::TryRngCore;
    let mut seed = [0u8; 32];
    rand::rngs::OsRng
        .try_fill_bytes(&mut seed)
        .map_err(|e| SigningError::RandomSource(e.to_string()))?;
    Ok(SigningKey::from_bytes(&seed))
}

/// Writes `key` to `path` (PKCS#8 PEM, owner-only), its public half beside it, and its
/// sequence counter starting at `first_sequence` (1 for a new fleet; where the old key's
/// counter stopped when a key is replaced). Refuses to replace an existing key unless `force`:
/// a lost operator key cannot be recovered.
pub fn write_key_pair(
    key: &SigningKey,
    path: &Path,
    force: bool,
    first_sequence: u64,
) -> Result<PathBuf, SigningError> {
    let public = public_key_path(path);
    let counter = counter_path(path);
    for existing in [path, public.as_path(), counter.as_path()] {
        if existing.exists() && !force {
            return Err(SigningError::KeyExists(existing.display().to_string()));
        }
    }
    // PKCS#8 v1 (no embedded public key): the form OpenSSL 3.0 reads and writes.
    let secret_pem = ed25519_dalek::pkcs8::KeypairBytes {
        secret_key: key.to_bytes(),
        public_key: None,
    }
    .to_pkcs8_pem(Default::default())
    .map_err(|e| SigningError::Encoding(e.to_string()))?;
    let public_pem = key
        .verifying_key()
        .to_public_key_pem(Default::default())
        .map_err(|e| SigningError::Encoding(e.to_string()))?;
    write_secret(path, secret_pem.as_bytes())?;
    ckmfly_radio::files::write_atomic(&public, public_pem.as_bytes())?;
    write_counter(path, &key.verifying_key().to_bytes(), first_sequence)?;
    Ok(public)
}

fn write_secret(path: &Path, bytes: &[u8]) -> Result<(), SigningError> {
    Ok(ckmfly_radio::files::write_secret_atomic(path, bytes)?)
}

/// Why a key, its counter or a window cannot be used. Nothing is signed or written when one
/// of these is returned.
#[derive(Debug, thiserror::Error)]
pub enum SigningError {
    /// The secret key file can be read by other users.
    #[error(
        "{path} is readable by others (mode {mode:o}); an operator key must be owner-only: \
         chmod 600 {path}"
    )]
    KeyReadableByOthers {
        /// The key file.
        path: String,
        /// Its permission bits.
        mode: u32,
    },
    /// No counter file beside the key.
    #[error(
        "{path} is missing: the sequence counter lives beside the operator key (`ckmfly keygen` \
         writes it). If the key was moved, move its counter with it; never start one again from \
         1, the aircraft refuses numbers below the highest it accepted"
    )]
    CounterMissing {
        /// Where it should be.
        path: String,
    },
    /// The counter file does not read.
    #[error("{path} is not a ckmfly sequence counter ({why}); restore it from a backup")]
    CounterCorrupt {
        /// The counter file.
        path: String,
        /// What is wrong.
        why: String,
    },
    /// The counter belongs to another key.
    #[error("{path} counts for another key ({found}), not {expected}")]
    CounterForAnotherKey {
        /// The counter file.
        path: String,
        /// The key it names.
        found: String,
        /// The key beside it.
        expected: String,
    },
    /// The key was replaced (`keygen --continue-from`): its numbers go on in the new key's
    /// counter, and it signs nothing more.
    #[error(
        "{path}: this key was replaced by {by} (`ckmfly keygen --continue-from`); sign with the \
         new key, whose counter goes on from this one"
    )]
    CounterReplaced {
        /// The counter file.
        path: String,
        /// The new key (hex).
        by: String,
    },
    /// The counter ran out (it would pass `u64::MAX`).
    #[error("{path} has no sequence numbers left")]
    CounterExhausted {
        /// The counter file.
        path: String,
    },
    /// A key file would be replaced without `--force`.
    #[error(
        "{0} exists; pass --force to replace it (packages signed by the old key will no longer \
         fly on images built to trust the new one)"
    )]
    KeyExists(String),
    /// A key-update record would be replaced without `--force`.
    #[error("{0} exists; pass --force to replace it")]
    RecordExists(String),
    /// The secret key file is not an Ed25519 key.
    #[error(
        "{path} is not an Ed25519 private key in PKCS#8 PEM ({why}); make one with `ckmfly keygen`"
    )]
    NotASecretKey {
        /// The file.
        path: String,
        /// What the PEM reader said.
        why: String,
    },
    /// The public key file is not an Ed25519 key.
    #[error(
        "{path} is not an Ed25519 public key in PEM ({why}); `ckmfly keygen` writes one beside \
         the secret key"
    )]
    NotAPublicKey {
        /// The file.
        path: String,
        /// What the PEM reader said.
        why: String,
    },
    /// What was to be signed is not a flight package.
    #[error("package file: {0}")]
    NotAPackage(String),
    /// A window length that does not parse or is zero.
    #[error("validity {text:?}: {why} (for example 6h, 90m, 2days)")]
    BadValidFor {
        /// What was given.
        text: String,
        /// Why it was refused.
        why: String,
    },
    /// A window start that is not an RFC 3339 time.
    #[error("--valid-from {text:?}: {why} (for example 2026-12-21T06:00:00Z)")]
    BadValidFrom {
        /// What was given.
        text: String,
        /// What the parser said.
        why: String,
    },
    /// The operating system's random source failed.
    #[error("reading the operating system's random source: {0}")]
    RandomSource(String),
    /// A key or counter could not be encoded (PEM, JSON).
    #[error("encoding a key or counter: {0}")]
    Encoding(String),
    /// A key, counter, lock or record file could not be read or written.
    #[error(transparent)]
    File(#[from] FileError),
    /// A validity window that is empty or ends before it starts.
    #[error("validity window from {from_s} to {until_s} (Unix seconds) ends before it starts")]
    BadWindow {
        /// Start.
        from_s: u64,
        /// End.
        until_s: u64,
    },
}

/// The counter file beside an operator key: the same name with `.counter`.
pub fn counter_path(key: &Path) -> PathBuf {
    key.with_extension("counter")
}

#[derive(serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct CounterFile {
    public_key: String,
    next_sequence: u64,
    /// Set when the key was rotated out: the new key's public half (hex).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    replaced_by: Option<String>,
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

/// Writes a counter for `public_key` whose next number is `next` (keygen; refuses to replace
/// one unless `force`).
pub fn write_counter(
    key: &Path,
    public_key: &[u8; 32],
    next: u64,
) -> Result<PathBuf, SigningError> {
    write_counter_file(key, public_key, next, None)
}

fn write_counter_file(
    key: &Path,
    public_key: &[u8; 32],
    next: u64,
    replaced_by: Option<&[u8; 32]>,
) -> Result<PathBuf, SigningError> {
    let path = counter_path(key);
    let text = serde_json::to_string_pretty(&CounterFile {
        public_key: hex(public_key),
        next_sequence: next.max(1),
        replaced_by: replaced_by.map(|k| hex(k)),
    })
    .map_err(|e| SigningError::Encoding(e.to_string()))?;
    ckmfly_radio::files::write_atomic(&path, text.as_bytes())?;
    Ok(path)
}

/// The next number the counter beside `key` would give, without taking it.
pub fn peek_counter(key: &Path, public_key: &[u8; 32]) -> Result<u64, SigningError> {
    let path = counter_path(key);
    let shown = path.display().to_string();
    let text = match std::fs::read_to_string(&path) {
        Ok(text) => text,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            return Err(SigningError::CounterMissing { path: shown });
        }
        Err(e) => {
            return Err(SigningError::CounterCorrupt {
                path: shown,
                why: e.to_string(),
            });
        }
    };
    let counter: CounterFile =
        serde_json::from_str(&text).map_err(|e| SigningError::CounterCorrupt {
            path: shown.clone(),
            why: e.to_string(),
        })?;
    if counter.public_key != hex(public_key) {
        return Err(SigningError::CounterForAnotherKey {
            path: shown,
            found: counter.public_key,
            expected: hex(public_key),
        });
    }
    if let Some(by) = counter.replaced_by {
        return Err(SigningError::CounterReplaced { path: shown, by });
    }
    if counter.next_sequence == 0 {
        return Err(SigningError::CounterCorrupt {
            path: shown,
            why: "next_sequence is 0; numbers start at 1".into(),
        });
    }
    Ok(counter.next_sequence)
}

/// Takes `count` numbers from the counter beside `key`: the counter is advanced on disk
/// (atomically, under `.NAME.lock`) before the numbers are returned, so a crash after this
/// skips numbers but never reuses one.
pub fn reserve_sequences(
    key: &Path,
    public_key: &[u8; 32],
    count: u64,
) -> Result<Range<u64>, SigningError> {
    let path = counter_path(key);
    let lock = lock_counter(key)?;
    let first = peek_counter(key, public_key)?;
    let next = first
        .checked_add(count)
        .ok_or_else(|| SigningError::CounterExhausted {
            path: path.display().to_string(),
        })?;
    write_counter(key, public_key, next)?;
    drop(lock);
    Ok(first..next)
}

/// Holds the counter's lock file (`.NAME.counter.lock`, never replaced, so every writer locks
/// the same inode) until dropped.
fn lock_counter(key: &Path) -> Result<std::fs::File, FileError> {
    let path = counter_path(key);
    let lock_path = path.with_file_name(format!(
        ".{}.lock",
        path.file_name().unwrap_or_default().to_string_lossy()
    ));
    if let Some(dir) = lock_path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).file(FileAction::CreatingFolder, dir)?;
    }
    let lock = std::fs::OpenOptions::new()
        .create(true)
        .truncate(false)
        .write(true)
        .open(&lock_path)
        .file(FileAction::Opening, &lock_path)?;
    lock.lock().file(FileAction::Locking, &lock_path)?;
    Ok(lock)
}

/// Replaces the key at `old` by a new one at `new` without two keys ever numbering into the
/// same aircraft's counter: the old key signs a key update that trusts the new one (number
/// n, written to `record`), the new key's counter starts at n + 1, and the old counter is
/// marked replaced, so the old key signs nothing more. Retire the old key afterwards with a
/// key update signed by the new one. Returns the new key and the record.
pub fn rotate(
    old: &Path,
    new: &Path,
    record: &Path,
    force: bool,
) -> Result<(SigningKey, KeyUpdate), SigningError> {
    let old_key = read_signing_key(old)?;
    let old_public = old_key.verifying_key().to_bytes();
    let _lock = lock_counter(old)?;
    let sequence = peek_counter(old, &old_public)?;
    let next = sequence
        .checked_add(1)
        .ok_or_else(|| SigningError::CounterExhausted {
            path: counter_path(old).display().to_string(),
        })?;
    if record.exists() && !force {
        return Err(SigningError::RecordExists(record.display().to_string()));
    }
    let new_key = generate()?;
    let new_public = new_key.verifying_key().to_bytes();
    let update = sign_key_update(&old_key, KeyAction::Trust, sequence, &new_public);
    // New key first, then the record, then the old counter closed: a run killed part way
    // leaves the old key usable and nothing numbered twice.
    write_key_pair(&new_key, new, force, next)?;
    ckmfly_radio::files::write_atomic(record, &update.to_bytes())?;
    write_counter_file(old, &old_public, next, Some(&new_public))?;
    Ok((new_key, update))
}

/// A validity window `valid_for` long from `from` (now if `None`), in whole seconds.
pub fn window(from: Option<SystemTime>, valid_for: Duration) -> Result<Validity, SigningError> {
    let from_s = from
        .unwrap_or_else(SystemTime::now)
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let until_s = from_s.saturating_add(valid_for.as_secs());
    Validity::new(from_s, until_s).ok_or(SigningError::BadWindow { from_s, until_s })
}

/// Parses a window length such as `6h`, `90m` or `1day 2h` (humantime's format).
pub fn parse_valid_for(text: &str) -> Result<Duration, SigningError> {
    let refuse = |why: String| SigningError::BadValidFor {
        text: text.to_string(),
        why,
    };
    let d = humantime::parse_duration(text).map_err(|e| refuse(e.to_string()))?;
    if d.as_secs() == 0 {
        return Err(refuse("must be at least one second".into()));
    }
    Ok(d)
}

/// Parses a window start as an RFC 3339 UTC time (`2026-12-21T06:00:00Z`).
pub fn parse_valid_from(text: &str) -> Result<SystemTime, SigningError> {
    humantime::parse_rfc3339_weak(text).map_err(|e| SigningError::BadValidFrom {
        text: text.to_string(),
        why: e.to_string(),
    })
}

/// A Unix time as RFC 3339 UTC, to the second.
pub fn utc(unix_s: u64) -> String {
    humantime::format_rfc3339_seconds(UNIX_EPOCH + Duration::from_secs(unix_s)).to_string()
}

/// The default window length: one working day's flights.
pub const DEFAULT_VALID_FOR: Duration = Duration::from_secs(6 * 3600);

/// An operator key ready to sign: its counter checked, every package stamped with the next
/// number and the same window.
pub struct Signer {
    key: SigningKey,
    key_path: PathBuf,
    validity: Validity,
}

impl Signer {
    /// Reads the key at `key_path` (refused if others can read it) and checks its counter.
    pub fn open(key_path: &Path, validity: Validity) -> Result<Signer, SigningError> {
        let key = read_signing_key(key_path)?;
        peek_counter(key_path, &key.verifying_key().to_bytes())?;
        Ok(Signer {
            key,
            key_path: key_path.to_path_buf(),
            validity,
        })
    }

    /// The public half.
    pub fn public_key(&self) -> [u8; 32] {
        self.key.verifying_key().to_bytes()
    }

    /// The window every package gets.
    pub fn validity(&self) -> Validity {
        self.validity
    }

    /// Signs `bytes` (a package, signed or not) with the next sequence number.
    pub fn sign(&self, bytes: &[u8]) -> Result<(Vec<u8>, Stamp), SigningError> {
        // A file that is not a package is refused before a number is taken for it.
        unsigned_part(bytes)?;
        let sequence = reserve_sequences(&self.key_path, &self.public_key(), 1)?.start;
        let stamp = Stamp {
            sequence,
            validity: self.validity,
        };
        Ok((sign_package(bytes, &self.key, &stamp)?, stamp))
    }

    /// A key-update record: trust or retire `subject`, signed with the next sequence number.
    pub fn key_update(
        &self,
        action: KeyAction,
        subject: &[u8; 32],
    ) -> Result<KeyUpdate, SigningError> {
        let sequence = reserve_sequences(&self.key_path, &self.public_key(), 1)?.start;
        Ok(sign_key_update(&self.key, action, sequence, subject))
    }
}

/// A key-update record signed by `key`.
pub fn sign_key_update(
    key: &SigningKey,
    action: KeyAction,
    sequence: u64,
    subject: &[u8; 32],
) -> KeyUpdate {
    let signer = key.verifying_key().to_bytes();
    let signed = KeyUpdate::signed_part(action, sequence, subject, &signer);
    KeyUpdate {
        action,
        sequence,
        subject: *subject,
        signer,
        signature: key.sign(&signed).to_bytes(),
    }
}

/// Refuses a secret key file that users other than its owner can read or write.
fn check_owner_only(path: &Path) -> Result<(), SigningError> {
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(path)
            .file(FileAction::Reading, path)?
            .permissions()
            .mode();
        if mode & 0o077 != 0 {
            return Err(SigningError::KeyReadableByOthers {
                path: path.display().to_string(),
                mode: mode & 0o777,
            });
        }
    }
    Ok(())
}

/// Reads an operator's secret key (PKCS#8 PEM); refused if others can read it.
pub fn read_signing_key(path: &Path) -> Result<SigningKey, SigningError> {
    check_owner_only(path)?;
    let text = ckmfly_types::file::read_to_string(path)?;
    SigningKey::from_pkcs8_pem(&text).map_err(|e| SigningError::NotASecretKey {
        path: path.display().to_string(),
        why: e.to_string(),
    })
}

/// Reads a public key (SubjectPublicKeyInfo PEM, as `ckmfly keygen` writes beside the key).
pub fn read_public_key(path: &Path) -> Result<[u8; 32], SigningError> {
    let text = ckmfly_types::file::read_to_string(path)?;
    let key =
        VerifyingKey::from_public_key_pem(&text).map_err(|e| SigningError::NotAPublicKey {
            path: path.display().to_string(),
            why: e.to_string(),
        })?;
    Ok(key.to_bytes())
}

/// The package part of a package file: the whole file, or the file without its trailer.
/// Refuses anything else, so a truncated or padded file is not signed by mistake.
pub fn unsigned_part(bytes: &[u8]) -> Result<&[u8], SigningError> {
    use ckmfly_firmware::PackageError;
    // The aircraft's own split (header length, trailer form), without the signature check.
    match ckmfly_firmware::signature::split_signed(bytes) {
        Ok((package, _)) => Ok(package),
        // A package signed before trailers carried a number and a window: re-signing it is
        // how it flies again, so its old 108-byte trailer is dropped like any other.
        Err(PackageError::SignatureVersion1) => {
            let header = ckmfly_shared::header::Header::decode(bytes)
                .map_err(|e| SigningError::NotAPackage(e.to_string()))?;
            let package_len = ckmfly_shared::header::HEADER_LEN + header.payload_len as usize;
            match bytes.split_at_checked(package_len) {
                Some((package, old)) if old.len() == ckmfly_shared::signature::TRAILER_V1_LEN => {
                    Ok(package)
                }
                _ => Err(SigningError::NotAPackage(
                    "a version 1 trailer of the wrong length".into(),
                )),
            }
        }
        Err(e) => Err(SigningError::NotAPackage(e.to_string())),
    }
}

/// Signs a package with `stamp` (use [`Signer::sign`], which takes the number from the
/// counter): returns the package followed by its trailer. An already signed package is
/// re-signed (its old trailer dropped).
pub fn sign_package(
    bytes: &[u8],
    key: &SigningKey,
    stamp: &Stamp,
) -> Result<Vec<u8>, SigningError> {
    let package = unsigned_part(bytes)?;
    let public_key = key.verifying_key().to_bytes();
    let mut signed = Vec::with_capacity(package.len() + TRAILER_LEN);
    signed.extend_from_slice(package);
    signed.extend_from_slice(&Trailer::signed_prefix(&public_key, stamp));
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
        let public = write_key_pair(&key, &path, false, 1).unwrap();
        assert_eq!(public, dir.join("operator.pub"));
        assert_eq!(read_signing_key(&path).unwrap().to_bytes(), key.to_bytes());
        assert_eq!(
            read_public_key(&public).unwrap(),
            key.verifying_key().to_bytes()
        );
        let refused = write_key_pair(&generate().unwrap(), &path, false, 1).unwrap_err();
        assert!(refused.to_string().contains("--force"), "{refused}");
        assert_eq!(read_signing_key(&path).unwrap().to_bytes(), key.to_bytes());
        // A public key is not a secret key, and the error says what the file should be.
        let misplaced = dir.join("misplaced.key");
        write_secret(&misplaced, &std::fs::read(&public).unwrap()).unwrap();
        let wrong = read_signing_key(&misplaced).unwrap_err().to_string();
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
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            // Written with the umask's mode (0644 here): refused until it is owner-only.
            std::fs::set_permissions(&secret, std::fs::Permissions::from_mode(0o644)).unwrap();
            let refused = read_signing_key(&secret).unwrap_err();
            assert!(
                matches!(
                    refused,
                    SigningError::KeyReadableByOthers { mode: 0o644, .. }
                ),
                "{refused}"
            );
            assert!(refused.to_string().contains("chmod 600"), "{refused}");
            std::fs::set_permissions(&secret, std::fs::Permissions::from_mode(0o600)).unwrap();
        }
        let key = read_signing_key(&secret).unwrap();
        assert_eq!(key.to_bytes()[..3], [0xdb, 0x9e, 0x82]);
        assert_eq!(
            read_public_key(&public).unwrap(),
            key.verifying_key().to_bytes()
        );
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn the_counter_never_gives_a_number_twice_and_refuses_what_it_cannot_trust() {
        let dir = std::env::temp_dir().join(format!("ckmfly-counter-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let path = dir.join("operator.key");
        let key = generate().unwrap();
        let public = key.verifying_key().to_bytes();
        write_key_pair(&key, &path, false, 40).unwrap();
        assert_eq!(peek_counter(&path, &public).unwrap(), 40);
        let signer = Signer::open(&path, window(None, DEFAULT_VALID_FOR).unwrap()).unwrap();
        let package = include_bytes!("../../../hil-sim/assets/demo.ckmf");
        let (first, stamp) = signer.sign(package).unwrap();
        let (second, next) = signer.sign(&first).unwrap();
        assert_eq!((stamp.sequence, next.sequence), (40, 41));
        assert_eq!(first.len(), second.len());
        assert_eq!(peek_counter(&path, &public).unwrap(), 42);
        // Two threads taking numbers at once get disjoint ones.
        let taken: Vec<u64> = std::thread::scope(|s| {
            let workers: Vec<_> = (0..4)
                .map(|_| s.spawn(|| reserve_sequences(&path, &public, 5).unwrap()))
                .collect();
            workers
                .into_iter()
                .flat_map(|w| w.join().unwrap())
                .collect()
        });
        let mut sorted = taken.clone();
        sorted.sort_unstable();
        sorted.dedup();
        assert_eq!(sorted, (42..62).collect::<Vec<_>>());

        let counter = counter_path(&path);
        std::fs::write(&counter, "{\"next_sequence\": ").unwrap();
        assert!(matches!(
            Signer::open(&path, signer.validity()),
            Err(SigningError::CounterCorrupt { .. })
        ));
        write_counter(&path, &[3; 32], 70).unwrap();
        assert!(matches!(
            Signer::open(&path, signer.validity()),
            Err(SigningError::CounterForAnotherKey { .. })
        ));
        std::fs::remove_file(&counter).unwrap();
        let missing = Signer::open(&path, signer.validity()).err().unwrap();
        assert!(
            missing.to_string().contains("never start one again from 1"),
            "{missing}"
        );
        assert!(matches!(missing, SigningError::CounterMissing { .. }));
        // Refused before any number is taken or anything written.
        assert!(!counter.exists());
        assert!(matches!(
            window(Some(UNIX_EPOCH), Duration::ZERO),
            Err(SigningError::BadWindow { .. })
        ));
        for refused in ["0s", "six hours"] {
            assert!(matches!(
                parse_valid_for(refused),
                Err(SigningError::BadValidFor { text, .. }) if text == refused
            ));
        }
        // Rotation: the old key's next number goes to the trust record, the new key goes on
        // from there, and the old key signs nothing more.
        write_counter(&path, &public, 90).unwrap();
        let new_path = dir.join("operator2.key");
        let record = dir.join("trust.bin");
        let (new_key, update) = rotate(&path, &new_path, &record, false).unwrap();
        assert_eq!(update.sequence, 90);
        assert_eq!(update.subject, new_key.verifying_key().to_bytes());
        assert_eq!(std::fs::read(&record).unwrap(), update.to_bytes());
        assert_eq!(
            peek_counter(&new_path, &new_key.verifying_key().to_bytes()).unwrap(),
            91
        );
        let closed = Signer::open(&path, signer.validity()).err().unwrap();
        assert!(matches!(closed, SigningError::CounterReplaced { .. }));
        assert!(matches!(
            rotate(
                &path,
                &dir.join("operator3.key"),
                &dir.join("t3.bin"),
                false
            ),
            Err(SigningError::CounterReplaced { .. })
        ));
        assert!(!dir.join("operator3.key").exists() && !dir.join("t3.bin").exists());
        assert_eq!(parse_valid_for("6h").unwrap(), DEFAULT_VALID_FOR);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
