//! Flight RSS log: what the aircraft measured of the radio link on the package's grid, in a
//! form the host folds into the next CKM (`ckmfly build-ckm --log`). Little endian, no postcard
//! (the aircraft writes it from a fixed ring with no allocator).
//!
//! | offset | size | field |
//! | --- | --- | --- |
//! | 0 | 4 | magic `b"CKRL"` |
//! | 4 | 2 | version ([`VERSION`]) |
//! | 6 | 1 | UAV index in the package |
//! | 7 | 1 | reserved, 0 |
//! | 8 | 4 | payload CRC-32 of the package flown (its header bytes 20..24) |
//! | 12 | 16 | grid: x_min, y_min, x_max, y_max (i32 mm, as [`GridSpec`]) |
//! | 28 | 2 | rows |
//! | 30 | 2 | cols |
//! | 32 | 4 | records the ring overwrote (lost, oldest first) |
//! | 36 | 4 | record count n |
//! | 40 | 12·n | records ([`RssRecord`]) |
//! | 40 + 12·n | 4 | CRC-32/ISO-HDLC of every byte before it |
//!
//! A record is one visit of one cell: the time of its first sample, the cell (row · cols + col),
//! the mean RSS of its samples in centi-dBm and how many samples that mean holds.

use crate::grid::GridSpec;
use crate::header::CRC32;

/// Log magic, first four bytes.
pub const MAGIC: [u8; 4] = *b"CKRL";
/// Layout version; a reader refuses any other.
pub const VERSION: u16 = 1;
/// Bytes before the first record.
pub const HEADER_LEN: usize = 40;
/// Bytes per record.
pub const RECORD_LEN: usize = 12;
/// Bytes after the last record (the CRC).
pub const TRAILER_LEN: usize = 4;
/// RSS a record may hold (centi-dBm, inclusive): −200 … +50 dBm, as the CSV logs.
pub const RSS_RANGE_CDBM: (i16, i16) = (-20_000, 5_000);

/// One cell visit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RssRecord {
    /// Controller clock at the visit's first sample (ms).
    pub time_ms: u32,
    /// Cell index, row-major on the log's grid.
    pub cell: u32,
    /// Mean RSS of the visit (centi-dBm).
    pub rss_cdbm: i16,
    /// Samples in the mean (≥ 1).
    pub samples: u8,
}

impl RssRecord {
    /// The record's 12 bytes.
    pub fn to_bytes(&self) -> [u8; RECORD_LEN] {
        let mut out = [0u8; RECORD_LEN];
        let (time, rest) = out.split_at_mut(4);
        let (cell, rest) = rest.split_at_mut(4);
        let (rss, rest) = rest.split_at_mut(2);
        time.copy_from_slice(&self.time_ms.to_le_bytes());
        cell.copy_from_slice(&self.cell.to_le_bytes());
        rss.copy_from_slice(&self.rss_cdbm.to_le_bytes());
        if let Some(samples) = rest.first_mut() {
            *samples = self.samples;
        }
        out
    }

    /// Reads a record from exactly [`RECORD_LEN`] bytes.
    pub fn from_bytes(bytes: &[u8; RECORD_LEN]) -> Self {
        let [t0, t1, t2, t3, c0, c1, c2, c3, r0, r1, samples, _] = *bytes;
        RssRecord {
            time_ms: u32::from_le_bytes([t0, t1, t2, t3]),
            cell: u32::from_le_bytes([c0, c1, c2, c3]),
            rss_cdbm: i16::from_le_bytes([r0, r1]),
            samples,
        }
    }
}

/// Everything in a log's header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LogHeader {
    /// UAV index in the package.
    pub uav: u8,
    /// Payload CRC-32 of the package flown.
    pub package_crc: u32,
    /// The package's CKM grid.
    pub grid: GridSpec,
    /// Records the ring overwrote.
    pub overwritten: u32,
    /// Records in the log.
    pub records: u32,
}

/// What is wrong with a log, in the order the checks run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum LogError {
    /// Shorter than its header and trailer, or than its record count says.
    Truncated,
    /// First four bytes are not [`MAGIC`].
    BadMagic,
    /// A version this build does not read.
    UnsupportedVersion(u16),
    /// Longer than its record count says.
    TrailingBytes,
    /// The CRC does not match.
    BadCrc,
    /// The grid is not a valid [`GridSpec`].
    BadGrid,
    /// Record `index` names a cell off the grid, holds no samples or an RSS out of range.
    BadRecord {
        /// Record index, from 0.
        index: u32,
    },
    /// The output buffer is too small (encoding).
    BufferTooSmall,
}

