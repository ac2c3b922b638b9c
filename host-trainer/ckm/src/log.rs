//! Measurement logs: CSV with header `time_s,receiver,x_m,y_m,rss_dbm`.
//!
//! One row per RSS sample: time since the log's epoch (s), receiver (UAV) id, position in the
//! local frame (m, x east, y north), RSS (dBm). Every value must be finite, RSS within
//! [`RSS_RANGE_DBM`], positions in the map area when an area is given. Blank lines are allowed
//! (errors still name the file's own line); a row repeated exactly within one log (a logger
//! that wrote a sample twice) counts once.

use std::path::Path;

use anyhow::{Context, bail};
use ckmfly_shared::grid::GridSpec;
use serde::{Deserialize, Serialize};

/// RSS a receiver can report (dBm), inclusive: anything else is a logging fault.
pub const RSS_RANGE_DBM: (f64, f64) = (-200.0, 50.0);

/// One RSS sample.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Measurement {
    /// Time (s).
    pub time_s: f64,
    /// Receiver id.
    pub receiver: u32,
    /// x (m).
    pub x_m: f64,
    /// y (m).
    pub y_m: f64,
    /// RSS (dBm).
    pub rss_dbm: f64,
}

/// Reads a log; an error names the file and the line of the first bad row.
pub fn read_log(path: &Path, area: Option<&GridSpec>) -> anyhow::Result<Vec<Measurement>> {
    let file = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    parse_log(file, area).with_context(|| format!("in {}", path.display()))
}

/// Parses a log from any reader (see [`read_log`]).
pub fn parse_log<R: std::io::Read>(
    mut reader: R,
    area: Option<&GridSpec>,
) -> anyhow::Result<Vec<Measurement>> {
    // Read whole: the csv reader's line numbers skip blank lines, so the file's own line is
    // recomputed from the record's byte offset.
    let mut text = Vec::new();
    reader.read_to_end(&mut text).context("reading the log")?;
    // A record's offset is where the reader started on it, before the blank lines it skipped.
    let line_at = |byte: u64| {
        let start = text.get(byte as usize..).map_or(0, |tail| {
            tail.iter()
                .take_while(|b| matches!(b, b'\n' | b'\r'))
                .count()
        });
        1 + text
            .get(..byte as usize + start)
            .map_or(0, |head| head.iter().filter(|&&b| b == b'\n').count())
    };
    let mut csv = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(text.as_slice());
    let headers = csv.headers().context("reading the header line")?.clone();
    if headers.iter().collect::<Vec<_>>() != ["time_s", "receiver", "x_m", "y_m", "rss_dbm"] {
        bail!(
            "line 1: header must be `time_s,receiver,x_m,y_m,rss_dbm`, found `{}`",
            headers.iter().collect::<Vec<_>>().join(",")
        );
    }
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for record in csv.records() {
        let record = record.map_err(|e| {
            let line = e.position().map_or(0, |p| line_at(p.byte()));
            anyhow::anyhow!("line {line}: {e}")
        })?;
        let line = record.position().map_or(0, |p| line_at(p.byte()));
        let m: Measurement = record
            .deserialize(Some(&headers))
            .map_err(|e| anyhow::anyhow!("line {line}: {e}"))?;
        for (name, value) in [
            ("time_s", m.time_s),
            ("x_m", m.x_m),
            ("y_m", m.y_m),
            ("rss_dbm", m.rss_dbm),
        ] {
            if !value.is_finite() {
                bail!("line {line}: {name} is not a finite number ({value})");
            }
        }
        let (lo, hi) = RSS_RANGE_DBM;
        if !(lo..=hi).contains(&m.rss_dbm) {
            bail!(
                "line {line}: rss_dbm {} is outside the {lo}..={hi} dBm a receiver reports",
                m.rss_dbm
            );
        }
        if let Some(g) = area {
            // floor(v) < n ⇔ v < n for an integer edge n: the same test as on the reals.
            let (x_mm, y_mm) = ((m.x_m * 1000.0).floor(), (m.y_m * 1000.0).floor());
            if !g.contains_mm(x_mm as i64, y_mm as i64) {
                bail!(
                    "line {line}: position ({}, {}) m is outside the map area",
                    m.x_m,
                    m.y_m
                );
            }
        }
        let key = [m.time_s, m.receiver as f64, m.x_m, m.y_m, m.rss_dbm].map(f64::to_bits);
        if !seen.insert(key) {
            continue;
        }
        out.push(m);
    }
    Ok(out)
}

