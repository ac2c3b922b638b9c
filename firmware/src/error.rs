//! The firmware's one error type: why a flight package was refused.

use ckmfly_shared::header::HeaderError;

/// Why [`crate::parse`] refused a package. Named for the check that failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum PackageError {
    /// The fixed header failed a check (magic, length, CRC, version, schema, size).
    Header(HeaderError),
    /// Fewer bytes than the header declares (`needed` in total, `got` present).
    Truncated {
        /// Bytes the header declares (header + payload).
        needed: usize,
        /// Bytes present.
        got: usize,
    },
    /// More bytes than the header declares (use [`crate::parse_slot`] for a flash slot).
    TrailingBytes,
    /// CRC-32 of the payload differs from the header's.
    PayloadCrcMismatch,
    /// postcard could not decode the payload.
    PayloadDecode,
    /// The payload decoded but did not use all its declared bytes.
    PayloadTrailingBytes,
    /// The mission has no UAV.
    NoUavs,
    /// A UAV plan is inconsistent (waypoint bytes, limits, period, or a point outside the map).
    BadUavPlan {
        /// UAV index.
        uav: u8,
    },
    /// CKM grid bounds or size invalid.
    BadGrid,
    /// Tile size zero or not dividing the grid.
    BadTiles,
    /// CKM cell count differs from rows × cols.
    CellCountMismatch,
    /// dBm step zero or quality ceil not above floor.
    BadQuantisation,
    /// Actor input scales do not match the observation length.
    ActorInputMismatch,
    /// A layer's width, chaining or array lengths do not add up.
    ActorLayerMismatch {
        /// Layer index.
        layer: u8,
    },
    /// A layer's requantisation (multiplier, shift, bias range, i16 weights) is out of range.
    BadRequantisation {
        /// Layer index.
        layer: u8,
    },
    /// The last layer is not a 2-output linear layer.
    ActorOutputMismatch,
    /// The tanh table is not 256 i16 values.
    BadTanhTable,
}

impl From<HeaderError> for PackageError {
    fn from(error: HeaderError) -> Self {
        PackageError::Header(error)
    }
}
