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