/// Writes a log atomically (temp file, then rename).
pub fn write_log(path: &Path, measurements: &[Measurement]) -> anyhow::Result<()> {
    let mut csv = csv::Writer::from_writer(Vec::new());
    for m in measurements {
        csv.serialize(m)?;
    }
    let bytes = csv
        .into_inner()
        .map_err(|e| anyhow::anyhow!("encoding the log: {e}"))?;
    ckmfly_radio::files::write_atomic(path, &bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    const AREA: GridSpec = GridSpec {
        x_min_mm: 0,
        y_min_mm: 0,
        x_max_mm: 90_000,
        y_max_mm: 90_000,
        rows: 10,
        cols: 10,
    };

    #[test]
    fn round_trip() {
        let dir = std::env::temp_dir().join(format!("ckmfly-log-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("log.csv");
        let ms = vec![
            Measurement {
                time_s: 0.5,
                receiver: 1,
                x_m: 10.0,
                y_m: 20.0,
                rss_dbm: -71.25,
            },
            Measurement {
                time_s: 1.0,
                receiver: 2,
                x_m: 99.9,
                y_m: 0.0,
                rss_dbm: -101.0,
            },
        ];
        write_log(&path, &ms).unwrap();
        assert_eq!(read_log(&path, Some(&AREA)).unwrap(), ms);
    }

    #[test]
    fn errors_name_the_line() {
        let cases = [
            (
                "time_s,receiver,x_m,y_m,rss_dbm\n0,1,2,3,-70\n1,1,abc,3,-70\n",
                "line 3",
            ),
            (
                "time_s,receiver,x_m,y_m,rss_dbm\n0,1,2,3,NaN\n",
                "line 2: rss_dbm is not a finite",
            ),
            (
                "time_s,receiver,x_m,y_m,rss_dbm\n0,1,2,3,-70\n0,1,200,3,-70\n",
                "line 3: position (200, 3) m is outside",
            ),
            ("t,r,x,y,v\n", "line 1: header"),
            // Blank lines do not shift the reported line.
            (
                "time_s,receiver,x_m,y_m,rss_dbm\n\n0,1,2,3,-70\n\n\n1,1,abc,3,-70\n",
                "line 6",
            ),
            (
                "time_s,receiver,x_m,y_m,rss_dbm\n\n0,1,2,3,-70\n\n0,1,2,3,-700\n",
                "line 5: rss_dbm -700 is outside",
            ),
            (
                "time_s,receiver,x_m,y_m,rss_dbm\n0,1,2,3,75\n",
                "line 2: rss_dbm 75 is outside",
            ),
            ("time_s,receiver,x_m,y_m,rss_dbm\n0,1,2\n", "line 2"),
        ];
        for (text, expected) in cases {
            let err = format!("{:#}", parse_log(text.as_bytes(), Some(&AREA)).unwrap_err());
            assert!(err.contains(expected), "{err:?} lacks {expected:?}");
        }
        let missing = format!(
            "{:#}",
            read_log(Path::new("/nonexistent/log.csv"), None).unwrap_err()
        );
        assert!(missing.contains("/nonexistent/log.csv"));
    }

    #[test]
    fn a_row_repeated_within_a_log_counts_once() {
        let text = "time_s,receiver,x_m,y_m,rss_dbm\n0,1,2,3,-70\n0,1,2,3,-70\n0,1,2,3,-71\n";
        let ms = parse_log(text.as_bytes(), Some(&AREA)).unwrap();
        assert_eq!(ms.len(), 2);
        assert_eq!(ms[1].rss_dbm, -71.0);
    }
}
