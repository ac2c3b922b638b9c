//! Where training runs: the CPU (burn's Flex backend, the default and what every shipped model
//! used) or, with the `gpu` feature, the best GPU wgpu finds (Vulkan, Metal or DX12).

use burn::tensor::Device;

/// The compute device of a training run.
#[derive(
    Debug,
    Clone,
    Copy,
    Default,
    PartialEq,
    Eq,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[strum(serialize_all = "kebab-case")]
pub enum ComputeDevice {
    /// burn's Flex CPU backend.
    #[default]
    Cpu,
    /// A GPU through wgpu (build with `--features gpu`).
    Gpu,
}

impl ComputeDevice {
    /// The burn device, or an error naming the feature this build lacks.
    pub fn device(self) -> Result<Device, NoGpuBackend> {
        match self {
            ComputeDevice::Cpu => Ok(Device::flex()),
            #[cfg(feature = "gpu")]
            ComputeDevice::Gpu => Ok(Device::wgpu(burn::tensor::DeviceKind::DefaultDevice)),
            #[cfg(not(feature = "gpu"))]
            ComputeDevice::Gpu => Err(NoGpuBackend),
        }
    }
}

/// `--device gpu` in a build without the `gpu` feature.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error(
    "this build has no GPU backend: build with the `gpu` feature (`cargo run --release -p \
     ckmfly-cli --features gpu -- …`)"
)]
pub struct NoGpuBackend;
