//! Inspection targets: drawn on a map for missions, or read from a file: CSV with a header naming `x_m` and `y_m` columns (other
//! columns ignored), or JSON, either `[[x, y], …]` or `[{"x_m": x, "y_m": y}, …]`. Positions in
//! metres in the CKM's frame. Errors name the file, the line (CSV) or entry (JSON) and the field.

use std::path::Path;

use ckmfly_radio::map::RadioMap;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::error::{RouteError, TargetsProblem};

/// Centre of the free cell nearest to (x, y) m.
pub fn nearest_free(map: &RadioMap, x_m: f64, y_m: f64) -> [f64; 2] {
    let cell = map.grid.cell_x_mm() as f64 / 1000.0;
    let mut best = ([x_m, y_m], f64::INFINITY);
    for r in 0..map.rows() {
        for c in 0..map.cols() {
            if map.at(r, c).is_finite() {
                let p = [(c as f64 + 0.5) * cell, (r as f64 + 0.5) * cell];
                let d = (p[0] - x_m).powi(2) + (p[1] - y_m).powi(2);
                if d < best.1 {
                    best = (p, d);
                }
            }
        }
    }
    best.0
}

/// Targets at free cell centres, at least 40 m apart and 24 m from the edges.
pub fn draw_targets(map: &RadioMap, count: usize, seed: u64) -> Vec<[f64; 2]> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let cell = map.grid.cell_x_mm() as f64 / 1000.0;
    let mut out: Vec<[f64; 2]> = Vec::new();
    for _ in 0..100_000 {
        if out.len() == count {
            break;
        }
        let (r, c) = (
            rng.random_range(3..map.rows() - 3),
            rng.random_range(3..map.cols() - 3),
        );
        if !map.at(r, c).is_finite() {
            continue;
        }
        let p = [(c as f64 + 0.5) * cell, (r as f64 + 0.5) * cell];
        if out
            .iter()
            .all(|q| ((p[0] - q[0]).powi(2) + (p[1] - q[1]).powi(2)).sqrt() >= 40.0)
        {
            out.push(p);
        }
    }
    out
}

/// Reads targets from `path` (JSON when it ends in `.json`, CSV otherwise).
pub fn read_targets(path: &Path) -> Result<Vec<[f64; 2]>, RouteError> {
    Ok(read_targets_located(path)?
        .into_iter()
        .map(|(p, _)| p)
        .collect())
}

/// [`read_targets`], each target with where it is in the file, as a user would look for it:
/// "line 14 of targets.csv" (the file's own line, header and comments counted) or "entry 3 of
/// targets.json" (from 0, as the JSON errors count).
pub fn read_targets_located(path: &Path) -> Result<Vec<([f64; 2], String)>, RouteError> {
    let text = ckmfly_types::file::read_to_string(path)?;
    let in_file = |problem| RouteError::Targets {
        path: path.to_path_buf(),
        problem,
    };
    let is_json = path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("json"));
    let located: Vec<([f64; 2], String)> = if is_json {
        parse_json(&text)
            .map_err(in_file)?
            .into_iter()
            .enumerate()
            .map(|(i, p)| (p, format!("entry {i} of {}", path.display())))
            .collect()
    } else {
        parse_csv_lines(&text)
            .map_err(in_file)?
            .into_iter()
            .map(|(p, line)| (p, format!("line {line} of {}", path.display())))
            .collect()
    };
    if located.is_empty() {
        return Err(in_file(TargetsProblem::Empty));
    }
    Ok(located)
}

fn checked(value: f64, field: &'static str, at: &str) -> Result<f64, TargetsProblem> {
    if !value.is_finite() || value.abs() > 1.0e7 {
        return Err(TargetsProblem::OutOfRange {
            at: at.to_string(),
            field,
            value,
        });
    }
    Ok(value)
}

/// Parses CSV text with an `x_m,y_m` header.
pub fn parse_csv(text: &str) -> Result<Vec<[f64; 2]>, TargetsProblem> {
    Ok(parse_csv_lines(text)?.into_iter().map(|(p, _)| p).collect())
}

/// [`parse_csv`], each target with its 1-based line in the text.
pub fn parse_csv_lines(text: &str) -> Result<Vec<([f64; 2], usize)>, TargetsProblem> {
    let mut reader = csv::ReaderBuilder::new()
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(text.as_bytes());
    let csv_error = |e: csv::Error| TargetsProblem::Csv(e.to_string());
    let header = reader.headers().map_err(csv_error)?.clone();
    let column = |column: &'static str| {
        header
            .iter()
            .position(|h| h == column)
            .ok_or_else(|| TargetsProblem::NoColumn {
                column,
                found: header.iter().map(str::to_string).collect(),
            })
    };
    let (x, y) = (column("x_m")?, column("y_m")?);
    let mut out = Vec::new();
    for record in reader.records() {
        let record = record.map_err(csv_error)?;
        let line = record
            .position()
            .map_or(0, |p| file_line(text, p.byte() as usize));
        let at = format!("line {line}");
        let field = |k: usize, field: &'static str| -> Result<f64, TargetsProblem> {
            let raw = record.get(k).unwrap_or_default();
            let v: f64 = raw.parse().map_err(|_| TargetsProblem::NotANumber {
                at: at.clone(),
                field,
                raw: raw.to_string(),
            })?;
            checked(v, field, &at)
        };
        out.push(([field(x, "x_m")?, field(y, "y_m")?], line));
    }
    Ok(out)
}

