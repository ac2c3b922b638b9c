//! The signature trailer: 108 bytes right after a package's payload in its flash slot, little
//! endian, outside the header and the payload (a package's bytes and CRCs are the same signed
//! or not; an unsigned slot simply has erased flash there).
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 4 | magic `b"CKSG"` |
//! | 4 | 2 | trailer length in bytes (108) |
//! | 6 | 2 | trailer version (1) |
//! | 8 | 2 | algorithm (1: Ed25519, RFC 8032 pure) |
//! | 10 | 2 | reserved (0) |
//! | 12 | 32 | signer's public key |
//! | 44 | 64 | signature |
//!
//! The signed message is the package (header and payload) followed by trailer bytes 0..44, one
//! contiguous run of the slot, so the signature also covers the trailer's version, algorithm and
//! key: none can be swapped without breaking it. No cryptography here: the aircraft verifies
//! (`ckmfly_firmware::signature`), the host signs (`ckmfly_package::signing`).

use crate::le;

/// Trailer magic, first four bytes after the payload.
pub const TRAILER_MAGIC: [u8; 4] = *b"CKSG";
/// Trailer length in bytes (version 1).
pub const TRAILER_LEN: usize = 108;
/// Trailer layout version.
pub const TRAILER_VERSION: u16 = 1;
/// Algorithm code of Ed25519 (RFC 8032, pure, no context).
pub const ALGORITHM_ED25519: u16 = 1;
/// Bytes of the trailer the signature covers (magic through the public key).
pub const SIGNED_TRAILER_LEN: usize = 44;
/// Public key length (Ed25519).
pub const PUBLIC_KEY_LEN: usize = 32;
/// Signature length (Ed25519).
pub const SIGNATURE_LEN: usize = 64;

/// The fields of a well-formed trailer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Trailer {
    /// The signer's public key.
    pub public_key: [u8; PUBLIC_KEY_LEN],
    /// Ed25519 signature of the package and trailer bytes 0..44.
    pub signature: [u8; SIGNATURE_LEN],
}

/// Why the bytes after a package are not a usable trailer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TrailerError {
    /// No trailer magic after the payload: the package is not signed.
    Missing,
    /// The magic is there but fewer than [`TRAILER_LEN`] bytes follow the payload.
    Truncated,
    /// Length, version, algorithm or reserved field is not one this reader knows.
    Unsupported,
}

impl core::fmt::Display for TrailerError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            TrailerError::Missing => "no signature trailer after the payload (unsigned package)",
            TrailerError::Truncated => "the signature trailer is cut short",
            TrailerError::Unsupported => {
                "the signature trailer's length, version or algorithm is not supported"
            }
        })
    }
}

impl core::error::Error for TrailerError {}

impl Trailer {
    /// The first [`SIGNED_TRAILER_LEN`] bytes: the part the signature covers.
    pub fn signed_prefix(public_key: &[u8; PUBLIC_KEY_LEN]) -> [u8; SIGNED_TRAILER_LEN] {
        let mut prefix = [0u8; SIGNED_TRAILER_LEN];
        let (head, key) = prefix.split_at_mut(12);
        let fields = [
            &TRAILER_MAGIC[..],
            &(TRAILER_LEN as u16).to_le_bytes(),
            &TRAILER_VERSION.to_le_bytes(),
            &ALGORITHM_ED25519.to_le_bytes(),
            &0u16.to_le_bytes(),
        ];
        let mut at = 0;
        for field in fields {
            if let Some(dst) = head.get_mut(at..at + field.len()) {
                dst.copy_from_slice(field);
            }
            at += field.len();
        }
        key.copy_from_slice(public_key);
        prefix
    }

    /// The trailer's bytes.
    pub fn to_bytes(&self) -> [u8; TRAILER_LEN] {
        let mut bytes = [0u8; TRAILER_LEN];
        let (prefix, signature) = bytes.split_at_mut(SIGNED_TRAILER_LEN);
        prefix.copy_from_slice(&Self::signed_prefix(&self.public_key));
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
        match (
            le::array_at::<PUBLIC_KEY_LEN>(bytes, 12),
            le::array_at::<SIGNATURE_LEN>(bytes, SIGNED_TRAILER_LEN),
        ) {
            (Some(public_key), Some(signature)) => Ok(Trailer {
                public_key,
                signature,
            }),
            _ => Err(TrailerError::Truncated),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trailer_bytes_are_exact_and_round_trip() {
        let trailer = Trailer {
            public_key: [0xA5; 32],
            signature: [0x3C; 64],
        };
        let bytes = trailer.to_bytes();
        assert_eq!(
            &bytes[..12],
            &[0x43, 0x4B, 0x53, 0x47, 108, 0, 1, 0, 1, 0, 0, 0]
        );
        assert_eq!(&bytes[12..44], &[0xA5; 32]);
        assert_eq!(&bytes[44..], &[0x3C; 64]);
        assert_eq!(Trailer::decode(&bytes), Ok(trailer));
        // Erased flash (0xFF) and zeros are "unsigned", not garbage.
        assert_eq!(Trailer::decode(&[0xFF; 200]), Err(TrailerError::Missing));
        assert_eq!(Trailer::decode(&[]), Err(TrailerError::Missing));
        for len in [1, 3, 4, 107] {
            assert_eq!(Trailer::decode(&bytes[..len]), Err(TrailerError::Truncated));
        }
        for (offset, value) in [(4, 109u8), (6, 2), (8, 2), (10, 1)] {
            let mut changed = bytes;
            changed[offset] = value;
            assert_eq!(Trailer::decode(&changed), Err(TrailerError::Unsupported));
        }
    }
}
