//! TSPLIB instances in (TYPE TSP; EDGE_WEIGHT_TYPE EUC_2D, or EXPLICIT with EDGE_WEIGHT_FORMAT
//! FULL_MATRIX) and `.tour` files out, so the solvers can be checked against published
//! instances and other solvers. EUC_2D distances are TSPLIB's nint(√(dx² + dy²)).

use std::path::Path;

use ckmfly_types::file;

use crate::error::{RouteError, TsplibProblem};
use crate::graph::MissionGraph;

/// A parsed instance.
#[derive(Debug, Clone, PartialEq)]
pub struct TsplibInstance {
    /// NAME.
    pub name: String,
    /// COMMENT lines, joined.
    pub comment: String,
    /// Node coordinates (EUC_2D), or none (EXPLICIT).
    pub coords: Vec<[f64; 2]>,
    /// Distances, row-major DIMENSION × DIMENSION.
    pub dist: Vec<f64>,
}

impl TsplibInstance {
    /// Nodes.
    pub fn dimension(&self) -> usize {
        self.coords
            .len()
            .max((self.dist.len() as f64).sqrt() as usize)
    }

    /// The routing graph (node i = TSPLIB node i + 1). EXPLICIT instances get their nodes placed
    /// on a circle, for the learned solver's coordinate features only.
    pub fn graph(&self) -> Result<MissionGraph, RouteError> {
        let n = self.dimension();
        let points = if self.coords.len() == n {
            self.coords.clone()
        } else {
            (0..n)
                .map(|i| {
                    let t = i as f64 / n as f64 * std::f64::consts::TAU;
                    [t.cos(), t.sin()]
                })
                .collect()
        };
        MissionGraph::from_distances(points, self.dist.clone())
    }
}

/// Reads a `.tsp` file.
pub fn read_tsp(path: &Path) -> Result<TsplibInstance, RouteError> {
    let text = file::read_to_string(path)?;
    parse_tsp(&text).map_err(|problem| RouteError::Tsplib {
        path: path.to_path_buf(),
        problem,
    })
}

fn syntax(line: usize, what: String) -> TsplibProblem {
    TsplibProblem::Syntax { line, what }
}

fn incomplete(what: String) -> TsplibProblem {
    TsplibProblem::Incomplete(what)
}

/// Parses TSPLIB text; errors name the line.
pub fn parse_tsp(text: &str) -> Result<TsplibInstance, TsplibProblem> {
    let mut name = String::new();
    let mut comment = Vec::new();
    let mut dimension = None::<usize>;
    let mut weight_type = None::<String>;
    let mut weight_format = None::<String>;
    let mut lines = text.lines().enumerate().peekable();
    let mut coords: Vec<Option<[f64; 2]>> = Vec::new();
    let mut explicit: Vec<f64> = Vec::new();
    while let Some((index, raw)) = lines.next() {
        let line_no = index + 1;
        let line = raw.trim();
        if line.is_empty() {
            continue;
        }
        if line == "EOF" {
            break;
        }
        if let Some((key, value)) = line.split_once(':') {
            let (key, value) = (key.trim(), value.trim());
            match key {
                "NAME" => name = value.to_string(),
                "COMMENT" => comment.push(value.to_string()),
                "TYPE" => {
                    if value != "TSP" {
                        return Err(TsplibProblem::Unsupported {
                            line: line_no,
                            key: "TYPE",
                            value: value.to_string(),
                            supported: "only TSP",
                        });
                    }
                }
                "DIMENSION" => {
                    let d: usize = value
                        .parse()
                        .map_err(|e| syntax(line_no, format!("DIMENSION {value:?}: {e}")))?;
                    if !(3..=100_000).contains(&d) {
                        let what = format!("DIMENSION {d} out of range (3..=100000)");
                        return Err(syntax(line_no, what));
                    }
                    dimension = Some(d);
                }
                "EDGE_WEIGHT_TYPE" => {
                    if value != "EUC_2D" && value != "EXPLICIT" {
                        return Err(TsplibProblem::Unsupported {
                            line: line_no,
                            key: "EDGE_WEIGHT_TYPE",
                            value: value.to_string(),
                            supported: "EUC_2D, EXPLICIT",
                        });
                    }
                    weight_type = Some(value.to_string());
                }
                "EDGE_WEIGHT_FORMAT" => {
                    if value != "FULL_MATRIX" {
                        return Err(TsplibProblem::Unsupported {
                            line: line_no,
                            key: "EDGE_WEIGHT_FORMAT",
                            value: value.to_string(),
                            supported: "FULL_MATRIX",
                        });
                    }
                    weight_format = Some(value.to_string());
                }
                "DISPLAY_DATA_TYPE" | "NODE_COORD_TYPE" => {}
                other => return Err(syntax(line_no, format!("unknown keyword {other}"))),
            }
            continue;
        }
        let n = dimension.ok_or_else(|| syntax(line_no, "section before DIMENSION".into()))?;
        match line {
            "NODE_COORD_SECTION" => coords = read_node_coords(&mut lines, n)?,
            "EDGE_WEIGHT_SECTION" => explicit = read_edge_weights(&mut lines, n)?,
            other => return Err(syntax(line_no, format!("unexpected {other:?}"))),
        }
    }
    let n = dimension.ok_or_else(|| incomplete("no DIMENSION".into()))?;
    let dist = distances(
        n,
        weight_type.as_deref(),
        weight_format.as_deref(),
        &coords,
        explicit,
    )?;
    Ok(TsplibInstance {
        name,
        comment: comment.join(" "),
        coords: coords.into_iter().flatten().collect(),
        dist,
    })
}

