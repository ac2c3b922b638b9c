//! The shipped demo assets are exactly what `ckmfly export-demo` produces today.

use ckmfly_hil::demo::{DEMO_PACKAGE, DEMO_TRUTH_NPY};

const BENCH_PACKAGE: &[u8] = include_bytes!("../../hil-sim/assets/bench_actor.ckmf");

#[test]
fn shipped_packages_match_a_fresh_export() {
    let demo = ckmfly_mission::assets::build().unwrap();
    assert!(
        demo.package.to_bytes().unwrap() == DEMO_PACKAGE,
        "hil-sim/assets/demo.ckmf is stale: run `cargo run --release -p ckmfly-cli -- export-demo`"
    );
    assert!(
        demo.bench_package.to_bytes().unwrap() == BENCH_PACKAGE,
        "hil-sim/assets/bench_actor.ckmf is stale: run export-demo"
    );
    let truth = ckmfly_hil::demo::demo_truth().unwrap();
    assert_eq!(truth.rss_dbm.len(), demo.truth.rss_dbm.len());
    for (a, b) in truth.rss_dbm.iter().zip(&demo.truth.rss_dbm) {
        assert!(
            a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
            "demo_truth.npy is stale"
        );
    }
    assert!(DEMO_TRUTH_NPY.len() > 16_000);
}

#[test]
fn bench_actor_weights_are_aligned_for_the_dsp_kernel() {
    let package = ckmfly_firmware::parse(BENCH_PACKAGE).unwrap();
    let actor = package.payload().actor.as_ref().unwrap();
    let widths: Vec<(u16, u16)> = actor.layers.iter().map(|l| (l.inputs, l.outputs)).collect();
    assert_eq!(widths, [(12, 64), (64, 64), (64, 2)]);
    for layer in &actor.layers {
        let offset = layer.weights.as_ptr() as usize - BENCH_PACKAGE.as_ptr() as usize;
        assert_eq!(
            offset % 4,
            0,
            "layer {}x{} weights at offset {offset}",
            layer.inputs,
            layer.outputs
        );
    }
}
