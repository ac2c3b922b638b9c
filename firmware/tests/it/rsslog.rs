//! The onboard RSS ring: cell visits become records, the ring keeps the newest, and the
//! written log parses back to the same records on the host's reader.

use crate::common;

use ckmfly_firmware::rsslog::{Logged, RssLogger};
use ckmfly_shared::rsslog::{LogError, RssLog};

fn package_bytes() -> Vec<u8> {
    common::package(None).to_bytes().unwrap()
}

#[test]
fn visits_become_records_and_the_ring_keeps_the_newest() {
    let bytes = package_bytes();
    let package = ckmfly_firmware::parse(&bytes).unwrap();
    let g = package.grid();
    let cell_mm = g.cell_x_mm();
    let mut log = RssLogger::<4>::new(&package, 0);
    let centre = |col: i32| [g.x_min_mm + col * cell_mm + cell_mm / 2, g.y_min_mm + 10];
    // Two samples in column 0 (mean −70.5 dBm rounds to −7,050 cdBm), one in column 1.
    assert_eq!(log.observe(0, centre(0), -7_000), Logged::Binned);
    assert_eq!(log.observe(50_000, centre(0), -7_100), Logged::Binned);
    assert_eq!(log.observe(100_000, centre(1), -8_001), Logged::Binned);
    assert_eq!(log.observe(0, [g.x_min_mm - 1, 0], -7_000), Logged::OffGrid);
    assert_eq!(log.observe(0, centre(1), -20_001), Logged::OutOfRange);
    log.flush();
    let got: Vec<_> = log.records().collect();
    assert_eq!(got.len(), 2);
    assert_eq!(
        (got[0].cell, got[0].rss_cdbm, got[0].samples),
        (0, -7_050, 2)
    );
    assert_eq!((got[1].cell, got[1].time_ms, got[1].samples), (1, 100, 1));
    // Six more visits: the ring of four keeps the newest four and counts four lost.
    for col in 2..8 {
        log.observe(col as u64 * 1_000_000, centre(col), -6_000 - col);
    }
    log.flush();
    assert_eq!((log.len(), log.overwritten()), (4, 4));
    let cells: Vec<u32> = log.records().map(|r| r.cell).collect();
    assert_eq!(cells, [4, 5, 6, 7]);
    let mut out = vec![0u8; log.encoded_len()];
    assert_eq!(log.write(&mut out), Ok(out.len()));
    let parsed = RssLog::parse(&out).unwrap();
    assert_eq!(parsed.header.overwritten, 4);
    assert_eq!(parsed.header.grid, g);
    assert_eq!(parsed.header.package_crc, package.header().payload_crc);
    assert!(parsed.records().eq(log.records()));
    assert_eq!(log.write(&mut out[..10]), Err(LogError::BufferTooSmall));
}

#[test]
fn a_long_stay_splits_into_records_of_at_most_255_samples() {
    let bytes = package_bytes();
    let package = ckmfly_firmware::parse(&bytes).unwrap();
    let g = package.grid();
    let mut log = RssLogger::<8>::new(&package, 0);
    for k in 0..600u64 {
        log.observe(k * 50_000, [g.x_min_mm + 5, g.y_min_mm + 5], -9_000);
    }
    log.flush();
    let samples: Vec<u8> = log.records().map(|r| r.samples).collect();
    assert_eq!(samples, [255, 255, 90]);
    assert!(log.records().all(|r| r.rss_cdbm == -9_000));
}