/// The `n` lines of a NODE_COORD_SECTION: each node once, its id in 1..=n.
fn read_node_coords<'a>(
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    n: usize,
) -> Result<Vec<Option<[f64; 2]>>, TsplibProblem> {
    let mut coords = vec![None; n];
    for _ in 0..n {
        let (index, raw) = lines
            .next()
            .ok_or_else(|| incomplete(format!("NODE_COORD_SECTION ends early ({n} nodes)")))?;
        let line_no = index + 1;
        let fields: Vec<&str> = raw.split_whitespace().collect();
        let [id, x, y] = fields[..] else {
            return Err(syntax(line_no, format!("expected `id x y`, found {raw:?}")));
        };
        let id: usize = id
            .parse()
            .map_err(|e| syntax(line_no, format!("node id {id:?}: {e}")))?;
        let parse = |v: &str| -> Result<f64, TsplibProblem> {
            let v: f64 = v
                .parse()
                .map_err(|e| syntax(line_no, format!("coordinate {v:?}: {e}")))?;
            if !v.is_finite() {
                return Err(syntax(line_no, format!("coordinate {v} is not finite")));
            }
            Ok(v)
        };
        let slot = coords
            .get_mut(id.wrapping_sub(1))
            .ok_or_else(|| syntax(line_no, format!("node id {id} not in 1..={n}")))?;
        if slot.is_some() {
            return Err(syntax(line_no, format!("node {id} given twice")));
        }
        *slot = Some([parse(x)?, parse(y)?]);
    }
    Ok(coords)
}

/// An EDGE_WEIGHT_SECTION of a FULL_MATRIX: n² finite weights ≥ 0, over as many lines as
/// they take.
fn read_edge_weights<'a>(
    lines: &mut impl Iterator<Item = (usize, &'a str)>,
    n: usize,
) -> Result<Vec<f64>, TsplibProblem> {
    let mut explicit = Vec::new();
    while explicit.len() < n * n {
        let (index, raw) = lines.next().ok_or_else(|| {
            incomplete(format!(
                "EDGE_WEIGHT_SECTION ends early ({} of {} values)",
                explicit.len(),
                n * n
            ))
        })?;
        for v in raw.split_whitespace() {
            let w: f64 = v
                .parse()
                .map_err(|e| syntax(index + 1, format!("weight {v:?}: {e}")))?;
            if !w.is_finite() || w < 0.0 {
                return Err(syntax(
                    index + 1,
                    format!("weight {w} must be finite and ≥ 0"),
                ));
            }
            explicit.push(w);
        }
    }
    if explicit.len() != n * n {
        return Err(incomplete(format!(
            "EDGE_WEIGHT_SECTION holds {} values, FULL_MATRIX needs {}",
            explicit.len(),
            n * n
        )));
    }
    Ok(explicit)
}

/// The distance matrix: EUC_2D rounded as TSPLIB's nint, or the symmetric explicit matrix.
fn distances(
    n: usize,
    weight_type: Option<&str>,
    weight_format: Option<&str>,
    coords: &[Option<[f64; 2]>],
    explicit: Vec<f64>,
) -> Result<Vec<f64>, TsplibProblem> {
    Ok(match weight_type {
        Some("EUC_2D") => {
            if coords.len() != n || coords.iter().any(Option::is_none) {
                let what = format!("EUC_2D needs a NODE_COORD_SECTION with all {n} nodes");
                return Err(incomplete(what));
            }
            let c: Vec<[f64; 2]> = coords.iter().flatten().copied().collect();
            (0..n * n)
                .map(|k| {
                    let (a, b) = (c[k / n], c[k % n]);
                    ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
                        .sqrt()
                        .round()
                })
                .collect()
        }
        Some(_) => {
            if weight_format.is_none() || explicit.len() != n * n {
                return Err(incomplete(
                    "EXPLICIT needs EDGE_WEIGHT_FORMAT FULL_MATRIX and an EDGE_WEIGHT_SECTION"
                        .into(),
                ));
            }
            for i in 0..n {
                for j in 0..i {
                    if explicit[i * n + j] != explicit[j * n + i] {
                        let (row, col) = (i + 1, j + 1);
                        return Err(TsplibProblem::Asymmetric { row, col });
                    }
                }
            }
            explicit
        }
        None => return Err(incomplete("no EDGE_WEIGHT_TYPE".into())),
    })
}

