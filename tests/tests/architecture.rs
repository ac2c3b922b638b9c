//! The architecture, checked: the arrows between the workspace's crates and the heavy libraries
//! only some of them may link, read from `cargo metadata` (the resolved graph Cargo builds).
//! `docs/ARCHITECTURE.md` states the same rules in words; a rule changed here is changed there.

use std::collections::{BTreeMap, BTreeSet};
use std::process::Command;

/// The stages, bottom first. A crate may depend only on crates of earlier stages; crates of one
/// stage never depend on each other.
const STAGES: &[&[&str]] = &[
    &["ckmfly-shared"],
    &["ckmfly-firmware", "ckmfly-types"],
    &["ckmfly-hil"],
    &["ckmfly-scenes", "ckmfly-radio"],
    &["ckmfly-report"],
    &["ckmfly-nn"],
    &["ckmfly-ckm", "ckmfly-route"],
    &["ckmfly-package", "ckmfly-gat"],
    &["ckmfly-sac"],
    &["ckmfly-mission"],
    &["ckmfly-eval"],
    &["ckmfly-cli"],
];

/// Crates that must not link a library, directly or through any dependency, and why.
const MUST_NOT_LINK: &[(&str, &str, &str)] = &[
    ("ckmfly-shared", "std-only", "the package schema is no_std"),
    (
        "ckmfly-firmware",
        "burn",
        "the aircraft runs fixed-point code, not a framework",
    ),
    ("ckmfly-firmware", "rand", "flight code is deterministic"),
    (
        "ckmfly-firmware",
        "serde_json",
        "the aircraft reads postcard only",
    ),
    ("ckmfly-firmware", "clap", "no command line on board"),
    (
        "ckmfly-hil",
        "burn",
        "the plant and runner are the firmware's, not the trainer's",
    ),
    (
        "ckmfly-radio",
        "burn",
        "physics and maps need no learning framework",
    ),
    (
        "ckmfly-radio",
        "plotters",
        "figures are drawn above the radio stage",
    ),
    (
        "ckmfly-scenes",
        "burn",
        "the corpus generator is a leaf that builds in seconds",
    ),
    (
        "ckmfly-scenes",
        "ckmfly-hil",
        "the corpus generator is a leaf",
    ),
    (
        "ckmfly-report",
        "burn",
        "figures and statistics need no learning framework",
    ),
    (
        "ckmfly-types",
        "ckmfly-stage",
        "the types the stages meet at depend on no stage",
    ),
    (
        "ckmfly-radio",
        "ckmfly-hil",
        "the radio stage uses no flight crate (its RadioMap is ckmfly-types')",
    ),
    (
        "ckmfly-radio",
        "ckmfly-firmware",
        "the radio stage uses no flight crate",
    ),
    (
        "ckmfly-package",
        "ckmfly-route",
        "packaging takes a route (ckmfly-types), not the router",
    ),
    (
        "ckmfly-package",
        "burn",
        "packaging quantises and encodes; it links no learning framework",
    ),
    (
        "ckmfly-ckm",
        "ckmfly-report",
        "training writes its curve's data; the CLI draws it",
    ),
    (
        "ckmfly-route",
        "ckmfly-report",
        "training writes its curve's data; the CLI draws it",
    ),
    (
        "ckmfly-route",
        "burn",
        "the router links no learning framework (the GAT is ckmfly-gat, behind LearnedOrdering)",
    ),
    (
        "ckmfly-mission",
        "ckmfly-gat",
        "planning a mission runs no GAT: only the CLI's route commands and eval-route do",
    ),
    (
        "ckmfly-ckm",
        "plotters",
        "the completion stage links no plotting",
    ),
    (
        "ckmfly-route",
        "plotters",
        "the routing stage links no plotting",
    ),
];

/// Library names that stand for a group ("std-only": crates that need std).
fn in_group(group: &str, name: &str) -> bool {
    match group {
        "std-only" => ["serde_json", "clap", "burn", "plotters", "rand", "anyhow"].contains(&name),
        // Any of the workspace's stages (the no_std formats crate is not a stage).
        "ckmfly-stage" => name.starts_with("ckmfly-") && name != "ckmfly-shared",
        other => other == name,
    }
}

/// The normal (non-dev, non-build) dependency graph by package name.
type Graph = BTreeMap<String, BTreeSet<String>>;

