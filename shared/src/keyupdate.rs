//! The key-update record: 148 bytes, little endian, flashed into its own slot to change the set
//! of operator keys an aircraft trusts without rebuilding its image. Signed by a key the
//! aircraft trusts at the time; numbered from the same counter as the signer's packages, so an
//! old record cannot be replayed (re-adding a key retired since).
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 4 | magic `b"CKKU"` |
//! | 4 | 2 | record length in bytes (148) |
//! | 6 | 2 | record version (1) |
//! | 8 | 2 | algorithm (1: Ed25519, RFC 8032 pure) |
//! | 10 | 1 | action (1: trust the subject key, 2: retire it) |
//! | 11 | 1 | reserved (0) |
//! | 12 | 8 | sequence number |
//! | 20 | 32 | subject key |
//! | 52 | 32 | signer's public key |
//! | 84 | 64 | signature of bytes 0..84 |

use crate::le;
use crate::signature::{ALGORITHM_ED25519, PUBLIC_KEY_LEN, SIGNATURE_LEN};

/// Record magic.
pub const KEY_UPDATE_MAGIC: [u8; 4] = *b"CKKU";
/// Record length in bytes.
pub const KEY_UPDATE_LEN: usize = 148;
/// Record layout version.
pub const KEY_UPDATE_VERSION: u16 = 1;
/// Bytes the signature covers.
pub const KEY_UPDATE_SIGNED_LEN: usize = 84;

/// What a key update does to its subject key.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyAction {
    /// Trust it from now on.
    Trust,
    /// Never trust it again: its packages are refused as a retired signer's.
    Retire,
}

impl KeyAction {
    const fn code(self) -> u8 {
        match self {
            KeyAction::Trust => 1,
            KeyAction::Retire => 2,
        }
    }
}

/// A well-formed key-update record (its signature not yet checked).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct KeyUpdate {
    /// What to do.
    pub action: KeyAction,
    /// Sequence number, from the signer's counter.
    pub sequence: u64,
    /// The key trusted or retired.
    pub subject: [u8; PUBLIC_KEY_LEN],
    /// The key that signed the record.
    pub signer: [u8; PUBLIC_KEY_LEN],
    /// Ed25519 signature of bytes 0..84.
    pub signature: [u8; SIGNATURE_LEN],
}

/// Why bytes are not a key-update record.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum KeyUpdateFormatError {
    /// No record magic: the slot holds no key update.
    Missing,
    /// Fewer than [`KEY_UPDATE_LEN`] bytes.
    Truncated,
    /// Length, version, algorithm, action or reserved field unknown.
    Unsupported,
}

impl core::fmt::Display for KeyUpdateFormatError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            KeyUpdateFormatError::Missing => "no key-update record",
            KeyUpdateFormatError::Truncated => "the key-update record is cut short",
            KeyUpdateFormatError::Unsupported => {
                "the key-update record's length, version, algorithm or action is not supported"
            }
        })
    }
}

impl core::error::Error for KeyUpdateFormatError {}

impl KeyUpdate {
    /// Bytes 0..84: what the signer signs.
    pub fn signed_part(
        action: KeyAction,
        sequence: u64,
        subject: &[u8; PUBLIC_KEY_LEN],
        signer: &[u8; PUBLIC_KEY_LEN],
    ) -> [u8; KEY_UPDATE_SIGNED_LEN] {
        let mut out = [0u8; KEY_UPDATE_SIGNED_LEN];
        let fields: [&[u8]; 9] = [
            &KEY_UPDATE_MAGIC,
            &(KEY_UPDATE_LEN as u16).to_le_bytes(),
            &KEY_UPDATE_VERSION.to_le_bytes(),
            &ALGORITHM_ED25519.to_le_bytes(),
            &[action.code()],
            &[0],
            &sequence.to_le_bytes(),
            subject,
            signer,
        ];
        let mut at = 0;
        for field in fields {
            if let Some(dst) = out.get_mut(at..at + field.len()) {
                dst.copy_from_slice(field);
            }
            at += field.len();
        }
        out
    }

    /// The record's bytes.
    pub fn to_bytes(&self) -> [u8; KEY_UPDATE_LEN] {
        let mut bytes = [0u8; KEY_UPDATE_LEN];
        let (head, signature) = bytes.split_at_mut(KEY_UPDATE_SIGNED_LEN);
        head.copy_from_slice(&Self::signed_part(
            self.action,
            self.sequence,
            &self.subject,
            &self.signer,
        ));
        signature.copy_from_slice(&self.signature);
        bytes
    }

    /// Reads a record at the start of `bytes` (erased flash after it is ignored).
    pub fn decode(bytes: &[u8]) -> Result<KeyUpdate, KeyUpdateFormatError> {
        if bytes.get(..4) != Some(&KEY_UPDATE_MAGIC[..]) {
            return Err(KeyUpdateFormatError::Missing);
        }
        let Some(bytes) = bytes.get(..KEY_UPDATE_LEN) else {
            return Err(KeyUpdateFormatError::Truncated);
        };
        let action = match bytes.get(10) {
            Some(1) => KeyAction::Trust,
            Some(2) => KeyAction::Retire,
            _ => return Err(KeyUpdateFormatError::Unsupported),
        };
        if le::u16_at(bytes, 4) != Some(KEY_UPDATE_LEN as u16)
            || le::u16_at(bytes, 6) != Some(KEY_UPDATE_VERSION)
            || le::u16_at(bytes, 8) != Some(ALGORITHM_ED25519)
            || bytes.get(11) != Some(&0)
        {
            return Err(KeyUpdateFormatError::Unsupported);
        }
        match (
            le::u64_at(bytes, 12),
            le::array_at::<PUBLIC_KEY_LEN>(bytes, 20),
            le::array_at::<PUBLIC_KEY_LEN>(bytes, 52),
            le::array_at::<SIGNATURE_LEN>(bytes, KEY_UPDATE_SIGNED_LEN),
        ) {
            (Some(sequence), Some(subject), Some(signer), Some(signature)) => Ok(KeyUpdate {
                action,
                sequence,
                subject,
                signer,
                signature,
            }),
            _ => Err(KeyUpdateFormatError::Truncated),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn records_are_exact_and_round_trip() {
        let update = KeyUpdate {
            action: KeyAction::Retire,
            sequence: 42,
            subject: [0x11; 32],
            signer: [0x22; 32],
            signature: [0x33; 64],
        };
        let bytes = update.to_bytes();
        assert_eq!(
            &bytes[..20],
            &[
                0x43, 0x4B, 0x4B, 0x55, 148, 0, 1, 0, 1, 0, 2, 0, 42, 0, 0, 0, 0, 0, 0, 0
            ]
        );
        assert_eq!(KeyUpdate::decode(&bytes), Ok(update));
        assert_eq!(
            KeyUpdate::decode(&[0xFF; 300]),
            Err(KeyUpdateFormatError::Missing)
        );
        assert_eq!(
            KeyUpdate::decode(&bytes[..147]),
            Err(KeyUpdateFormatError::Truncated)
        );
        for (offset, value) in [(4, 1u8), (6, 2), (8, 2), (10, 3), (11, 1)] {
            let mut changed = bytes;
            changed[offset] = value;
            assert_eq!(
                KeyUpdate::decode(&changed),
                Err(KeyUpdateFormatError::Unsupported)
            );
        }
    }
}
