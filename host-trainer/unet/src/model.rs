//! Conditional UNet denoiser: 64 → 32 → 16 → 8 with skip connections, GroupNorm + SiLU residual
//! blocks, sinusoidal time embedding added in every block.

use burn::config::Config;
use burn::module::Module;
use burn::nn::conv::{Conv2d, Conv2dConfig};
use burn::nn::{GroupNorm, GroupNormConfig, Linear, LinearConfig, PaddingConfig2d};
use burn::tensor::activation::silu;
use burn::tensor::module::interpolate;
use burn::tensor::ops::{InterpolateMode, InterpolateOptions};
use burn::tensor::{Device, Tensor};

/// Input channels of the sparse-only models: x_t (noisy map, zeros for regression), sparse
/// map, observed mask, free mask. The geometry model takes [`ckmfly_ckm::geo_pool::GEO_CHANNELS`].
pub const IN_CHANNELS: usize = 4;

/// Network size.
#[derive(Config, Debug)]
pub struct UnetConfig {
    /// Channels at full resolution; ×2 at 1/2, ×4 at 1/4 and 1/8.
    #[config(default = 16)]
    pub base_channels: usize,
    /// Width of the sinusoidal time features.
    #[config(default = 32)]
    pub time_features: usize,
    /// Input channels.
    #[config(default = 4)]
    pub in_channels: usize,
    /// Output channels: None or 1 (the map, ε, v or the correction), 2 for the geometry model
    /// with a spread head (correction, log-spread). An option so that configs saved before the
    /// field existed still load.
    #[config(default = "None")]
    pub out_channels: Option<usize>,
}

impl UnetConfig {
    /// Output channels (1 unless set).
    pub fn outputs(&self) -> usize {
        self.out_channels.unwrap_or(1)
    }
}

/// Residual block: GN → SiLU → conv3 → +time → GN → SiLU → conv3, plus a 1×1 skip if widths differ.
#[derive(Module, Debug)]
pub struct ResBlock {
    norm1: GroupNorm,
    conv1: Conv2d,
    time: Linear,
    norm2: GroupNorm,
    conv2: Conv2d,
    skip: Option<Conv2d>,
}

fn groups(channels: usize) -> usize {
    [8, 4, 2, 1]
        .into_iter()
        .find(|g| channels.is_multiple_of(*g))
        .unwrap_or(1)
}

fn conv3(cin: usize, cout: usize, device: &Device) -> Conv2d {
    Conv2dConfig::new([cin, cout], [3, 3])
        .with_padding(PaddingConfig2d::Same)
        .init(device)
}

impl ResBlock {
    fn new(cin: usize, cout: usize, time_width: usize, device: &Device) -> Self {
        ResBlock {
            norm1: GroupNormConfig::new(groups(cin), cin).init(device),
            conv1: conv3(cin, cout, device),
            time: LinearConfig::new(time_width, cout).init(device),
            norm2: GroupNormConfig::new(groups(cout), cout).init(device),
            conv2: conv3(cout, cout, device),
            skip: (cin != cout).then(|| Conv2dConfig::new([cin, cout], [1, 1]).init(device)),
        }
    }

    /// # Shapes
    /// `x: [batch, cin, h, w]`, `temb: [batch, time_width]` → `[batch, cout, h, w]`.
    fn forward(&self, x: Tensor<4>, temb: Tensor<2>) -> Tensor<4> {
        let h = self.conv1.forward(silu(self.norm1.forward(x.clone())));
        let [b, c, _, _] = h.dims();
        let h = h + self.time.forward(temb).reshape([b, c, 1, 1]);
        let h = self.conv2.forward(silu(self.norm2.forward(h)));
        let skip = match &self.skip {
            Some(conv) => conv.forward(x),
            None => x,
        };
        h + skip
    }
}

/// `change(x)` as a fresh leaf, tracked for gradients if x was: a plain op on a parameter would
/// be a graph node that every training step backs into, and burn consumes the tape on the first.
fn replaced_leaf<const D: usize>(
    x: Tensor<D>,
    change: impl FnOnce(Tensor<D>) -> Tensor<D>,
) -> Tensor<D> {
    let tracked = x.is_require_grad();
    let replaced = change(x).detach();
    if tracked {
        replaced.require_grad()
    } else {
        replaced
    }
}

/// −x as a fresh leaf.
fn negated_leaf<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    replaced_leaf(x, |x| x.neg())
}

/// x with one more row of zeros along the first axis, as a fresh leaf.
fn zero_row_appended<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    replaced_leaf(x, |x| {
        let mut shape = x.dims();
        shape[0] = 1;
        let zeros = Tensor::zeros(shape, &x.device());
        Tensor::cat(vec![x, zeros], 0)
    })
}

/// Zeros of x's shape as a fresh leaf.
fn zeroed_leaf<const D: usize>(x: Tensor<D>) -> Tensor<D> {
    replaced_leaf(x, |x| x.zeros_like())
}

