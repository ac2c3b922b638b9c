//! The routing stage's errors: what a caller can act on (a node off the map, a method that needs
//! weights, a setting out of range, a bad targets or TSPLIB file) as variants, each `Display`
//! naming the node, the setting or the line.

use std::path::PathBuf;

use ckmfly_types::file::FileError;

/// Why a mission, a tour or a routing input was refused.
#[derive(Debug, thiserror::Error)]
pub enum RouteError {
    /// A file could not be read.
    #[error(transparent)]
    File(#[from] FileError),
    /// A targets file that does not parse.
    #[error("{path}: {problem}")]
    Targets {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        problem: TargetsProblem,
    },
    /// A TSPLIB file that does not parse.
    #[error("{path}: {problem}")]
    Tsplib {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        problem: TsplibProblem,
    },
    /// A distance matrix of the wrong size.
    #[error("distance matrix has {entries} entries, {nodes} nodes need {}", nodes * nodes)]
    MatrixSize {
        /// Entries given.
        entries: usize,
        /// Nodes.
        nodes: usize,
    },
    /// A distance that is negative or not finite.
    #[error("distance {from} → {to} is {value}")]
    BadDistance {
        /// From node.
        from: usize,
        /// To node.
        to: usize,
        /// The value.
        value: f64,
    },
    /// A node off the map.
    #[error("{node} at ({:.1}, {:.1}) m lies off the map", at_m[0], at_m[1])]
    OffMap {
        /// The node ("the depot", "target 3", "UAV 2's start").
        node: String,
        /// Where it is (m).
        at_m: [f64; 2],
    },
    /// A node on a no-fly cell.
    #[error("{node} at ({:.1}, {:.1}) m is in a no-fly cell", at_m[0], at_m[1])]
    NoFlyNode {
        /// The node.
        node: String,
        /// Where it is (m).
        at_m: [f64; 2],
    },
    /// Two nodes no clear path joins.
    #[error("no clear path from {from} to {to}")]
    NoPath {
        /// One end.
        from: String,
        /// The other.
        to: String,
    },
    /// No random draw of points gave a connected graph.
    #[error("the map has no room for {count} points 16 m apart joined by clear paths")]
    NoRoom {
        /// Points asked for.
        count: usize,
    },
    /// Nothing to route.
    #[error("no UAV start given")]
    NoStart,
    /// Nothing to tour.
    #[error("no nodes to tour")]
    NoNodes,
    /// No tour meets the P0 length budget.
    #[error("no tour within the length budget")]
    NoTourInBudget,
    /// The method needs GAT weights and none were handed in.
    #[error("this method needs GAT weights (train with `ckmfly train-route`)")]
    NeedsGat,
    /// The learned ordering failed (loading or running the network).
    #[error("the learned ordering: {0}")]
    Learned(String),
    /// Too many nodes for the exact solver.
    #[error("the exact solver takes at most {max} targets, this graph has {targets}")]
    TooManyForExact {
        /// The most it takes.
        max: usize,
        /// Targets given.
        targets: usize,
    },
    /// A scenario-P0 rule or input out of range (`ckmfly-fronts`).
    #[error("scenario P0: {0}")]
    Scenario(&'static str),
    /// A setting out of range (named, with its value).
    #[error("{name} = {value}: {rule}")]
    Setting {
        /// The setting.
        name: &'static str,
        /// Its value.
        value: f64,
        /// The range it must lie in.
        rule: &'static str,
    },
    /// Where in a mission an error arose: UAV `uav` (1-based).
    #[error("UAV {uav}'s {targets} targets: {source}")]
    Uav {
        /// The UAV (1-based).
        uav: usize,
        /// Its targets.
        targets: usize,
        /// What went wrong.
        source: Box<RouteError>,
    },
}

impl RouteError {
    /// This error, said to have arisen for UAV `uav` (1-based) and its `targets`.
    pub fn for_uav(self, uav: usize, targets: usize) -> Self {
        RouteError::Uav {
            uav,
            targets,
            source: Box::new(self),
        }
    }

    /// The innermost error, past the UAV it arose for.
    pub fn root(&self) -> &RouteError {
        match self {
            RouteError::Uav { source, .. } => source.root(),
            other => other,
        }
    }
}

/// What is wrong with a targets file (CSV with an `x_m,y_m` header, or a JSON array).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TargetsProblem {
    /// No targets at all.
    #[error("holds no targets")]
    Empty,
    /// CSV that does not read.
    #[error("malformed CSV: {0}")]
    Csv(String),
    /// The header lacks a column.
    #[error("the header has no `{column}` column (found {found:?})")]
    NoColumn {
        /// The column.
        column: &'static str,
        /// The header's columns.
        found: Vec<String>,
    },
    /// JSON that does not read, or is not an array.
    #[error("{0}")]
    Json(String),
    /// An entry without a number where one is needed.
    #[error("{at}: `{field}` is missing or not a number ({raw:?})")]
    NotANumber {
        /// "line 4", "entry 2".
        at: String,
        /// The field.
        field: &'static str,
        /// What was there.
        raw: String,
    },
    /// A position out of range.
    #[error("{at}: {field} = {value} is not a finite position within ±10,000 km")]
    OutOfRange {
        /// "line 4", "entry 2".
        at: String,
        /// The field.
        field: &'static str,
        /// The value.
        value: f64,
    },
}

/// What is wrong with TSPLIB text.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TsplibProblem {
    /// A line that does not read.
    #[error("line {line}: {what}")]
    Syntax {
        /// 1-based line.
        line: usize,
        /// What is wrong.
        what: String,
    },
    /// A keyword value this reader does not take.
    #[error("line {line}: {key} {value} is not supported ({supported})")]
    Unsupported {
        /// 1-based line.
        line: usize,
        /// The keyword.
        key: &'static str,
        /// Its value.
        value: String,
        /// What is.
        supported: &'static str,
    },
    /// A part the instance needs is missing or short.
    #[error("{0}")]
    Incomplete(String),
    /// An EXPLICIT matrix that is not symmetric.
    #[error("the matrix is not symmetric at ({row}, {col})")]
    Asymmetric {
        /// 1-based row.
        row: usize,
        /// 1-based column.
        col: usize,
    },
}