/// A TSPLIB `.tour` file of the cyclic `tour` (0-based node indices, written 1-based).
pub fn tour_text(name: &str, comment: &str, tour: &[usize]) -> String {
    let mut out = format!(
        "NAME : {name}\nCOMMENT : {comment}\nTYPE : TOUR\nDIMENSION : {}\nTOUR_SECTION\n",
        tour.len()
    );
    for v in tour {
        out.push_str(&format!("{}\n", v + 1));
    }
    out.push_str("-1\nEOF\n");
    out
}

/// Parses a `.tour` file back into 0-based indices.
pub fn parse_tour(text: &str) -> Result<Vec<usize>, TsplibProblem> {
    let mut in_section = false;
    let mut tour = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        let line = raw.trim();
        if !in_section {
            in_section = line == "TOUR_SECTION";
            continue;
        }
        for v in line.split_whitespace() {
            let id: i64 = v
                .parse()
                .map_err(|e| syntax(index + 1, format!("node {v:?}: {e}")))?;
            if id == -1 {
                return Ok(tour);
            }
            if id < 1 {
                return Err(syntax(index + 1, format!("node {id} < 1")));
            }
            tour.push(id as usize - 1);
        }
    }
    Err(incomplete("no TOUR_SECTION ending in -1".into()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::objective::{Objective, TourCost};

    const SQUARE: &str = "NAME : square5\nCOMMENT : hand-written\nTYPE : TSP\nDIMENSION : 5\n\
EDGE_WEIGHT_TYPE : EUC_2D\nNODE_COORD_SECTION\n1 0 0\n2 10 0\n3 10 10\n4 0 10\n5 5 -3.2\nEOF\n";

    #[test]
    fn hand_written_instance_round_trips_through_a_tour() {
        let inst = parse_tsp(SQUARE).unwrap();
        assert_eq!(inst.dimension(), 5);
        // nint(√(25 + 10.24)) = nint(5.94) = 6.
        assert_eq!(inst.dist[4], 6.0);
        let graph = inst.graph().unwrap();
        let cost = TourCost::new(&graph, Objective::Distance);
        let tour = vec![0, 4, 1, 2, 3];
        assert_eq!(cost.value(&tour), 6.0 + 6.0 + 10.0 + 10.0 + 10.0);
        let text = tour_text("square5", "length 42", &tour);
        assert!(text.contains("TOUR_SECTION\n1\n5\n2\n3\n4\n-1\nEOF"));
        assert_eq!(parse_tour(&text).unwrap(), tour);
    }

    #[test]
    fn explicit_full_matrix() {
        let text = "NAME: m\nTYPE: TSP\nDIMENSION: 3\nEDGE_WEIGHT_TYPE: EXPLICIT\n\
EDGE_WEIGHT_FORMAT: FULL_MATRIX\nEDGE_WEIGHT_SECTION\n0 1 2\n1 0\n3\n2 3 0\nEOF\n";
        let inst = parse_tsp(text).unwrap();
        assert_eq!(inst.dist, vec![0.0, 1.0, 2.0, 1.0, 0.0, 3.0, 2.0, 3.0, 0.0]);
        let bad = text.replace("2 3 0", "5 3 0");
        assert_eq!(
            parse_tsp(&bad).unwrap_err(),
            TsplibProblem::Asymmetric { row: 3, col: 1 }
        );
    }

    #[test]
    fn errors_name_the_line() {
        let bad = SQUARE.replace("3 10 10", "3 10 ten");
        let err = parse_tsp(&bad).unwrap_err();
        assert!(
            matches!(&err, TsplibProblem::Syntax { line: 9, what } if what.contains("ten")),
            "{err}"
        );
        let bad = SQUARE.replace("EUC_2D", "GEO");
        assert!(matches!(
            parse_tsp(&bad).unwrap_err(),
            TsplibProblem::Unsupported { line: 5, key: "EDGE_WEIGHT_TYPE", value, .. } if value == "GEO"
        ));
        let bad = SQUARE.replace("5 5 -3.2", "2 5 -3.2");
        assert!(matches!(
            parse_tsp(&bad).unwrap_err(),
            TsplibProblem::Syntax { line: 11, what } if what.contains("twice")
        ));
    }

    #[test]
    fn published_instance_and_its_size() {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("../tests/fixtures/tsplib/berlin52.tsp");
        let inst = read_tsp(&path).unwrap();
        assert_eq!(inst.dimension(), 52);
        assert!(inst.comment.contains("7542"));
        // Nodes 1 (565, 575) and 2 (25, 185): nint(666.1) = 666.
        assert_eq!(inst.dist[1], 666.0);
    }
}
