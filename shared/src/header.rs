//! Fixed flight-package header: 28 bytes, little endian, outside postcard.
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 4 | magic `b"CKMF"` |
//! | 4 | 2 | header length in bytes (28) |
//! | 6 | 2 | format major |
//! | 8 | 2 | format minor |
//! | 10 | 2 | flags (0; reserved) |
//! | 12 | 4 | schema hash ([`SCHEMA_HASH`]) |
//! | 16 | 4 | payload length in bytes |
//! | 20 | 4 | CRC-32/ISO-HDLC of the payload |
//! | 24 | 4 | CRC-32/ISO-HDLC of bytes 0..24 |

use crate::{fixed, observation, schema};

/// Package magic, first four bytes.
pub const MAGIC: [u8; 4] = *b"CKMF";
/// Header length in bytes for this major version.
pub const HEADER_LEN: usize = 28;
/// Wire-format major version: bumped on any change of the payload layout.
pub const FORMAT_MAJOR: u16 = 3;
/// Wire-format minor version: bumped on compatible changes (none defined yet).
pub const FORMAT_MINOR: u16 = 0;
/// Largest payload a flight slot holds, in bytes (256 KiB of flash).
pub const MAX_PAYLOAD_LEN: u32 = 256 * 1024;

/// CRC used for payload and header: CRC-32/ISO-HDLC (the zlib / Ethernet CRC).
pub const CRC32: crc::Crc<u32> = crc::Crc::<u32>::new(&crc::CRC_32_ISO_HDLC);

/// Text that pins dimensions and quantisation layout; its FNV-1a hash is [`SCHEMA_HASH`].
/// Any change to capacities, observation layout or fixed-point formats must change it.
const SCHEMA_TEXT: &[u8] = b"ckmfly-payload;mission(uavs<=8;wp=i32le x,y mm;kind u8 target=0 via=1;depot,alt,r,xi,amax,period);\
ckm(bounds i32 mm;rows,cols,tile u16;cdb offset i32,step u16;q floor,ceil cdb;cells u8 tile-major;nofly=255);\
actor(in mult i32le q31,shift i8;layers<=4 width<=128;pad<=3;w i8|i16le row-major|i16le rowpairs x4;b i32le;m i32le;s i8;relu|none;tanh lut 256 i16le q15);\
origin(lat,lon e7,alt mm);meta(str,str,u64,u64);obs=12 q12 v2";

/// FNV-1a 32-bit hash of the schema text mixed with the layout constants.
// Evaluated at compile time: an out-of-range index would be a build error, not a panic.
#[allow(clippy::indexing_slicing)]
pub const SCHEMA_HASH: u32 = {
    let mut hash: u32 = 0x811c_9dc5;
    let mut i = 0;
    while i < SCHEMA_TEXT.len() {
        hash ^= SCHEMA_TEXT[i] as u32;
        hash = hash.wrapping_mul(0x0100_0193);
        i += 1;
    }
    let constants = [
        observation::OBS_LEN as u32,
        schema::MAX_UAVS as u32,
        schema::MAX_LAYERS as u32,
        schema::MAX_LAYER_WIDTH as u32,
        schema::NO_FLY_CODE as u32,
        fixed::Q12_ONE as u32,
    ];
    let mut k = 0;
    while k < constants.len() {
        hash ^= constants[k];
        hash = hash.wrapping_mul(0x0100_0193);
        k += 1;
    }
    hash
};

/// Decoded header fields; [`Header::decode`] checks only what needs no other context.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Header {
    /// Format major version.
    pub major: u16,
    /// Format minor version.
    pub minor: u16,
    /// Schema hash the writer used.
    pub schema_hash: u32,
    /// Payload length in bytes.
    pub payload_len: u32,
    /// CRC-32 of the payload.
    pub payload_crc: u32,
}

/// What is wrong with a header, in the order the checks run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum HeaderError {
    /// Fewer than [`HEADER_LEN`] bytes.
    Truncated,
    /// First four bytes are not [`MAGIC`].
    BadMagic,
    /// Header-length field is not [`HEADER_LEN`].
    BadHeaderLength(u16),
    /// CRC of bytes 0..24 does not match the stored one.
    HeaderCrcMismatch,
    /// Major version this build cannot read.
    UnsupportedMajor(u16),
    /// Schema hash differs from [`SCHEMA_HASH`]: built for other dimensions or formats.
    SchemaMismatch(u32),
    /// Flags field is non-zero (reserved).
    ReservedFlags(u16),
    /// Declared payload is larger than [`MAX_PAYLOAD_LEN`].
    PayloadTooLarge(u32),
}

impl core::fmt::Display for HeaderError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            HeaderError::Truncated => write!(f, "fewer than {HEADER_LEN} bytes"),
            HeaderError::BadMagic => f.write_str("not a ckmfly flight package (bad magic)"),
            HeaderError::BadHeaderLength(n) => {
                write!(f, "header length {n}, expected {HEADER_LEN}")
            }
            HeaderError::HeaderCrcMismatch => f.write_str("header CRC-32 mismatch"),
            HeaderError::UnsupportedMajor(m) => {
                write!(f, "format major {m}; this build reads {FORMAT_MAJOR}")
            }
            HeaderError::SchemaMismatch(h) => write!(
                f,
                "schema hash {h:#010x}, this build's is {SCHEMA_HASH:#010x}: built for other dimensions or formats"
            ),
            HeaderError::ReservedFlags(v) => write!(f, "reserved flags set ({v:#06x})"),
            HeaderError::PayloadTooLarge(n) => {
                write!(f, "payload of {n} bytes, at most {MAX_PAYLOAD_LEN}")
            }
        }
    }
}

