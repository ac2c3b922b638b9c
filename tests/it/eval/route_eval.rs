use ckmfly_eval::route_eval::*;

#[test]
fn tiny_evaluation_writes_its_report() {
    let out = std::env::temp_dir().join(format!("ckmfly-route-eval-{}", std::process::id()));
    let settings = RouteEvalSettings {
        gat_model: Some(out.join("no-model")),
        instances: 4,
        exact_sizes: vec![8],
        large_sizes: vec![20],
        reference_kicks_per_node: 20,
        ckm_maps: 1,
        missions_per_map: 2,
        ckm_nodes: 8,
        lambda: 10.0,
        fixtures: out.join("no-fixtures"),
        tsplib: out.join("no-tsplib"),
        out: out.clone(),
    };
    run(&settings).unwrap();
    let json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("route_eval.json")).unwrap()).unwrap();
    let rows = json["methods"].as_array().unwrap();
    // 4 methods without a GAT × (1 exact + 1 large + 3 CKM objectives) sets.
    assert_eq!(rows.len(), 4 * 5);
    for row in rows {
        // Nothing beats the exact optimum.
        if row["set"].as_str().unwrap().contains("Held-Karp")
            || row["set"].as_str().unwrap().contains("exact")
        {
            assert!(row["mean_gap_pct"].as_f64().unwrap() >= -1e-9, "{row}");
        }
    }
    assert!(out.join("route_figure.png").exists());
    let _ = std::fs::remove_dir_all(&out);
}
