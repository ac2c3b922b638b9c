//! The firmware's one error type: why a flight package was refused.

use ckmfly_shared::header::HeaderError;

/// Why [`crate::parse`] refused a package. Named for the check that failed.
#[derive(Debug, Clone, PartialEq, Eq)]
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
    /// postcard could not decode the payload (its error says where it stopped).
    PayloadDecode(postcard::Error),
    /// The payload decoded but did not use all its declared bytes.
    PayloadTrailingBytes,
    /// The mission has no UAV.
    NoUavs,
    /// A UAV plan has a field outside its physical bounds or a point it cannot fly to.
    BadUavPlan {
        /// UAV index.
        uav: u8,
        /// What is wrong.
        problem: PlanProblem,
    },
    /// CKM grid bounds or size invalid.
    BadGrid(GridProblem),
    /// Tile size zero or not dividing the grid.
    BadTiles,
    /// CKM cell count differs from rows × cols.
    CellCountMismatch,
    /// The dBm scale or the quality range of the CKM is outside its bounds.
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
    /// The tanh table is not 256 i16 values, not monotone, or not sign-preserving.
    BadTanhTable,
    /// No signature trailer after the package, and this image does not fly unsigned packages.
    Unsigned,
    /// The signature trailer is cut short (fewer than 132 bytes after the payload).
    SignatureTruncated,
    /// The trailer's length, version or algorithm is not one this image knows.
    SignatureUnsupported,
    /// A version 1 trailer: no sequence number or validity window, so it cannot be checked
    /// against rollback or expiry.
    SignatureVersion1,
    /// The trailer's validity window ends before it starts.
    BadWindow,
    /// Signed by a key this image does not trust.
    UnknownSigner,
    /// Signed by a key a key update retired.
    RetiredSigner,
    /// Its sequence number is below the highest this aircraft accepted: an older mission.
    RolledBack {
        /// The package's sequence number.
        sequence: u64,
        /// The highest accepted so far.
        highest: u64,
    },
    /// Its validity window ended before the aircraft's (GNSS) time.
    Expired,
    /// Its validity window starts after the aircraft's (GNSS) time.
    NotYetValid,
    /// The signature does not verify under the trusted key it names: the package, its header
    /// or the trailer was changed after signing, or the signature belongs to other bytes.
    BadSignature,
    /// Bytes after the signature trailer (use [`crate::signature::parse_signed_slot`] for a
    /// flash slot).
    TrailingAfterSignature,
}

impl PackageError {
    /// The short name an image reports a refusal by (`error=…` on its console): the signature,
    /// rollback and window refusals by their own name, every content refusal as `package`.
    pub fn code(&self) -> &'static str {
        match self {
            PackageError::Unsigned => "unsigned",
            PackageError::SignatureTruncated => "signature-truncated",
            PackageError::SignatureUnsupported => "signature-unsupported",
            PackageError::SignatureVersion1 => "signature-version-1",
            PackageError::BadWindow => "bad-window",
            PackageError::UnknownSigner => "unknown-signer",
            PackageError::RetiredSigner => "retired-signer",
            PackageError::BadSignature => "bad-signature",
            PackageError::RolledBack { .. } => "rolled-back",
            PackageError::Expired => "expired",
            PackageError::NotYetValid => "not-yet-valid",
            _ => "package",
        }
    }
}

/// What is wrong with a UAV plan ([`PackageError::BadUavPlan`]); bounds in [`crate::bounds`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum PlanProblem {
    /// Waypoint bytes are not whole 8-byte records.
    WaypointBytes,
    /// More waypoints than [`crate::bounds::WAYPOINTS_MAX`].
    TooManyWaypoints,
    /// Not one kind per waypoint, or an unknown kind code.
    WaypointKinds,
    /// Capture radius outside [`crate::bounds::CAPTURE_RADIUS_MM`].
    CaptureRadius,
    /// ξ_max outside [`crate::bounds::SPEED_MAX_MM_S`].
    SpeedMax,
    /// a_max outside [`crate::bounds::ACCEL_MAX_MM_S2`].
    AccelMax,
    /// Altitude outside [`crate::bounds::ALTITUDE_MM`].
    Altitude,
    /// Control period outside [`crate::bounds::CONTROL_PERIOD_US`].
    ControlPeriod,
    /// The depot cannot be flown to.
    Depot(PointProblem),
    /// A waypoint cannot be flown to.
    Waypoint {
        /// Waypoint index.
        index: u16,
        /// Why.
        problem: PointProblem,
    },
}

/// Why a point of a plan cannot be flown to.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PointProblem {
    /// Outside the CKM area.
    OutsideArea,
    /// Inside the area but within [`crate::bounds::POINT_CLEARANCE_MM`] of its edge, where the
    /// geofence would hold the aircraft off it.
    InFenceMargin,
    /// In a no-fly cell.
    NoFly,
}

/// What is wrong with the CKM grid ([`PackageError::BadGrid`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum GridProblem {
    /// Fewer than two rows or columns.
    TooFewCells,
    /// A bound outside ±[`crate::bounds::COORD_ABS_MAX_MM`].
    CoordinateRange,
    /// A cell size (span / (count − 1)) outside [`crate::bounds::CELL_MM`], zero or negative
    /// spans included.
    CellSize,
    /// The area is wider than [`crate::bounds::AREA_SPAN_MAX_MM`] on an axis.
    AreaTooLarge,
}