impl core::error::Error for HeaderError {}

// The header is checked to be HEADER_LEN long before any field is read: a short read is 0.
fn read_u16(bytes: &[u8], at: usize) -> u16 {
    crate::le::u16_at(bytes, at).unwrap_or(0)
}

fn read_u32(bytes: &[u8], at: usize) -> u32 {
    crate::le::u32_at(bytes, at).unwrap_or(0)
}

impl Header {
    /// Header for a payload of these bytes, current version and schema.
    pub fn for_payload(payload: &[u8]) -> Self {
        Header {
            major: FORMAT_MAJOR,
            minor: FORMAT_MINOR,
            schema_hash: SCHEMA_HASH,
            payload_len: payload.len() as u32,
            payload_crc: CRC32.checksum(payload),
        }
    }

    /// The 28 header bytes, header CRC included.
    pub fn to_bytes(&self) -> [u8; HEADER_LEN] {
        let mut out = [0u8; HEADER_LEN];
        let fields: [(usize, &[u8]); 8] = [
            (0, &MAGIC),
            (4, &(HEADER_LEN as u16).to_le_bytes()),
            (6, &self.major.to_le_bytes()),
            (8, &self.minor.to_le_bytes()),
            (10, &0u16.to_le_bytes()),
            (12, &self.schema_hash.to_le_bytes()),
            (16, &self.payload_len.to_le_bytes()),
            (20, &self.payload_crc.to_le_bytes()),
        ];
        for (at, value) in fields {
            if let Some(dst) = out.get_mut(at..at + value.len()) {
                dst.copy_from_slice(value);
            }
        }
        let crc = CRC32.checksum(out.get(..24).unwrap_or(&[]));
        if let Some(dst) = out.get_mut(24..28) {
            dst.copy_from_slice(&crc.to_le_bytes());
        }
        out
    }

    /// Decodes and checks the header at the start of `bytes` (payload not read).
    pub fn decode(bytes: &[u8]) -> Result<Self, HeaderError> {
        let head = bytes.get(..HEADER_LEN).ok_or(HeaderError::Truncated)?;
        if head.get(..4) != Some(&MAGIC[..]) {
            return Err(HeaderError::BadMagic);
        }
        let header_len = read_u16(head, 4);
        if header_len as usize != HEADER_LEN {
            return Err(HeaderError::BadHeaderLength(header_len));
        }
        if CRC32.checksum(head.get(..24).unwrap_or(&[])) != read_u32(head, 24) {
            return Err(HeaderError::HeaderCrcMismatch);
        }
        let major = read_u16(head, 6);
        if major != FORMAT_MAJOR {
            return Err(HeaderError::UnsupportedMajor(major));
        }
        let flags = read_u16(head, 10);
        if flags != 0 {
            return Err(HeaderError::ReservedFlags(flags));
        }
        let schema_hash = read_u32(head, 12);
        if schema_hash != SCHEMA_HASH {
            return Err(HeaderError::SchemaMismatch(schema_hash));
        }
        let payload_len = read_u32(head, 16);
        if payload_len > MAX_PAYLOAD_LEN {
            return Err(HeaderError::PayloadTooLarge(payload_len));
        }
        Ok(Header {
            major,
            minor: read_u16(head, 8),
            schema_hash,
            payload_len,
            payload_crc: read_u32(head, 20),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_bytes_are_exact() {
        let header = Header {
            major: 1,
            minor: 0,
            schema_hash: 0xA1B2_C3D4,
            payload_len: 0x0102,
            payload_crc: 0xDEAD_BEEF,
        };
        let bytes = header.to_bytes();
        assert_eq!(
            &bytes[..24],
            &[
                b'C', b'K', b'M', b'F', 28, 0, 1, 0, 0, 0, 0, 0, 0xD4, 0xC3, 0xB2, 0xA1, 0x02,
                0x01, 0, 0, 0xEF, 0xBE, 0xAD, 0xDE
            ]
        );
        assert_eq!(
            u32::from_le_bytes(bytes[24..].try_into().unwrap()),
            CRC32.checksum(&bytes[..24])
        );
    }

    #[test]
    fn crc_is_iso_hdlc() {
        // The standard check value of CRC-32/ISO-HDLC.
        assert_eq!(CRC32.checksum(b"123456789"), 0xCBF4_3926);
    }

    #[test]
    fn decode_rejects_other_schema() {
        let mut header = Header::for_payload(b"abc");
        header.schema_hash ^= 1;
        assert_eq!(
            Header::decode(&header.to_bytes()),
            Err(HeaderError::SchemaMismatch(SCHEMA_HASH ^ 1))
        );
    }

    #[test]
    fn decode_rejects_unknown_major() {
        let mut header = Header::for_payload(b"abc");
        // The previous major (observation v1) and the next one are both refused.
        for major in [FORMAT_MAJOR - 1, FORMAT_MAJOR + 1] {
            header.major = major;
            assert_eq!(
                Header::decode(&header.to_bytes()),
                Err(HeaderError::UnsupportedMajor(major))
            );
        }
    }
}
