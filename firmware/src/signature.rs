//! The aircraft flies only what its operator signed: Ed25519 (RFC 8032, `verify_strict`) over
//! the package and its trailer (`ckmfly_shared::signature` gives the layout), checked against
//! keys compiled into the image, before anything past the fixed header is parsed.
//!
//! Order: header (CRC-checked, for the package length) → trailer → trusted key → signature →
//! [`crate::parse_slot`] (payload CRC, postcard, bounds). A present signature is always checked;
//! [`Trust::accept_unsigned`] (development images only) lets a package *without* one through.

use ckmfly_shared::header::{HEADER_LEN, Header};
use ckmfly_shared::signature::{
    PUBLIC_KEY_LEN, SIGNATURE_LEN, SIGNED_TRAILER_LEN, Stamp, TRAILER_LEN, Trailer, TrailerError,
};

use crate::error::PackageError;
use crate::package::{FlightPackage, parse_slot};

/// An Ed25519 public key, as the trailer carries it.
pub type PublicKey = [u8; PUBLIC_KEY_LEN];

/// What an image accepts.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Trust<'k> {
    /// Keys whose signatures the image flies.
    pub keys: &'k [PublicKey],
    /// Keys once trusted and since retired (a key update): their packages are refused by that
    /// name, not as a stranger's.
    pub retired: &'k [PublicKey],
    /// Fly a package that carries no signature at all (development images, behind the
    /// `accept-unsigned` feature of the flight image; never in a release image).
    pub accept_unsigned: bool,
}

impl<'k> Trust<'k> {
    /// Signed packages only, by one of `keys`.
    pub const fn signed_by(keys: &'k [PublicKey]) -> Self {
        Trust {
            keys,
            retired: &[],
            accept_unsigned: false,
        }
    }
}

/// What the signature check found.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Verified {
    /// Header and payload bytes.
    pub package_len: usize,
    /// The trusted key that signed it; `None` for an unsigned package a development image let in.
    pub signer: Option<PublicKey>,
    /// The sequence number and window the signature vouches for (`None` when unsigned). The
    /// signature alone does not check them: [`crate::boot::admit`] does.
    pub stamp: Option<Stamp>,
}

impl Verified {
    /// Package plus trailer: the bytes the slot must hold.
    pub fn slot_len(&self) -> usize {
        self.package_len
            + if self.signer.is_some() {
                TRAILER_LEN
            } else {
                0
            }
    }
}

/// Checks the signature of the package at the start of `slot` (bytes after the trailer are
/// ignored: erased flash). Parses nothing but the fixed header before the signature holds.
pub fn verify_slot(slot: &[u8], trust: Trust<'_>) -> Result<Verified, PackageError> {
    let header = Header::decode(slot)?;
    let package_len = HEADER_LEN + header.payload_len as usize;
    let after = slot.get(package_len..).ok_or(PackageError::Truncated {
        needed: package_len,
        got: slot.len(),
    })?;
    let trailer = match Trailer::decode(after) {
        Ok(trailer) => trailer,
        Err(TrailerError::Missing) if trust.accept_unsigned => {
            return Ok(Verified {
                package_len,
                signer: None,
                stamp: None,
            });
        }
        Err(e) => return Err(refusal(e, PackageError::Unsigned)),
    };
    if trust.retired.contains(&trailer.public_key) {
        return Err(PackageError::RetiredSigner);
    }
    if !trust.keys.contains(&trailer.public_key) {
        return Err(PackageError::UnknownSigner);
    }
    let message = slot
        .get(..package_len + SIGNED_TRAILER_LEN)
        .ok_or(PackageError::SignatureTruncated)?;
    if !verify_ed25519(message, &trailer.public_key, &trailer.signature) {
        return Err(PackageError::BadSignature);
    }
    Ok(Verified {
        package_len,
        signer: Some(trailer.public_key),
        stamp: Some(trailer.stamp),
    })
}

/// The refusal for a trailer that does not decode; `missing` when there is none at all (what
/// that means depends on whether a trailer was required).
fn refusal(error: TrailerError, missing: PackageError) -> PackageError {
    match error {
        TrailerError::Missing => missing,
        TrailerError::Truncated => PackageError::SignatureTruncated,
        TrailerError::Unsupported => PackageError::SignatureUnsupported,
        TrailerError::Version1 => PackageError::SignatureVersion1,
        TrailerError::BadWindow => PackageError::BadWindow,
    }
}

/// The one call into the Ed25519 library, kept out of line so the flight image's panic-site
/// check can confine the library's unprovable bounds check to it (`ckmfly-hil panic-sites`).
#[inline(never)]
pub(crate) fn verify_ed25519(
    message: &[u8],
    public_key: &[u8; PUBLIC_KEY_LEN],
    signature: &[u8; SIGNATURE_LEN],
) -> bool {
    let Ok(key) = ed25519_dalek::VerifyingKey::from_bytes(public_key) else {
        return false;
    };
    // Strict: refuses small-order keys and non-canonical signatures (no malleability).
    key.verify_strict(message, &ed25519_dalek::Signature::from_bytes(signature))
        .is_ok()
}

/// Verifies, then parses, the package at the start of a flash slot.
pub fn parse_signed_slot<'a>(
    slot: &'a [u8],
    trust: Trust<'_>,
) -> Result<FlightPackage<'a>, PackageError> {
    let verified = verify_slot(slot, trust)?;
    parse_slot(slot.get(..verified.package_len).unwrap_or(&[]))
}

/// Verifies, then parses, a package file: exactly the package and, if signed, its trailer.
pub fn parse_signed<'a>(
    bytes: &'a [u8],
    trust: Trust<'_>,
) -> Result<FlightPackage<'a>, PackageError> {
    let verified = verify_slot(bytes, trust)?;
    if bytes.len() != verified.slot_len() {
        return Err(match verified.signer {
            Some(_) => PackageError::TrailingAfterSignature,
            None => PackageError::TrailingBytes,
        });
    }
    parse_slot(bytes.get(..verified.package_len).unwrap_or(&[]))
}

/// The package bytes of a package file that may carry a trailer, and the trailer, **without
/// checking the signature**: for host tools that read, re-export or re-sign a package but never
/// fly it. The file must be exactly the package, or the package and a well-formed trailer.
pub fn split_signed(bytes: &[u8]) -> Result<(&[u8], Option<Trailer>), PackageError> {
    let header = Header::decode(bytes)?;
    let package_len = HEADER_LEN + header.payload_len as usize;
    let (package, after) = bytes
        .split_at_checked(package_len)
        .ok_or(PackageError::Truncated {
            needed: package_len,
            got: bytes.len(),
        })?;
    if after.is_empty() {
        return Ok((package, None));
    }
    let trailer = Trailer::decode(after).map_err(|e| refusal(e, PackageError::TrailingBytes))?;
    if after.len() != TRAILER_LEN {
        return Err(PackageError::TrailingAfterSignature);
    }
    Ok((package, Some(trailer)))
}

/// Parses a package file that may carry a trailer, **without checking the signature**: for host
/// tools that simulate, inspect or re-export a package (the HIL, `export`), never for flight.
pub fn parse_unverified(bytes: &[u8]) -> Result<FlightPackage<'_>, PackageError> {
    let (package, _) = split_signed(bytes)?;
    crate::package::parse(package)
}
