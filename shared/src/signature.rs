//! The signature trailer: 132 bytes right after a package's payload in its flash slot, little
//! endian, outside the header and the payload (a package's bytes and CRCs are the same signed
//! or not; an unsigned slot simply has erased flash there).
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 4 | magic `b"CKSG"` |
//! | 4 | 2 | trailer length in bytes (132) |
//! | 6 | 2 | trailer version (2) |
//! | 8 | 2 | algorithm (1: Ed25519, RFC 8032 pure) |
//! | 10 | 2 | reserved (0) |
//! | 12 | 32 | signer's public key |
//! | 44 | 8 | mission sequence number (one counter per operator, never reused) |
//! | 52 | 8 | valid from, Unix seconds (UTC, as GNSS time gives it) |
//! | 60 | 8 | valid until, Unix seconds, after "valid from" |
//! | 68 | 64 | signature |
//!
//! The signed message is the package (header and payload) followed by trailer bytes 0..68, one
//! contiguous run of the slot, so the signature also covers the trailer's version, algorithm,
//! key, sequence number and window: none can be changed without breaking it. Version 1 (108
//! bytes, no sequence or window) is refused by name. No cryptography here: the aircraft
//! verifies (`ckmfly_firmware::signature`), the host signs (`ckmfly_package::signing`).

use crate::le;

/// Trailer magic, first four bytes after the payload.
pub const TRAILER_MAGIC: [u8; 4] = *b"CKSG";
/// Trailer length in bytes (version 2).
pub const TRAILER_LEN: usize = 132;
/// Trailer layout version.
pub const TRAILER_VERSION: u16 = 2;
/// Length of a version 1 trailer (no sequence number or window), refused by name.
pub const TRAILER_V1_LEN: usize = 108;
/// Algorithm code of Ed25519 (RFC 8032, pure, no context).
pub const ALGORITHM_ED25519: u16 = 1;
/// Bytes of the trailer the signature covers (magic through the validity window).
pub const SIGNED_TRAILER_LEN: usize = 68;
/// Public key length (Ed25519).
pub const PUBLIC_KEY_LEN: usize = 32;
/// Signature length (Ed25519).
pub const SIGNATURE_LEN: usize = 64;

/// When a package may fly: Unix seconds, `not_before_s` ≤ t < `not_after_s`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Validity {
    /// First second it may fly.
    pub not_before_s: u64,
    /// First second it may no longer fly (strictly after `not_before_s`).
    pub not_after_s: u64,
}

/// Where a time falls against a [`Validity`] window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WindowCheck {
    /// Inside the window.
    Valid,
    /// Before it starts.
    NotYetValid,
    /// At or after its end.
    Expired,
}

impl Validity {
    /// A window, or `None` if it ends before (or when) it starts.
    pub const fn new(not_before_s: u64, not_after_s: u64) -> Option<Validity> {
        if not_after_s > not_before_s {
            Some(Validity {
                not_before_s,
                not_after_s,
            })
        } else {
            None
        }
    }

    /// Where `now_s` (Unix seconds) falls.
    pub const fn check(&self, now_s: u64) -> WindowCheck {
        if now_s < self.not_before_s {
            WindowCheck::NotYetValid
        } else if now_s >= self.not_after_s {
            WindowCheck::Expired
        } else {
            WindowCheck::Valid
        }
    }
}

/// What the signature vouches for beside the package: its number and its window.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Stamp {
    /// Mission sequence number; the aircraft refuses one below the highest it accepted.
    pub sequence: u64,
    /// When it may fly.
    pub validity: Validity,
}

/// The fields of a well-formed trailer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Trailer {
    /// The signer's public key.
    pub public_key: [u8; PUBLIC_KEY_LEN],
    /// Sequence number and validity window.
    pub stamp: Stamp,
    /// Ed25519 signature of the package and trailer bytes 0..68.
    pub signature: [u8; SIGNATURE_LEN],
}

/// Why the bytes after a package are not a usable trailer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrailerError {
    /// No trailer magic after the payload: the package is not signed.
    Missing,
    /// The magic is there but fewer than [`TRAILER_LEN`] bytes follow the payload.
    Truncated,
    /// A version 1 trailer: signed before packages carried a sequence number and a window.
    Version1,
    /// Length, version, algorithm or reserved field is not one this reader knows.
    Unsupported,
    /// The validity window ends before it starts.
    BadWindow,
}

impl core::fmt::Display for TrailerError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            TrailerError::Missing => "no signature trailer after the payload (unsigned package)",
            TrailerError::Truncated => "the signature trailer is cut short",
            TrailerError::Version1 => {
                "the signature trailer is version 1, with no sequence number or validity \
                 window; sign the package again with this ckmfly"
            }
            TrailerError::Unsupported => {
                "the signature trailer's length, version or algorithm is not supported"
            }
            TrailerError::BadWindow => {
                "the signature trailer's validity window ends before it starts"
            }
        })
    }
}

impl core::error::Error for TrailerError {}

impl Trailer {
    /// The first [`SIGNED_TRAILER_LEN`] bytes: the part the signature covers.
    pub fn signed_prefix(
        public_key: &[u8; PUBLIC_KEY_LEN],
        stamp: &Stamp,
    ) -> [u8; SIGNED_TRAILER_LEN] {
        let mut prefix = [0u8; SIGNED_TRAILER_LEN];
        let fields: [&[u8]; 9] = [
            &TRAILER_MAGIC,
            &(TRAILER_LEN as u16).to_le_bytes(),
            &TRAILER_VERSION.to_le_bytes(),
            &ALGORITHM_ED25519.to_le_bytes(),
            &0u16.to_le_bytes(),
            public_key,
            &stamp.sequence.to_le_bytes(),
            &stamp.validity.not_before_s.to_le_bytes(),
            &stamp.validity.not_after_s.to_le_bytes(),
        ];
        let mut at = 0;
        for field in fields {
            if let Some(dst) = prefix.get_mut(at..at + field.len()) {
                dst.copy_from_slice(field);
            }
            at += field.len();
        }
        prefix
    }