fn workspace_graph() -> Graph {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1"])
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("cargo metadata runs");
    assert!(
        out.status.success(),
        "cargo metadata: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let meta: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: BTreeMap<&str, &str> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| (p["id"].as_str().unwrap(), p["name"].as_str().unwrap()))
        .collect();
    let mut graph = Graph::new();
    for node in meta["resolve"]["nodes"].as_array().unwrap() {
        let from = names[node["id"].as_str().unwrap()].to_owned();
        let deps = graph.entry(from).or_default();
        for dep in node["deps"].as_array().unwrap() {
            let normal = dep["dep_kinds"]
                .as_array()
                .unwrap()
                .iter()
                .any(|k| k["kind"].is_null());
            if normal {
                deps.insert(names[dep["pkg"].as_str().unwrap()].to_owned());
            }
        }
    }
    graph
}

fn closure(graph: &Graph, from: &str) -> BTreeSet<String> {
    let mut seen = BTreeSet::new();
    let mut stack = vec![from.to_owned()];
    while let Some(n) = stack.pop() {
        for d in graph.get(&n).into_iter().flatten() {
            if seen.insert(d.clone()) {
                stack.push(d.clone());
            }
        }
    }
    seen
}

/// Every rule the graph breaks, as a sentence.
fn violations(graph: &Graph) -> Vec<String> {
    let stage_of: BTreeMap<&str, usize> = STAGES
        .iter()
        .enumerate()
        .flat_map(|(i, s)| s.iter().map(move |c| (*c, i)))
        .collect();
    let mut out = Vec::new();
    for (from, deps) in graph {
        let Some(&mine) = stage_of.get(from.as_str()) else {
            continue;
        };
        for d in deps {
            if let Some(&theirs) = stage_of.get(d.as_str())
                && theirs >= mine
            {
                out.push(format!(
                    "{from} (stage {mine}) depends on {d} (stage {theirs}): arrows point down"
                ));
            }
        }
    }
    for (krate, lib, why) in MUST_NOT_LINK {
        if !graph.contains_key(*krate) {
            out.push(format!("{krate} is not in the workspace graph"));
            continue;
        }
        for linked in closure(graph, krate) {
            if in_group(lib, &linked) {
                out.push(format!("{krate} links {linked}: {why}"));
            }
        }
    }
    out
}

#[test]
fn the_workspace_keeps_its_arrows_and_its_heavy_libraries_where_they_belong() {
    let graph = workspace_graph();
    for stage in STAGES {
        for krate in *stage {
            assert!(graph.contains_key(*krate), "{krate} missing from the graph");
        }
    }
    let found = violations(&graph);
    assert!(
        found.is_empty(),
        "architecture rules broken:\n{}",
        found.join("\n")
    );
}

#[test]
fn the_check_fails_when_a_forbidden_edge_is_added() {
    let mut graph = workspace_graph();
    // radio (stage 3) reaching up to the CKM stage, and the firmware linking burn.
    graph
        .get_mut("ckmfly-radio")
        .unwrap()
        .insert("ckmfly-ckm".into());
    graph
        .get_mut("ckmfly-firmware")
        .unwrap()
        .insert("burn".into());
    let found = violations(&graph);
    assert!(
        found
            .iter()
            .any(|v| v.starts_with("ckmfly-radio (stage 3) depends on ckmfly-ckm")),
        "{found:?}"
    );
    assert!(
        found
            .iter()
            .any(|v| v.starts_with("ckmfly-firmware links burn")),
        "{found:?}"
    );
    // radio now reaches burn through ckm, and the rule says so too.
    assert!(
        found
            .iter()
            .any(|v| v.starts_with("ckmfly-radio links burn")),
        "{found:?}"
    );
    // The radio stage reaching the HIL again, packaging the router: the meaning rules.
    let mut flight = workspace_graph();
    flight
        .get_mut("ckmfly-radio")
        .unwrap()
        .insert("ckmfly-hil".into());
    flight
        .get_mut("ckmfly-package")
        .unwrap()
        .insert("ckmfly-route".into());
    // The router reaching its learned backend directly again: burn comes back with it.
    flight
        .get_mut("ckmfly-route")
        .unwrap()
        .insert("ckmfly-gat".into());
    let found = violations(&flight);
    for rule in [
        "ckmfly-radio links ckmfly-hil",
        "ckmfly-package links ckmfly-route",
        "ckmfly-route (stage 6) depends on ckmfly-gat",
        "ckmfly-route links burn",
        "ckmfly-package links burn",
    ] {
        assert!(
            found.iter().any(|v| v.starts_with(rule)),
            "{rule}: {found:?}"
        );
    }
    // A crate of the same stage is a forbidden edge as well.
    let mut sideways = workspace_graph();
    sideways
        .get_mut("ckmfly-ckm")
        .unwrap()
        .insert("ckmfly-route".into());
    assert!(
        violations(&sideways)
            .iter()
            .any(|v| v.contains("ckmfly-ckm (stage 6) depends on ckmfly-route (stage 6)")),
        "same-stage edges are refused"
    );
}