impl core::fmt::Display for LogError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            LogError::Truncated => f.write_str("truncated"),
            LogError::BadMagic => f.write_str("not a ckmfly flight RSS log (bad magic)"),
            LogError::UnsupportedVersion(v) => write!(f, "version {v}, this build reads {VERSION}"),
            LogError::TrailingBytes => f.write_str("longer than its record count says"),
            LogError::BadCrc => f.write_str("CRC-32 mismatch"),
            LogError::BadGrid => f.write_str("invalid grid"),
            LogError::BadRecord { index } => write!(
                f,
                "record {index}: a cell off the grid, no samples, or an RSS out of range"
            ),
            LogError::BufferTooSmall => f.write_str("output buffer too small"),
        }
    }
}

impl core::error::Error for LogError {}

/// Bytes of a log holding `records` records.
pub const fn encoded_len(records: usize) -> usize {
    HEADER_LEN + records * RECORD_LEN + TRAILER_LEN
}

fn put(out: &mut [u8], at: usize, bytes: &[u8]) -> Result<(), LogError> {
    out.get_mut(at..at + bytes.len())
        .ok_or(LogError::BufferTooSmall)?
        .copy_from_slice(bytes);
    Ok(())
}

/// Writes the header, the records (oldest first) and the CRC into `out`; returns the length.
pub fn encode(
    header: &LogHeader,
    records: impl ExactSizeIterator<Item = RssRecord>,
    out: &mut [u8],
) -> Result<usize, LogError> {
    let n = records.len();
    let len = encoded_len(n);
    if out.len() < len || n > u32::MAX as usize {
        return Err(LogError::BufferTooSmall);
    }
    let g = &header.grid;
    put(out, 0, &MAGIC)?;
    put(out, 4, &VERSION.to_le_bytes())?;
    put(out, 6, &[header.uav, 0])?;
    put(out, 8, &header.package_crc.to_le_bytes())?;
    put(out, 12, &g.x_min_mm.to_le_bytes())?;
    put(out, 16, &g.y_min_mm.to_le_bytes())?;
    put(out, 20, &g.x_max_mm.to_le_bytes())?;
    put(out, 24, &g.y_max_mm.to_le_bytes())?;
    put(out, 28, &g.rows.to_le_bytes())?;
    put(out, 30, &g.cols.to_le_bytes())?;
    put(out, 32, &header.overwritten.to_le_bytes())?;
    put(out, 36, &(n as u32).to_le_bytes())?;
    for (k, record) in records.enumerate() {
        put(out, HEADER_LEN + k * RECORD_LEN, &record.to_bytes())?;
    }
    let body = out
        .get(..len - TRAILER_LEN)
        .ok_or(LogError::BufferTooSmall)?;
    let crc = CRC32.checksum(body);
    put(out, len - TRAILER_LEN, &crc.to_le_bytes())?;
    Ok(len)
}

fn u32_at(bytes: &[u8], at: usize) -> Result<u32, LogError> {
    crate::le::u32_at(bytes, at).ok_or(LogError::Truncated)
}

fn u16_at(bytes: &[u8], at: usize) -> Result<u16, LogError> {
    crate::le::u16_at(bytes, at).ok_or(LogError::Truncated)
}

/// A checked log: the header and its records, borrowed from the bytes.
#[derive(Debug, Clone, Copy)]
pub struct RssLog<'a> {
    /// Header.
    pub header: LogHeader,
    records: &'a [u8],
}

