//! Package writer into a caller buffer: header + postcard payload, no allocation.

use crate::header::{HEADER_LEN, Header, MAX_PAYLOAD_LEN};
use crate::schema::Payload;

/// Why a package could not be written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum EncodeError {
    /// The buffer (flash slot) cannot hold header and payload.
    SlotTooSmall,
    /// The payload exceeds [`MAX_PAYLOAD_LEN`].
    PayloadTooLarge,
    /// postcard refused a value.
    Serialize,
}

impl core::fmt::Display for EncodeError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            EncodeError::SlotTooSmall => "the slot cannot hold the header and the payload",
            EncodeError::PayloadTooLarge => "the payload exceeds the largest a package may carry",
            EncodeError::Serialize => "postcard refused a value",
        })
    }
}

impl core::error::Error for EncodeError {}

/// Writes `payload` into `slot` and returns the package length in bytes.
/// On error the slot content is unspecified (write to a scratch slot, then commit).
pub fn encode(payload: &Payload<'_>, slot: &mut [u8]) -> Result<usize, EncodeError> {
    let (head, body) = slot
        .split_at_mut_checked(HEADER_LEN)
        .ok_or(EncodeError::SlotTooSmall)?;
    let payload_len = match postcard::to_slice(payload, body) {
        Ok(written) => written.len(),
        Err(postcard::Error::SerializeBufferFull) => return Err(EncodeError::SlotTooSmall),
        Err(_) => return Err(EncodeError::Serialize),
    };
    if payload_len > MAX_PAYLOAD_LEN as usize {
        return Err(EncodeError::PayloadTooLarge);
    }
    let header = Header::for_payload(body.get(..payload_len).unwrap_or(&[]));
    head.copy_from_slice(&header.to_bytes());
    Ok(HEADER_LEN + payload_len)
}