impl From<HeaderError> for PackageError {
    fn from(error: HeaderError) -> Self {
        PackageError::Header(error)
    }
}

impl core::fmt::Display for PackageError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PackageError::Header(e) => write!(f, "package header: {e}"),
            PackageError::Truncated { needed, got } => {
                write!(
                    f,
                    "package truncated: the header declares {needed} bytes, {got} present"
                )
            }
            PackageError::TrailingBytes => f.write_str("bytes after the declared package end"),
            PackageError::PayloadCrcMismatch => f.write_str("payload CRC-32 mismatch"),
            PackageError::PayloadDecode(e) => write!(f, "payload does not decode: {e}"),
            PackageError::PayloadTrailingBytes => {
                f.write_str("payload decoded without using all its declared bytes")
            }
            PackageError::NoUavs => f.write_str("the mission has no UAV"),
            PackageError::BadUavPlan { uav, problem } => write!(f, "UAV {uav}'s plan: {problem}"),
            PackageError::BadGrid(p) => write!(f, "CKM grid: {p}"),
            PackageError::BadTiles => f.write_str("CKM tile size zero or not dividing the grid"),
            PackageError::CellCountMismatch => {
                f.write_str("CKM cell count differs from rows × cols")
            }
            PackageError::BadQuantisation => {
                f.write_str("CKM dBm scale or quality range outside its bounds")
            }
            PackageError::ActorInputMismatch => {
                f.write_str("actor input scales do not match the observation length")
            }
            PackageError::ActorLayerMismatch { layer } => {
                write!(
                    f,
                    "actor layer {layer}: widths, chaining or array lengths do not add up"
                )
            }
            PackageError::BadRequantisation { layer } => {
                write!(f, "actor layer {layer}: requantisation out of range")
            }
            PackageError::ActorOutputMismatch => {
                f.write_str("the actor's last layer is not a 2-output linear layer")
            }
            PackageError::BadTanhTable => {
                f.write_str("tanh table not 256 monotone, sign-preserving i16 values")
            }
            PackageError::Unsigned => {
                f.write_str("the package is not signed, and this image flies signed packages only")
            }
            PackageError::SignatureTruncated => f.write_str("the signature trailer is cut short"),
            PackageError::SignatureUnsupported => {
                f.write_str("the signature trailer's length, version or algorithm is unknown")
            }
            PackageError::SignatureVersion1 => f.write_str(
                "the signature trailer is version 1 (no sequence number or validity window); \
                 sign the package again with this ckmfly",
            ),
            PackageError::BadWindow => {
                f.write_str("the signature trailer's validity window ends before it starts")
            }
            PackageError::UnknownSigner => f.write_str("signed by a key this image does not trust"),
            PackageError::RetiredSigner => f.write_str("signed by a key that has been retired"),
            PackageError::RolledBack { sequence, highest } => write!(
                f,
                "sequence number {sequence} is below {highest}, the highest this aircraft \
                 accepted: an older mission"
            ),
            PackageError::Expired => f.write_str("the package's validity window has ended"),
            PackageError::NotYetValid => {
                f.write_str("the package's validity window has not started yet")
            }
            PackageError::BadSignature => f.write_str(
                "the signature does not verify: the package or its trailer changed after signing",
            ),
            PackageError::TrailingAfterSignature => {
                f.write_str("bytes after the signature trailer")
            }
        }
    }
}

impl core::error::Error for PackageError {}

impl core::fmt::Display for PlanProblem {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            PlanProblem::WaypointBytes => {
                f.write_str("waypoint bytes are not whole 8-byte records")
            }
            PlanProblem::TooManyWaypoints => {
                write!(f, "more than {} waypoints", crate::bounds::WAYPOINTS_MAX)
            }
            PlanProblem::WaypointKinds => f.write_str("not one known kind code per waypoint"),
            PlanProblem::CaptureRadius => f.write_str("capture radius out of bounds"),
            PlanProblem::SpeedMax => f.write_str("ξ_max out of bounds"),
            PlanProblem::AccelMax => f.write_str("a_max out of bounds"),
            PlanProblem::Altitude => f.write_str("altitude out of bounds"),
            PlanProblem::ControlPeriod => f.write_str("control period out of bounds"),
            PlanProblem::Depot(p) => write!(f, "depot: {p}"),
            PlanProblem::Waypoint { index, problem } => write!(f, "waypoint {index}: {problem}"),
        }
    }
}

impl core::fmt::Display for PointProblem {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            PointProblem::OutsideArea => "outside the CKM area",
            PointProblem::InFenceMargin => "within the geofence margin of the area's edge",
            PointProblem::NoFly => "in a no-fly cell",
        })
    }
}

impl core::fmt::Display for GridProblem {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            GridProblem::TooFewCells => "fewer than two rows or columns",
            GridProblem::CoordinateRange => "a bound outside the coordinate range",
            GridProblem::CellSize => "cell size out of bounds",
            GridProblem::AreaTooLarge => "area wider than the largest allowed",
        })
    }
}
