//! Measurement logs: CSV with header `time_s,receiver,x_m,y_m,rss_dbm`.
//!
//! One row per RSS sample: time since the log's epoch (s), receiver (UAV) id, position in the
//! local frame (m, x east, y north), RSS (dBm). Every value must be finite; positions must lie
//! in the map area when an area is given.

use std::path::Path;

use anyhow::{Context, bail};
use ckmfly_shared::grid::GridSpec;
use serde::{Deserialize, Serialize};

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
    reader: R,
    area: Option<&GridSpec>,
) -> anyhow::Result<Vec<Measurement>> {
    let mut csv = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .from_reader(reader);
    let headers = csv.headers().context("reading the header line")?.clone();
    if headers.iter().collect::<Vec<_>>() != ["time_s", "receiver", "x_m", "y_m", "rss_dbm"] {
        bail!(
            "line 1: header must be `time_s,receiver,x_m,y_m,rss_dbm`, found `{}`",
            headers.iter().collect::<Vec<_>>().join(",")
        );
    }
    let mut out = Vec::new();
    for record in csv.deserialize::<Measurement>() {
        let m = record.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            anyhow::anyhow!("line {line}: {e}")
        })?;
        let line = out.len() + 2;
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
        if let Some(g) = area {
            let (x_mm, y_mm) = (m.x_m * 1000.0, m.y_m * 1000.0);
            if x_mm < g.x_min_mm as f64
                || x_mm >= g.x_end_mm() as f64
                || y_mm < g.y_min_mm as f64
                || y_mm >= g.y_end_mm() as f64
            {
                bail!(
                    "line {line}: position ({}, {}) m is outside the map area",
                    m.x_m,
                    m.y_m
                );
            }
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
    crate::export::files::write_atomic(path, &bytes)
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
}
