//! Measurement logs: CSV with header `time_s,receiver,x_m,y_m,rss_dbm`.
//!
//! One row per RSS sample: time since the log's epoch (s), receiver (UAV) id, position in the
//! local frame (m, x east, y north), RSS (dBm). Every value must be finite, RSS within
//! [`RSS_RANGE_DBM`], positions in the map area when an area is given. Blank lines are allowed
//! (errors still name the file's own line); a row repeated exactly within one log (a logger
//! that wrote a sample twice) counts once.

use std::path::Path;

use ckmfly_shared::grid::GridSpec;
use ckmfly_types::file::FileError;
use serde::{Deserialize, Serialize};

use crate::error::{CkmError, LogProblem};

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
pub fn read_log(path: &Path, area: Option<&GridSpec>) -> Result<Vec<Measurement>, CkmError> {
    let text = ckmfly_types::file::read(path)?;
    parse_log(&text, area).map_err(|problem| CkmError::SurveyLog {
        path: path.to_path_buf(),
        problem,
    })
}

/// Parses a log's bytes (see [`read_log`]).
pub fn parse_log(text: &[u8], area: Option<&GridSpec>) -> Result<Vec<Measurement>, LogProblem> {
    // The csv reader's line numbers skip blank lines, so the file's own line is recomputed from
    // the record's byte offset. A record's offset is where the reader started on it, before the
    // blank lines it skipped.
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
        .from_reader(text);
    let header_error = |e: csv::Error| LogProblem::Row {
        line: 1,
        what: e.to_string(),
    };
    let headers = csv.headers().map_err(header_error)?.clone();
    if headers.iter().collect::<Vec<_>>() != ["time_s", "receiver", "x_m", "y_m", "rss_dbm"] {
        return Err(LogProblem::Header(
            headers.iter().collect::<Vec<_>>().join(","),
        ));
    }
    let mut out = Vec::new();
    let mut seen = std::collections::HashSet::new();
    for record in csv.records() {
        let record = record.map_err(|e| LogProblem::Row {
            line: e.position().map_or(0, |p| line_at(p.byte())),
            what: e.to_string(),
        })?;
        let line = record.position().map_or(0, |p| line_at(p.byte()));
        let m: Measurement = record
            .deserialize(Some(&headers))
            .map_err(|e| LogProblem::Row {
                line,
                what: e.to_string(),
            })?;
        check_row(&m, line, area)?;
        let key = [m.time_s, m.receiver as f64, m.x_m, m.y_m, m.rss_dbm].map(f64::to_bits);
        if !seen.insert(key) {
            continue;
        }
        out.push(m);
    }
    Ok(out)
}

/// Refuses a row whose values are not finite, whose RSS no receiver reports, or whose position
/// lies outside `area`.
fn check_row(m: &Measurement, line: usize, area: Option<&GridSpec>) -> Result<(), LogProblem> {
    for (field, value) in [
        ("time_s", m.time_s),
        ("x_m", m.x_m),
        ("y_m", m.y_m),
        ("rss_dbm", m.rss_dbm),
    ] {
        if !value.is_finite() {
            return Err(LogProblem::NotFinite { line, field, value });
        }
    }
    let (lo, hi) = RSS_RANGE_DBM;
    if !(lo..=hi).contains(&m.rss_dbm) {
        let rss_dbm = m.rss_dbm;
        return Err(LogProblem::RssRange {
            line,
            rss_dbm,
            lo,
            hi,
        });
    }
    if let Some(g) = area {
        // floor(v) < n ⇔ v < n for an integer edge n: the same test as on the reals.
        let (x_mm, y_mm) = ((m.x_m * 1000.0).floor(), (m.y_m * 1000.0).floor());
        if !g.contains_mm(x_mm as i64, y_mm as i64) {
            let at_m = [m.x_m, m.y_m];
            return Err(LogProblem::OffMap { line, at_m });
        }
    }
    Ok(())
}

/// Writes a log atomically (temp file, then rename).
pub fn write_log(path: &Path, measurements: &[Measurement]) -> Result<(), FileError> {
    let mut csv = csv::Writer::from_writer(Vec::new());
    for m in measurements {
        // Plain numbers into memory: the writer fails only when its sink does.
        csv.serialize(m).expect("a measurement serialises to CSV");
    }
    let bytes = csv
        .into_inner()
        .expect("writing CSV into memory cannot fail");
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
        let header = "time_s,receiver,x_m,y_m,rss_dbm\n";
        let row = |line: usize| move |p: &LogProblem| matches!(p, LogProblem::Row { line: l, .. } if *l == line);
        type Expected<'a> = &'a dyn Fn(&LogProblem) -> bool;
        let cases: [(String, Expected<'_>); 8] = [
            (format!("{header}0,1,2,3,-70\n1,1,abc,3,-70\n"), &row(3)),
            (format!("{header}0,1,2,3,NaN\n"), &|p| {
                matches!(
                    p,
                    LogProblem::NotFinite {
                        line: 2,
                        field: "rss_dbm",
                        ..
                    }
                )
            }),
            (format!("{header}0,1,2,3,-70\n0,1,200,3,-70\n"), &|p| {
                matches!(
                    p,
                    LogProblem::OffMap {
                        line: 3,
                        at_m: [200.0, 3.0]
                    }
                )
            }),
            (
                "t,r,x,y,v\n".to_string(),
                &|p| matches!(p, LogProblem::Header(h) if h == "t,r,x,y,v"),
            ),
            // Blank lines do not shift the reported line.
            (
                format!("{header}\n0,1,2,3,-70\n\n\n1,1,abc,3,-70\n"),
                &row(6),
            ),
            (format!("{header}\n0,1,2,3,-70\n\n0,1,2,3,-700\n"), &|p| {
                matches!(
                    p,
                    LogProblem::RssRange {
                        line: 5,
                        rss_dbm: -700.0,
                        ..
                    }
                )
            }),
            (format!("{header}0,1,2,3,75\n"), &|p| {
                matches!(
                    p,
                    LogProblem::RssRange {
                        line: 2,
                        rss_dbm: 75.0,
                        ..
                    }
                )
            }),
            (format!("{header}0,1,2\n"), &row(2)),
        ];
        for (text, expected) in cases {
            let err = parse_log(text.as_bytes(), Some(&AREA)).unwrap_err();
            assert!(expected(&err), "{text:?}: {err}");
        }
        let missing = Path::new("/nonexistent/log.csv");
        match read_log(missing, None).unwrap_err() {
            CkmError::File(e) => assert!(e.is_not_found() && e.path() == missing, "{e}"),
            other => panic!("{other}"),
        }
        // The file's name comes with the line.
        let dir = std::env::temp_dir().join(format!("ckmfly-log-err-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("survey.csv");
        std::fs::write(&bad, format!("{header}0,1,2,3,NaN\n")).unwrap();
        let err = read_log(&bad, None).unwrap_err();
        assert!(
            matches!(&err, CkmError::SurveyLog { path, .. } if *path == bad),
            "{err}"
        );
        assert!(err.to_string().contains("survey.csv: line 2"), "{err}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_row_repeated_within_a_log_counts_once() {
        let text = "time_s,receiver,x_m,y_m,rss_dbm\n0,1,2,3,-70\n0,1,2,3,-70\n0,1,2,3,-71\n";
        let ms = parse_log(text.as_bytes(), Some(&AREA)).unwrap();
        assert_eq!(ms.len(), 2);
        assert_eq!(ms[1].rss_dbm, -71.0);
    }
}