    /// The trailer's bytes.
    pub fn to_bytes(&self) -> [u8; TRAILER_LEN] {
        let mut bytes = [0u8; TRAILER_LEN];
        let (prefix, signature) = bytes.split_at_mut(SIGNED_TRAILER_LEN);
        prefix.copy_from_slice(&Self::signed_prefix(&self.public_key, &self.stamp));
        signature.copy_from_slice(&self.signature);
        bytes
    }

    /// Reads the trailer at the start of `bytes` (what follows the payload in the slot).
    pub fn decode(bytes: &[u8]) -> Result<Trailer, TrailerError> {
        if bytes.get(..4) != Some(&TRAILER_MAGIC[..]) {
            // A file cut inside the magic is a cut trailer, not an unsigned package.
            let cut_magic = !bytes.is_empty() && TRAILER_MAGIC.starts_with(bytes);
            return Err(if cut_magic {
                TrailerError::Truncated
            } else {
                TrailerError::Missing
            });
        }
        // Version 1 is named before the length check: its trailer is shorter.
        if le::u16_at(bytes, 6) == Some(1) && le::u16_at(bytes, 4) == Some(TRAILER_V1_LEN as u16) {
            return Err(TrailerError::Version1);
        }
        let Some(bytes) = bytes.get(..TRAILER_LEN) else {
            return Err(TrailerError::Truncated);
        };
        let field = |offset| le::u16_at(bytes, offset);
        if field(4) != Some(TRAILER_LEN as u16)
            || field(6) != Some(TRAILER_VERSION)
            || field(8) != Some(ALGORITHM_ED25519)
            || field(10) != Some(0)
        {
            return Err(TrailerError::Unsupported);
        }
        let (Some(public_key), Some(sequence), Some(from), Some(until), Some(signature)) = (
            le::array_at::<PUBLIC_KEY_LEN>(bytes, 12),
            le::u64_at(bytes, 44),
            le::u64_at(bytes, 52),
            le::u64_at(bytes, 60),
            le::array_at::<SIGNATURE_LEN>(bytes, SIGNED_TRAILER_LEN),
        ) else {
            return Err(TrailerError::Truncated);
        };
        let validity = Validity::new(from, until).ok_or(TrailerError::BadWindow)?;
        Ok(Trailer {
            public_key,
            stamp: Stamp { sequence, validity },
            signature,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stamp() -> Stamp {
        Stamp {
            sequence: 0x0102_0304_0506_0708,
            validity: Validity::new(1_800_000_000, 1_800_021_600).unwrap(),
        }
    }

    #[test]
    fn trailer_bytes_are_exact_and_round_trip() {
        let trailer = Trailer {
            public_key: [0xA5; 32],
            stamp: stamp(),
            signature: [0x3C; 64],
        };
        let bytes = trailer.to_bytes();
        assert_eq!(
            &bytes[..12],
            &[0x43, 0x4B, 0x53, 0x47, 132, 0, 2, 0, 1, 0, 0, 0]
        );
        assert_eq!(&bytes[12..44], &[0xA5; 32]);
        assert_eq!(&bytes[44..52], &[8, 7, 6, 5, 4, 3, 2, 1]);
        assert_eq!(&bytes[52..60], &1_800_000_000u64.to_le_bytes());
        assert_eq!(&bytes[60..68], &1_800_021_600u64.to_le_bytes());
        assert_eq!(&bytes[68..], &[0x3C; 64]);
        assert_eq!(Trailer::decode(&bytes), Ok(trailer));
        // Erased flash (0xFF) and zeros are "unsigned", not garbage.
        assert_eq!(Trailer::decode(&[0xFF; 200]), Err(TrailerError::Missing));
        assert_eq!(Trailer::decode(&[]), Err(TrailerError::Missing));
        for len in [1, 3, 4, 67, 131] {
            assert_eq!(Trailer::decode(&bytes[..len]), Err(TrailerError::Truncated));
        }
        for (offset, value) in [(4, 133u8), (6, 3), (8, 2), (10, 1)] {
            let mut changed = bytes;
            changed[offset] = value;
            assert_eq!(Trailer::decode(&changed), Err(TrailerError::Unsupported));
        }
    }

    #[test]
    fn an_old_trailer_and_a_backwards_window_are_refused_by_name() {
        let mut v1 = [0u8; 108];
        v1[..12].copy_from_slice(&[0x43, 0x4B, 0x53, 0x47, 108, 0, 1, 0, 1, 0, 0, 0]);
        assert_eq!(Trailer::decode(&v1), Err(TrailerError::Version1));
        let mut bytes = Trailer {
            public_key: [1; 32],
            stamp: stamp(),
            signature: [2; 64],
        }
        .to_bytes();
        for until in [1_800_000_000u64, 1_700_000_000] {
            bytes[60..68].copy_from_slice(&until.to_le_bytes());
            assert_eq!(Trailer::decode(&bytes), Err(TrailerError::BadWindow));
        }
        assert_eq!(Validity::new(5, 5), None);
    }

    #[test]
    fn the_window_is_half_open() {
        let window = Validity::new(100, 200).unwrap();
        assert_eq!(window.check(99), WindowCheck::NotYetValid);
        assert_eq!(window.check(100), WindowCheck::Valid);
        assert_eq!(window.check(199), WindowCheck::Valid);
        assert_eq!(window.check(200), WindowCheck::Expired);
    }
}