impl<'a> RssLog<'a> {
    /// Checks magic, version, length, CRC, grid and every record.
    #[allow(clippy::indexing_slicing)] // every slice below is bounded by the length check
    pub fn parse(bytes: &'a [u8]) -> Result<Self, LogError> {
        if bytes.len() < HEADER_LEN + TRAILER_LEN {
            return Err(LogError::Truncated);
        }
        if bytes[..4] != MAGIC {
            return Err(LogError::BadMagic);
        }
        let version = u16_at(bytes, 4)?;
        if version != VERSION {
            return Err(LogError::UnsupportedVersion(version));
        }
        let n = u32_at(bytes, 36)?;
        let len = (n as usize)
            .checked_mul(RECORD_LEN)
            .and_then(|r| r.checked_add(HEADER_LEN + TRAILER_LEN))
            .ok_or(LogError::Truncated)?;
        if bytes.len() < len {
            return Err(LogError::Truncated);
        }
        if bytes.len() > len {
            return Err(LogError::TrailingBytes);
        }
        if CRC32.checksum(&bytes[..len - TRAILER_LEN]) != u32_at(bytes, len - TRAILER_LEN)? {
            return Err(LogError::BadCrc);
        }
        let i32_at = |at| u32_at(bytes, at).map(|v| v as i32);
        let grid = GridSpec {
            x_min_mm: i32_at(12)?,
            y_min_mm: i32_at(16)?,
            x_max_mm: i32_at(20)?,
            y_max_mm: i32_at(24)?,
            rows: u16_at(bytes, 28)?,
            cols: u16_at(bytes, 30)?,
        };
        if !grid.is_valid() {
            return Err(LogError::BadGrid);
        }
        let log = RssLog {
            header: LogHeader {
                uav: bytes[6],
                package_crc: u32_at(bytes, 8)?,
                grid,
                overwritten: u32_at(bytes, 32)?,
                records: n,
            },
            records: &bytes[HEADER_LEN..len - TRAILER_LEN],
        };
        let cells = grid.rows as u32 * grid.cols as u32;
        let (lo, hi) = RSS_RANGE_CDBM;
        for (index, r) in log.records().enumerate() {
            if r.cell >= cells || r.samples == 0 || !(lo..=hi).contains(&r.rss_cdbm) {
                return Err(LogError::BadRecord {
                    index: index as u32,
                });
            }
        }
        Ok(log)
    }

    /// The records, oldest first.
    pub fn records(&self) -> impl ExactSizeIterator<Item = RssRecord> + 'a {
        self.records
            .chunks_exact(RECORD_LEN)
            .map(|chunk| RssRecord::from_bytes(chunk.try_into().unwrap_or(&[0; RECORD_LEN])))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header(records: u32) -> LogHeader {
        LogHeader {
            uav: 1,
            package_crc: 0xdead_beef,
            grid: GridSpec::square_cells(-1_000, 2_000, 4, 5, 8_000),
            overwritten: 3,
            records,
        }
    }

    fn records() -> [RssRecord; 3] {
        [
            RssRecord {
                time_ms: 0,
                cell: 0,
                rss_cdbm: -7_512,
                samples: 4,
            },
            RssRecord {
                time_ms: 1_250,
                cell: 19,
                rss_cdbm: -20_000,
                samples: 255,
            },
            RssRecord {
                time_ms: u32::MAX,
                cell: 7,
                rss_cdbm: 5_000,
                samples: 1,
            },
        ]
    }

    #[test]
    fn a_log_round_trips_and_every_corruption_is_named() {
        let mut buf = [0u8; encoded_len(3)];
        let len = encode(&header(3), records().into_iter(), &mut buf).unwrap();
        assert_eq!(len, 80);
        let log = RssLog::parse(&buf).unwrap();
        assert_eq!(log.header, header(3));
        assert!(log.records().eq(records()));
        // Every single-bit flip is caught (by the CRC, or a check before it).
        for byte in 0..len {
            let mut bad = buf;
            bad[byte] ^= 0x10;
            assert!(RssLog::parse(&bad).is_err(), "flip in byte {byte} accepted");
        }
        assert_eq!(RssLog::parse(&buf[..len - 1]), Err(LogError::Truncated));
        let mut longer = [0u8; encoded_len(3) + 1];
        longer[..len].copy_from_slice(&buf);
        assert_eq!(RssLog::parse(&longer), Err(LogError::TrailingBytes));
        assert_eq!(
            encode(&header(3), records().into_iter(), &mut buf[..len - 1]),
            Err(LogError::BufferTooSmall)
        );
    }

    #[test]
    fn a_well_signed_record_off_the_grid_is_refused() {
        let mut bad = records();
        bad[2].cell = 20; // 4 × 5 cells
        let mut buf = [0u8; encoded_len(3)];
        encode(&header(3), bad.into_iter(), &mut buf).unwrap();
        assert_eq!(RssLog::parse(&buf), Err(LogError::BadRecord { index: 2 }));
        let mut empty = records();
        empty[0].samples = 0;
        encode(&header(3), empty.into_iter(), &mut buf).unwrap();
        assert_eq!(RssLog::parse(&buf), Err(LogError::BadRecord { index: 0 }));
    }

    impl PartialEq for RssLog<'_> {
        fn eq(&self, other: &Self) -> bool {
            self.header == other.header && self.records == other.records
        }
    }
}
