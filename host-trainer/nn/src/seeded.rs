//! Reproducible network initialisation.
//!
//! burn's CPU backend keeps one random generator for the whole process, and its parameters are
//! initialised lazily, at their first use. Two runs with the same seed therefore start from the
//! same weights only if nothing else draws from that generator between `seed` and the last
//! parameter's first use. Tests run concurrently in one process, so that is not a given: a
//! resumed run could start from other weights than the run it is compared with.
//! [`init_seeded`] closes the gap: under one process-wide lock it seeds, builds the module and
//! materialises every parameter before anyone else may draw.

use burn::module::{Module, ModuleVisitor, Param};
use burn::tensor::{Bool, Device, Int, Tensor};
use std::sync::Mutex;

/// Held while the backend's global generator is seeded and drawn from.
static GLOBAL_RNG: Mutex<()> = Mutex::new(());

/// Builds `init()`'s module from `seed`, every parameter drawn before the lock is released, so the
/// result depends on `seed` alone.
pub fn init_seeded<M: Module>(device: &Device, seed: u64, init: impl FnOnce() -> M) -> M {
    draw_seeded(device, seed, || {
        let module = init();
        module.visit(&mut Materialise);
        module
    })
}

/// Runs `draw` with the backend's generator seeded by `seed`, under the same lock, for the few
/// tensors drawn with burn's own random ops.
pub fn draw_seeded<T>(device: &Device, seed: u64, draw: impl FnOnce() -> T) -> T {
    // A panicking holder left nothing half-drawn that matters: the next caller reseeds.
    let _guard = GLOBAL_RNG
        .lock()
        .unwrap_or_else(|poisoned| poisoned.into_inner());
    device.seed(seed);
    draw()
}

/// Touches every parameter, which runs its deferred initialiser.
struct Materialise;

impl ModuleVisitor for Materialise {
    fn visit_float<const D: usize>(&mut self, param: &Param<Tensor<D>>) {
        let _ = param.val();
    }
    fn visit_int<const D: usize>(&mut self, param: &Param<Tensor<D, Int>>) {
        let _ = param.val();
    }
    fn visit_bool<const D: usize>(&mut self, param: &Param<Tensor<D, Bool>>) {
        let _ = param.val();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use burn::nn::{Linear, LinearConfig};

    fn weights(layer: &Linear) -> Vec<f32> {
        layer.weight.val().into_data().try_to_vec::<f32>().unwrap()
    }

    /// The same seed gives the same weights while other threads keep drawing from the global
    /// generator; without the lock and the eager draw this fails within a few rounds.
    #[test]
    fn the_same_seed_gives_the_same_weights_under_concurrent_draws() {
        let device = Device::flex();
        let reference = weights(&init_seeded(&device, 11, || {
            LinearConfig::new(64, 64).init(&device)
        }));
        let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
        let noise = {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let device = Device::flex();
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    let _ = draw_seeded(&device, 0, || {
                        Tensor::<2>::random(
                            [8, 8],
                            burn::tensor::Distribution::Normal(0.0, 1.0),
                            &device,
                        )
                        .into_data()
                    });
                }
            })
        };
        for _ in 0..100 {
            let again = init_seeded(&device, 11, || LinearConfig::new(64, 64).init(&device));
            assert_eq!(weights(&again), reference);
        }
        let other = init_seeded(&device, 12, || LinearConfig::new(64, 64).init(&device));
        assert_ne!(weights(&other), reference, "the seed must matter");
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        noise.join().unwrap();
    }
}
