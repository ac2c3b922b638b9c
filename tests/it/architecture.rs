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
    &[
        "ckmfly-package",
        "ckmfly-operator",
        "ckmfly-fronts",
        "ckmfly-gat",
        "ckmfly-unet",
    ],
    &["ckmfly-sac"],
    &["ckmfly-mission"],
    &["ckmfly-eval", "ckmfly-eval-maps"],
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
        "ckmfly-types",
        "anyhow",
        "the leaf the stages meet at returns typed errors (MapFileError, NpyProblem)",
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
        "ckmfly-ckm",
        "burn",
        "the completion stage links no learning framework (the networks are ckmfly-unet, behind CompletionNetworks)",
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
    (
        "ckmfly-fronts",
        "burn",
        "the front planner links no learning framework",
    ),
    (
        "ckmfly-fronts",
        "plotters",
        "the front planner links no plotting",
    ),
    (
        "ckmfly-operator",
        "burn",
        "operator files are made from a package, with no learning framework",
    ),
    (
        "ckmfly-operator",
        "ckmfly-route",
        "operator files are made from a package, not by planning",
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

/// The standard output of `cargo args…`, run at the workspace root (the cargo running the
/// tests, when it says which).
fn cargo(args: &[&str]) -> Vec<u8> {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(args)
        .current_dir(crate::repo::root())
        .output()
        .unwrap_or_else(|e| panic!("cargo {args:?} runs: {e}"));
    assert!(
        out.status.success(),
        "cargo {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out.stdout
}

fn workspace_graph() -> Graph {
    let meta: serde_json::Value =
        serde_json::from_slice(&cargo(&["metadata", "--format-version", "1"])).unwrap();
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
    // radio (stage 3) reaching up to the CKM's networks, and the firmware linking burn.
    graph
        .get_mut("ckmfly-radio")
        .unwrap()
        .insert("ckmfly-unet".into());
    graph
        .get_mut("ckmfly-firmware")
        .unwrap()
        .insert("burn".into());
    let found = violations(&graph);
    assert!(
        found
            .iter()
            .any(|v| v.starts_with("ckmfly-radio (stage 3) depends on ckmfly-unet")),
        "{found:?}"
    );
    assert!(
        found
            .iter()
            .any(|v| v.starts_with("ckmfly-firmware links burn")),
        "{found:?}"
    );
    // radio now reaches burn through the networks, and the rule says so too.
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
    // The completion stage reaching its networks directly again, likewise.
    flight
        .get_mut("ckmfly-ckm")
        .unwrap()
        .insert("ckmfly-unet".into());
    let found = violations(&flight);
    for rule in [
        "ckmfly-radio links ckmfly-hil",
        "ckmfly-package links ckmfly-route",
        "ckmfly-route (stage 6) depends on ckmfly-gat",
        "ckmfly-route links burn",
        "ckmfly-package links burn",
        "ckmfly-ckm (stage 6) depends on ckmfly-unet",
        "ckmfly-ckm links burn",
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

/// Each workspace crate's declared dependencies (name as the code spells it, and the kind) with
/// the Rust sources of the crate (its folder, nested crates excluded).
struct Declared {
    package: String,
    /// The crate's folder.
    dir: std::path::PathBuf,
    dependencies: Vec<(String, String)>,
    sources: String,
}

fn declared() -> Vec<Declared> {
    let meta: serde_json::Value =
        serde_json::from_slice(&cargo(&["metadata", "--no-deps", "--format-version", "1"]))
            .unwrap();
    meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| {
            let manifest = std::path::Path::new(p["manifest_path"].as_str().unwrap());
            let dir = manifest.parent().unwrap().to_path_buf();
            let mut files = Vec::new();
            collect_sources(&dir, true, &mut files);
            let sources = files
                .iter()
                .map(|f| std::fs::read_to_string(f).unwrap())
                .collect::<Vec<_>>()
                .join("\n");
            Declared {
                package: p["name"].as_str().unwrap().to_owned(),
                dir,
                dependencies: p["dependencies"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|d| {
                        let name = d["rename"].as_str().or(d["name"].as_str()).unwrap();
                        let kind = d["kind"].as_str().unwrap_or("normal");
                        (name.replace('-', "_"), kind.to_owned())
                    })
                    .collect(),
                sources,
            }
        })
        .collect()
}

/// Whether `ident` occurs in `text` as a whole identifier.
fn mentions(text: &str, ident: &str) -> bool {
    let word = |c: char| c.is_alphanumeric() || c == '_';
    text.match_indices(ident)
        .any(|(at, _)| !text[..at].ends_with(word) && !text[at + ident.len()..].starts_with(word))
}

/// Dependencies no source of their crate names, as sentences.
fn unused(crates: &[Declared]) -> Vec<String> {
    crates
        .iter()
        .flat_map(|c| {
            c.dependencies
                .iter()
                .filter(|(name, _)| !mentions(&c.sources, name))
                .map(|(name, kind)| {
                    format!("{} declares {kind} dependency {name}, unused", c.package)
                })
        })
        .collect()
}

/// A `cargo machete`-style check: every dependency a workspace crate declares is named in its
/// code (a `use`, a path, a derive). A dependency kept only for a feature or a link would be
/// listed here with its reason; there is none.
#[test]
fn every_declared_dependency_is_used() {
    let crates = declared();
    assert!(crates.len() >= 15, "{} crates", crates.len());
    let found = unused(&crates);
    assert!(
        found.is_empty(),
        "unused dependencies:\n{}",
        found.join("\n")
    );
    // The check fails on the dependency issue 34 found: micromath declared by the firmware.
    let mut planted = declared();
    let firmware = planted
        .iter_mut()
        .find(|c| c.package == "ckmfly-firmware")
        .unwrap();
    firmware
        .dependencies
        .push(("micromath".into(), "normal".into()));
    assert_eq!(
        unused(&planted),
        ["ckmfly-firmware declares normal dependency micromath, unused"]
    );
    // A name inside a longer identifier does not count as a use.
    assert!(!mentions("use ckmfly_shared_extra::x;", "ckmfly_shared"));
    assert!(mentions("ckmfly_shared::grid::GridSpec", "ckmfly_shared"));
}

/// Functions longer than `max_lines` (from the `fn` line to its closing brace) in Rust `source`,
/// outside `#[cfg(test)]` modules: (line, name, lines). Strings, characters and comments are
/// skipped, so braces inside them do not count.
fn long_functions(source: &str, max_lines: usize) -> Vec<(usize, String, usize)> {
    let text: Vec<char> = source.chars().collect();
    // The code with strings, chars and comments blanked (newlines kept for line numbers).
    let mut code = String::with_capacity(text.len());
    let mut i = 0;
    while i < text.len() {
        let c = text[i];
        let next = text.get(i + 1).copied();
        let blank = |c: char| if c == '\n' { '\n' } else { ' ' };
        if c == '/' && next == Some('/') {
            while i < text.len() && text[i] != '\n' {
                i += 1;
            }
        } else if c == '/' && next == Some('*') {
            let mut depth = 0;
            while i < text.len() {
                if text[i] == '/' && text.get(i + 1) == Some(&'*') {
                    depth += 1;
                    i += 2;
                } else if text[i] == '*' && text.get(i + 1) == Some(&'/') {
                    depth -= 1;
                    i += 2;
                    if depth == 0 {
                        break;
                    }
                } else {
                    code.push(blank(text[i]));
                    i += 1;
                }
            }
        } else if c == 'r'
            && matches!(next, Some('"') | Some('#'))
            && !text[..i]
                .last()
                .is_some_and(|p| p.is_alphanumeric() || *p == '_')
        {
            // A raw string r#"…"#: ends at a quote followed by as many hashes.
            let mut j = i + 1;
            let mut hashes = 0;
            while text.get(j) == Some(&'#') {
                hashes += 1;
                j += 1;
            }
            if text.get(j) != Some(&'"') {
                code.push(c);
                i += 1;
                continue;
            }
            j += 1;
            while j < text.len() {
                if text[j] == '"' && (1..=hashes).all(|h| text.get(j + h) == Some(&'#')) {
                    j += 1 + hashes;
                    break;
                }
                code.push(blank(text[j]));
                j += 1;
            }
            i = j;
        } else if c == '"' {
            i += 1;
            while i < text.len() && text[i] != '"' {
                if text[i] == '\\' {
                    i += 1;
                }
                if let Some(&c) = text.get(i) {
                    code.push(blank(c));
                }
                i += 1;
            }
            i += 1;
        } else if c == '\'' && (next == Some('\\') || text.get(i + 2) == Some(&'\'')) {
            // A character literal ('x', '\n', '\u{…}'); a lifetime has no closing quote.
            i += 2;
            while i < text.len() && text[i] != '\'' {
                i += 1;
            }
            i += 1;
        } else {
            code.push(c);
            i += 1;
        }
    }
    let lines: Vec<&str> = code.lines().collect();
    let mut found = Vec::new();
    let (mut depth, mut skip_until) = (0i64, None::<i64>);
    let mut open: Vec<(i64, usize, String)> = Vec::new();
    let mut pending: Option<(usize, String)> = None;
    let mut test_attribute = false;
    for (n, line) in lines.iter().enumerate() {
        let trimmed = line.trim();
        if trimmed.starts_with("#[cfg(test)]") {
            test_attribute = true;
            continue;
        }
        let words: Vec<&str> = trimmed
            .split(|c: char| !(c.is_alphanumeric() || c == '_'))
            .filter(|w| !w.is_empty())
            .collect();
        if test_attribute && words.first() == Some(&"mod") && skip_until.is_none() {
            skip_until = Some(depth);
        }
        test_attribute = false;
        if skip_until.is_none()
            && let Some(k) = words.iter().position(|w| *w == "fn")
            && let Some(name) = words.get(k + 1)
        {
            pending = Some((n, (*name).to_owned()));
        }
        for c in line.chars() {
            match c {
                '{' => {
                    if let Some((start, name)) = pending.take() {
                        open.push((depth, start, name));
                    }
                    depth += 1;
                }
                '}' => {
                    depth -= 1;
                    if open.last().is_some_and(|(d, _, _)| *d == depth) {
                        let (_, start, name) = open.pop().unwrap();
                        let length = n - start + 1;
                        if length > max_lines {
                            found.push((start + 1, name, length));
                        }
                    }
                    if skip_until == Some(depth) {
                        skip_until = None;
                    }
                }
                // A declaration without a body (trait method, extern fn).
                ';' => pending = None,
                _ => {}
            }
        }
    }
    found
}

/// No function of the workspace's crates is longer than 100 lines outside the tests (issue 34:
/// each long function was split where its parts could be named).
#[test]
fn no_function_is_longer_than_100_lines() {
    let mut files = Vec::new();
    for member in declared().iter().filter(|m| m.package != "ckmfly-tests") {
        collect_sources(&member.dir.join("src"), true, &mut files);
    }
    assert!(files.len() > 50, "{} source files", files.len());
    let mut long = Vec::new();
    for file in &files {
        let source = std::fs::read_to_string(file).unwrap();
        for (line, name, length) in long_functions(&source, 100) {
            long.push(format!("{}:{line} {name}: {length} lines", file.display()));
        }
    }
    assert!(
        long.is_empty(),
        "functions over 100 lines:\n{}",
        long.join("\n")
    );
    // The check sees a long function, and only outside the tests.
    let body = |n: usize| "    let x = 1;\n".repeat(n);
    let long_one = format!("fn long() {{\n{}}}\n", body(99));
    assert_eq!(long_functions(&long_one, 100), [(1, "long".into(), 101)]);
    let just_fits = format!("fn fits() {{\n{}}}\n", body(98));
    assert!(long_functions(&just_fits, 100).is_empty());
    let in_tests = format!("#[cfg(test)]\nmod tests {{\n{long_one}}}\nfn after() {{}}\n");
    assert!(long_functions(&in_tests, 100).is_empty());
    // Braces in strings, characters and comments do not count.
    let tricky = "fn a() {\n    let s = \"}}}\"; let c = '}'; // }\n    /* } */ let r = r#\"}\"#;\n}\nfn b<'a>(x: &'a str) -> &'a str {\n    x\n}\n";
    assert!(long_functions(tricky, 4).is_empty());
    assert_eq!(long_functions(tricky, 3), [(1, "a".into(), 4)]);
}

/// The Rust files under `dir`, leaving out `target/` and nested crates (a folder with its own
/// `Cargo.toml` below the top one).
fn collect_sources(dir: &std::path::Path, top: bool, into: &mut Vec<std::path::PathBuf>) {
    if !top && dir.join("Cargo.toml").exists() || dir.ends_with("target") {
        return;
    }
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            collect_sources(&path, false, into);
        } else if path.extension().is_some_and(|e| e == "rs") {
            into.push(path);
        }
    }
}

/// The crates that may return `anyhow::Error`: the command lines and the evaluation drivers
/// (issue 34). Every stage returns its own typed error, so a caller matches a variant.
const ANYHOW_ALLOWED: &[&str] = &[
    "ckmfly-cli",
    "ckmfly-eval",
    "ckmfly-eval-maps",
    "ckmfly-hil",
    // The drivers' tests (tests/it/eval/) build the errors the drivers see.
    "ckmfly-tests",
];

/// Where a crate uses anyhow outside what it may: a dependency declared by a stage, or (in
/// `ckmfly-hil`, whose `ckmfly-hil` command may) a library source that names it.
fn anyhow_outside_the_drivers(crates: &[Declared]) -> Vec<String> {
    let mut found = Vec::new();
    for c in crates {
        let declares = c.dependencies.iter().any(|(name, _)| name == "anyhow");
        if declares && !ANYHOW_ALLOWED.contains(&c.package.as_str()) {
            found.push(format!("{} declares anyhow", c.package));
        }
    }
    let hil = crates.iter().find(|c| c.package == "ckmfly-hil").unwrap();
    let mut files = Vec::new();
    collect_sources(&hil.dir.join("src"), true, &mut files);
    for file in files.iter().filter(|f| !f.ends_with("main.rs")) {
        if mentions(&std::fs::read_to_string(file).unwrap(), "anyhow") {
            found.push(format!("{} names anyhow", file.display()));
        }
    }
    found
}

#[test]
fn only_the_command_lines_and_drivers_use_anyhow() {
    let crates = declared();
    let found = anyhow_outside_the_drivers(&crates);
    assert!(
        found.is_empty(),
        "anyhow outside the drivers:\n{}",
        found.join("\n")
    );
    // The check fails on a stage that declares it.
    let mut planted = declared();
    let mission = planted
        .iter_mut()
        .find(|c| c.package == "ckmfly-mission")
        .unwrap();
    mission
        .dependencies
        .push(("anyhow".into(), "normal".into()));
    assert_eq!(
        anyhow_outside_the_drivers(&planted),
        ["ckmfly-mission declares anyhow"]
    );
}

/// No host crate holds more than 5,000 lines of source, tests included (issue 34: `ckm` and
/// `route` held over 6,000 each; the front planner and the operator files became crates of
/// their own).
#[test]
fn no_host_crate_is_over_5000_lines() {
    let mut large = Vec::new();
    for member in declared().iter().filter(|m| m.package != "ckmfly-tests") {
        let mut files = Vec::new();
        collect_sources(&member.dir.join("src"), true, &mut files);
        let lines: usize = files
            .iter()
            .map(|f| std::fs::read_to_string(f).unwrap().lines().count())
            .sum();
        let host = member
            .dir
            .starts_with(crate::repo::root().join("host-trainer"))
            || member.package == "ckmfly-hil";
        if host && lines > 5_000 {
            large.push(format!("{}: {lines} lines", member.package));
        }
    }
    assert!(
        large.is_empty(),
        "host crates over 5,000 lines:\n{}",
        large.join("\n")
    );
}

/// `cargo tree`'s lines for `args` (prefix none), as it resolves them for this host (`cargo
/// metadata` lists optional and other-platform packages the build never compiles).
fn cargo_tree(args: &[&str]) -> String {
    let args: Vec<&str> = ["tree"]
        .iter()
        .chain(args)
        .chain(&["--prefix", "none"])
        .copied()
        .collect();
    String::from_utf8(cargo(&args)).unwrap()
}

/// The packages of the build, and which of them are proc macros.
fn built_packages() -> (BTreeSet<String>, BTreeSet<String>) {
    let (mut all, mut proc_macros) = (BTreeSet::new(), BTreeSet::new());
    for line in cargo_tree(&["--workspace", "-e", "normal,dev,build"]).lines() {
        let Some(name) = line.split_whitespace().next() else {
            continue;
        };
        all.insert(name.to_owned());
        if line.contains("(proc-macro)") {
            proc_macros.insert(name.to_owned());
        }
    }
    (all, proc_macros)
}

/// The packages a manifest compiles at `opt-level = 0` in the dev profile, by name.
fn unoptimised_packages(manifest: &str) -> BTreeSet<String> {
    let table: toml::Table = manifest.parse().expect("the manifest parses");
    let packages = table
        .get("profile")
        .and_then(|p| p.get("dev"))
        .and_then(|d| d.get("package"))
        .and_then(|p| p.as_table());
    packages
        .into_iter()
        .flatten()
        .filter(|(_, settings)| settings.get("opt-level").and_then(|o| o.as_integer()) == Some(0))
        .map(|(name, _)| name.clone())
        .collect()
}

/// Proc macros do no arithmetic at test time; optimised (the dependencies' `opt-level = 2`,
/// which outranks `build-override`) they cost a cold build 844 s of unit time against 120 s.
/// Each one the build compiles is named at `opt-level = 0` in the root manifest, no name there
/// is stale, and none of them is a library burn's kernels link.
#[test]
fn every_proc_macro_of_the_build_compiles_unoptimised() {
    let (built, proc_macros) = built_packages();
    assert!(
        proc_macros.contains("serde_derive") && built.contains("serde"),
        "cargo tree read: {proc_macros:?}"
    );
    let manifest = std::fs::read_to_string(crate::repo::root().join("Cargo.toml")).unwrap();
    let unoptimised = unoptimised_packages(&manifest);
    let missing: Vec<_> = proc_macros.difference(&unoptimised).collect();
    assert!(
        missing.is_empty(),
        "proc macros compiled optimised; add `NAME = {{ opt-level = 0 }}` under the root \
         Cargo.toml's `[profile.dev.package]` for: {missing:?}"
    );
    // syn and its kin serve only the proc macros.
    for host_library in ["syn", "proc-macro2", "quote"] {
        assert!(unoptimised.contains(host_library), "{host_library}");
    }
    let stale: Vec<_> = unoptimised.difference(&built).collect();
    assert!(
        stale.is_empty(),
        "`[profile.dev.package]` names no package of the build: {stale:?}"
    );
    // burn-flex (opt-level 1, so sharing generic code compiled upstream) links nothing
    // unoptimised: that made the UNet tests 3× slower.
    let kernels = cargo_tree(&["-p", "burn-flex", "-e", "normal,no-proc-macro"]);
    let slow_upstream: Vec<_> = kernels
        .lines()
        .filter_map(|line| line.split_whitespace().next())
        .filter(|name| unoptimised.contains(*name))
        .collect();
    assert!(
        kernels.contains("burn-std") && slow_upstream.is_empty(),
        "burn-flex links unoptimised {slow_upstream:?}"
    );
    // The check sees a manifest that leaves a proc macro optimised.
    let entry = "serde_derive = { opt-level = 0 }";
    assert!(manifest.contains(entry), "the planted change needs {entry}");
    let without = manifest.replace(entry, "serde_derive = { opt-level = 2 }");
    assert!(!unoptimised_packages(&without).contains("serde_derive"));
}
