//! Onboard RSS logging: every radio measurement is binned into the package's CKM cell at the
//! aircraft's fixed position; each visit of a cell becomes one 12-byte record (mean and count)
//! in a fixed ring, which is downloaded after the flight as a [`rsslog`](crate::shared::rsslog)
//! file for the next CKM build. No heap: the ring is `N` records inline.

use ckmfly_shared::grid::GridSpec;
use ckmfly_shared::rsslog::{self, LogError, LogHeader, RSS_RANGE_CDBM, RssRecord};

use crate::FlightPackage;

/// The visit being averaged.
#[derive(Debug, Clone, Copy)]
struct Visit {
    cell: u32,
    time_ms: u32,
    sum_cdbm: i32,
    samples: u8,
}

/// What [`RssLogger::observe`] did with a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Logged {
    /// Added to the current cell visit.
    Binned,
    /// Outside the package's area: not logged.
    OffGrid,
    /// RSS outside −200 … +50 dBm: a receiver fault, not logged.
    OutOfRange,
}

/// Fixed ring of cell-visit records on a package's grid.
pub struct RssLogger<const N: usize> {
    grid: GridSpec,
    package_crc: u32,
    uav: u8,
    ring: [RssRecord; N],
    /// Index of the oldest record.
    start: usize,
    len: usize,
    overwritten: u32,
    visit: Option<Visit>,
}

impl<const N: usize> RssLogger<N> {
    /// An empty log for UAV `uav` of `package`.
    pub fn new(package: &FlightPackage<'_>, uav: u8) -> Self {
        RssLogger {
            grid: package.grid(),
            package_crc: package.header().payload_crc,
            uav,
            ring: [RssRecord::default(); N],
            start: 0,
            len: 0,
            overwritten: 0,
            visit: None,
        }
    }

    /// Logs one measurement of `rss_cdbm` (centi-dBm) at `position_mm` (the fix the controller
    /// flies on) at controller time `now_us`.
    pub fn observe(&mut self, now_us: u64, position_mm: [i32; 2], rss_cdbm: i32) -> Logged {
        let (lo, hi) = RSS_RANGE_CDBM;
        if !(lo as i32..=hi as i32).contains(&rss_cdbm) {
            return Logged::OutOfRange;
        }
        let g = &self.grid;
        let [x, y] = position_mm;
        if !g.contains_mm(x as i64, y as i64) {
            return Logged::OffGrid;
        }
        let cell = g.row_of(y) as u32 * g.cols as u32 + g.col_of(x) as u32;
        let time_ms = u32::try_from(now_us / 1000).unwrap_or(u32::MAX);
        match &mut self.visit {
            Some(v) if v.cell == cell && v.samples < u8::MAX => {
                v.sum_cdbm = v.sum_cdbm.saturating_add(rss_cdbm);
                v.samples += 1;
            }
            _ => {
                self.flush();
                self.visit = Some(Visit {
                    cell,
                    time_ms,
                    sum_cdbm: rss_cdbm,
                    samples: 1,
                });
            }
        }
        Logged::Binned
    }

    /// Closes the current visit into the ring (call at the end of the flight).
    pub fn flush(&mut self) {
        let Some(v) = self.visit.take() else { return };
        // Mean rounded to nearest; |sum| ≤ 255 · 20,000 keeps every step inside i32, and the
        // mean of in-range samples is in range.
        let n = v.samples.max(1) as i32;
        let half = if v.sum_cdbm >= 0 { n / 2 } else { -(n / 2) };
        let mean = (v.sum_cdbm + half) / n;
        let record = RssRecord {
            time_ms: v.time_ms,
            cell: v.cell,
            rss_cdbm: mean.clamp(i16::MIN as i32, i16::MAX as i32) as i16,
            samples: v.samples,
        };
        if N == 0 {
            self.overwritten = self.overwritten.saturating_add(1);
            return;
        }
        let slot = (self.start + self.len) % N;
        if let Some(r) = self.ring.get_mut(slot) {
            *r = record;
        }
        if self.len < N {
            self.len += 1;
        } else {
            // Full: the oldest record made room.
            self.start = (self.start + 1) % N;
            self.overwritten = self.overwritten.saturating_add(1);
        }
    }

    /// Records in the ring (the open visit not counted).
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when the ring holds no record.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Records lost to a full ring.
    pub fn overwritten(&self) -> u32 {
        self.overwritten
    }

    /// The records, oldest first.
    pub fn records(&self) -> impl ExactSizeIterator<Item = RssRecord> + '_ {
        (0..self.len).map(move |k| {
            self.ring
                .get((self.start + k) % N.max(1))
                .copied()
                .unwrap_or_default()
        })
    }

    /// Bytes [`Self::write`] needs.
    pub fn encoded_len(&self) -> usize {
        rsslog::encoded_len(self.len)
    }

    /// Writes the log file (header, records, CRC) into `out`; returns its length.
    pub fn write(&self, out: &mut [u8]) -> Result<usize, LogError> {
        let header = LogHeader {
            uav: self.uav,
            package_crc: self.package_crc,
            grid: self.grid,
            overwritten: self.overwritten,
            records: self.len as u32,
        };
        rsslog::encode(&header, self.records(), out)
    }
}
