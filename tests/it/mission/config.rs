use ckmfly_mission::config::*;
use std::path::Path;

#[test]
fn paths_are_written_relative_to_the_record_folder() {
    let rel = |p: &str, base: &str| relative_path(Path::new(p), Path::new(base));
    assert_eq!(
        rel("/a/demo/targets.csv", "/a/demo/plan"),
        Some("../targets.csv".into())
    );
    assert_eq!(
        rel("/a/demo/logs/./day1.csv", "/a/demo/plan"),
        Some("../logs/day1.csv".into())
    );
    assert_eq!(rel("/a/b/c", "/a/x/y"), Some("../../b/c".into()));
    assert_eq!(rel("/a/demo/plan/k", "/a/demo/plan"), Some("k".into()));
    // Nothing in common below the root: kept absolute.
    assert_eq!(rel("/home/op/operator.key", "/tmp/out/plan"), None);
    assert_eq!(rel("", "/tmp/out"), None);
}