/// The denoiser.
#[derive(Module, Debug)]
pub struct Unet {
    time_mlp: Linear,
    enc1: ResBlock,
    down1: Conv2d,
    enc2: ResBlock,
    down2: Conv2d,
    enc3: ResBlock,
    down3: Conv2d,
    mid: ResBlock,
    dec3: ResBlock,
    dec2: ResBlock,
    dec1: ResBlock,
    out: Conv2d,
    time_features: usize,
}

fn down(cin: usize, cout: usize, device: &Device) -> Conv2d {
    Conv2dConfig::new([cin, cout], [3, 3])
        .with_stride([2, 2])
        .with_padding(PaddingConfig2d::Explicit(1, 1, 1, 1))
        .init(device)
}

fn up2(x: Tensor<4>) -> Tensor<4> {
    interpolate(
        x,
        InterpolateOptions::new(InterpolateMode::Nearest).with_scale_factor([2.0, 2.0]),
    )
}

/// Sinusoidal features of the timesteps `t` (floats, one per batch element).
/// # Shapes
/// `t: [batch]` → `[batch, width]`.
pub fn time_features(t: Tensor<1>, width: usize) -> Tensor<2> {
    let half = width / 2;
    let device = t.device();
    let freqs: Vec<f32> = (0..half)
        .map(|i| (-(10_000f32.ln()) * i as f32 / half as f32).exp())
        .collect();
    let freqs = Tensor::<1>::from_floats(freqs.as_slice(), &device).reshape([1, half]);
    let [b] = t.dims();
    let angles = t.reshape([b, 1]) * freqs;
    Tensor::cat(vec![angles.clone().sin(), angles.cos()], 1)
}

impl UnetConfig {
    /// Builds the network on `device`.
    pub fn init(&self, device: &Device) -> Unet {
        let c = self.base_channels;
        let tw = 4 * c;
        Unet {
            time_mlp: LinearConfig::new(self.time_features, tw).init(device),
            enc1: ResBlock::new(self.in_channels, c, tw, device),
            down1: down(c, 2 * c, device),
            enc2: ResBlock::new(2 * c, 2 * c, tw, device),
            down2: down(2 * c, 4 * c, device),
            enc3: ResBlock::new(4 * c, 4 * c, tw, device),
            down3: down(4 * c, 4 * c, device),
            mid: ResBlock::new(4 * c, 4 * c, tw, device),
            dec3: ResBlock::new(8 * c, 4 * c, tw, device),
            dec2: ResBlock::new(6 * c, 2 * c, tw, device),
            dec1: ResBlock::new(3 * c, c, tw, device),
            out: Conv2dConfig::new([c, self.outputs()], [1, 1]).init(device),
            time_features: self.time_features,
        }
    }
}

impl Unet {
    /// The same network with its output negated (weights and bias of the last 1×1 conv).
    pub fn with_negated_output(mut self) -> Self {
        self.out.weight = self.out.weight.map(negated_leaf);
        self.out.bias = self.out.bias.map(|b| b.map(negated_leaf));
        self
    }

    /// The same network with its output layer zeroed: it outputs 0 everywhere until trained
    /// (the geometry model's correction starts as no correction).
    pub fn with_zero_output(mut self) -> Self {
        self.out.weight = self.out.weight.map(zeroed_leaf);
        self.out.bias = self.out.bias.map(|b| b.map(zeroed_leaf));
        self
    }

    /// The same network with a second output channel, the log-spread, whose weights start at
    /// zero; the first channel keeps this network's weights. A one-output geometry model becomes
    /// the start of a spread model that predicts what it did, with a constant spread.
    pub fn with_spread_head(mut self) -> Self {
        self.out.weight = self.out.weight.map(zero_row_appended);
        self.out.bias = self.out.bias.map(|b| b.map(zero_row_appended));
        self
    }

    /// Output channels.
    pub fn out_channels(&self) -> usize {
        self.out.weight.dims()[0]
    }

    /// ε̂ (diffusion) or the map (regression).
    /// # Shapes
    /// `x: [batch, in_channels, h, w]` with h, w divisible by 8; `t: [batch]` (timesteps as floats)
    /// → `[batch, out_channels, h, w]`.
    pub fn forward(&self, x: Tensor<4>, t: Tensor<1>) -> Tensor<4> {
        let temb = silu(self.time_mlp.forward(time_features(t, self.time_features)));
        let e1 = self.enc1.forward(x, temb.clone());
        let e2 = self
            .enc2
            .forward(self.down1.forward(e1.clone()), temb.clone());
        let e3 = self
            .enc3
            .forward(self.down2.forward(e2.clone()), temb.clone());
        let m = self
            .mid
            .forward(self.down3.forward(e3.clone()), temb.clone());
        let d3 = self
            .dec3
            .forward(Tensor::cat(vec![up2(m), e3], 1), temb.clone());
        let d2 = self
            .dec2
            .forward(Tensor::cat(vec![up2(d3), e2], 1), temb.clone());
        let d1 = self.dec1.forward(Tensor::cat(vec![up2(d2), e1], 1), temb);
        self.out.forward(silu(d1))
    }
}