/// 1-based line of the record the csv reader says starts at `byte`: its position counts from
/// the end of the previous record, so the blank and comment lines it skipped come first.
fn file_line(text: &str, byte: usize) -> usize {
    let bytes = text.as_bytes();
    let mut at = byte.min(bytes.len());
    loop {
        while at < bytes.len() && (bytes[at] == b'\n' || bytes[at] == b'\r') {
            at += 1;
        }
        if at < bytes.len() && bytes[at] == b'#' {
            while at < bytes.len() && bytes[at] != b'\n' {
                at += 1;
            }
        } else {
            break;
        }
    }
    bytes[..at].iter().filter(|b| **b == b'\n').count() + 1
}

/// Parses JSON targets.
pub fn parse_json(text: &str) -> Result<Vec<[f64; 2]>, TargetsProblem> {
    let value: serde_json::Value = serde_json::from_str(text)
        .map_err(|e| TargetsProblem::Json(format!("not valid JSON: {e}")))?;
    let entries = value
        .as_array()
        .ok_or_else(|| TargetsProblem::Json("expected a JSON array of targets".into()))?;
    entries
        .iter()
        .enumerate()
        .map(|(i, entry)| {
            let at = format!("entry {i}");
            let get = |field: &'static str, k: usize| -> Result<f64, TargetsProblem> {
                let v = match entry {
                    serde_json::Value::Array(a) if a.len() == 2 => a[k].as_f64(),
                    serde_json::Value::Object(o) => o.get(field).and_then(|v| v.as_f64()),
                    _ => {
                        return Err(TargetsProblem::Json(format!(
                            "{at}: expected [x, y] or {{\"x_m\": …, \"y_m\": …}}"
                        )));
                    }
                };
                let v = v.ok_or_else(|| TargetsProblem::NotANumber {
                    at: at.clone(),
                    field,
                    raw: entry.to_string(),
                })?;
                checked(v, field, &at)
            };
            Ok([get("x_m", 0)?, get("y_m", 1)?])
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_and_json_forms() {
        let csv = "id,x_m,y_m\n1, 10.5, 20\n# a comment\n2,30,40\n";
        assert_eq!(parse_csv(csv).unwrap(), vec![[10.5, 20.0], [30.0, 40.0]]);
        // Each target's own line in the file: the header is line 1, the comment line 3.
        assert_eq!(
            parse_csv_lines(csv).unwrap(),
            vec![([10.5, 20.0], 2), ([30.0, 40.0], 4)]
        );
        assert_eq!(
            parse_json("[[1, 2], [3.5, 4]]").unwrap(),
            vec![[1.0, 2.0], [3.5, 4.0]]
        );
        assert_eq!(
            parse_json(r#"[{"x_m": 1, "y_m": 2}]"#).unwrap(),
            vec![[1.0, 2.0]]
        );
    }

    #[test]
    fn errors_name_line_and_field() {
        let not_a_number = |err: TargetsProblem, line: &str| {
            assert!(
                matches!(&err, TargetsProblem::NotANumber { at, field: "y_m", raw } if at == line && raw == "abc"),
                "{err}"
            );
        };
        not_a_number(parse_csv("x_m,y_m\n1,2\n\n3,abc\n").unwrap_err(), "line 4");
        // Comment and blank lines count: the line is the file's own.
        let commented = "x_m,y_m\n# note\n\n1,2\n# more\n3,abc\n";
        not_a_number(parse_csv(commented).unwrap_err(), "line 6");
        not_a_number(
            parse_csv("x_m,y_m\r\n1,2\r\n\r\n3,abc\r\n").unwrap_err(),
            "line 4",
        );
        let err = parse_csv("x,y\n1,2\n").unwrap_err();
        assert!(
            matches!(&err, TargetsProblem::NoColumn { column: "x_m", found } if found == &["x", "y"]),
            "{err}"
        );
        let err = parse_json(r#"[[1, 2], {"x_m": 1}]"#).unwrap_err();
        assert!(
            matches!(&err, TargetsProblem::NotANumber { at, field: "y_m", .. } if at == "entry 1"),
            "{err}"
        );
        let err = parse_csv("x_m,y_m\n1e300,2\n").unwrap_err();
        assert!(
            matches!(&err, TargetsProblem::OutOfRange { at, field: "x_m", .. } if at == "line 2"),
            "{err}"
        );
    }
}
