//! Graph attention encoder with edge features in the attention scores, and the attention
//! pointer decoder of Kool et al. 2019 ("Attention, Learn to Solve Routing Problems!"), which
//! starts at the depot and picks one unvisited target per step; the return to the depot closes
//! the tour.
//!
//! - Encoder layer: multi-head attention over all nodes where head h scores node pair (i, j) as
//!   q_i·k_j/√d_k + MLP_h(e_ij), e_ij = [d̃_ij, k̃_ij]; residual + LayerNorm, feed-forward,
//!   residual + LayerNorm.
//! - Decoder step: context [mean h, h_depot, h_last, λ̃] → query; one multi-head glimpse over
//!   the unvisited nodes; logits C·tanh(q·k_j/√d + MLP(e_last,j)) over the unvisited nodes.

use burn::config::Config;
use burn::module::Module;
use burn::nn::{LayerNorm, LayerNormConfig, Linear, LinearConfig};
use burn::tensor::activation::{log_softmax, relu, softmax};
use burn::tensor::{Device, Int, Tensor, TensorData};
use rand::Rng;

/// Node features per node: x̃, ỹ, k̃.
pub const NODE_FEATURES: usize = 3;
/// Edge features per pair: d̃, k̃.
pub const EDGE_FEATURES: usize = 2;
/// Logit of a visited node (added after the tanh clipping).
const MASKED: f32 = -1.0e9;

/// Network size.
#[derive(Config, Debug)]
pub struct GatConfig {
    /// Embedding width.
    #[config(default = 64)]
    pub embed: usize,
    /// Attention heads (divides `embed`).
    #[config(default = 4)]
    pub heads: usize,
    /// Encoder layers.
    #[config(default = 3)]
    pub layers: usize,
    /// Feed-forward width.
    #[config(default = 256)]
    pub feed_forward: usize,
    /// Hidden width of the edge-feature MLPs.
    #[config(default = 16)]
    pub edge_hidden: usize,
    /// Logit clipping C (Kool et al.: 10).
    #[config(default = 10.0)]
    pub clip: f64,
}

/// Small MLP on edge features: [.., 2] → [.., out].
#[derive(Module, Debug)]
pub struct EdgeMlp {
    hidden: Linear,
    out: Linear,
}

impl EdgeMlp {
    fn new(hidden: usize, out: usize, device: &Device) -> Self {
        EdgeMlp {
            hidden: LinearConfig::new(EDGE_FEATURES, hidden).init(device),
            out: LinearConfig::new(hidden, out).init(device),
        }
    }

    fn forward<const D: usize>(&self, e: Tensor<D>) -> Tensor<D> {
        self.out.forward(relu(self.hidden.forward(e)))
    }
}

/// One encoder layer.
#[derive(Module, Debug)]
pub struct GatLayer {
    query: Linear,
    key: Linear,
    value: Linear,
    out: Linear,
    edge: EdgeMlp,
    norm1: LayerNorm,
    ff1: Linear,
    ff2: Linear,
    norm2: LayerNorm,
    heads: usize,
}

/// [B, n, D] → [B, H, n, D/H].
fn split_heads(x: Tensor<3>, heads: usize) -> Tensor<4> {
    let [b, n, d] = x.dims();
    x.reshape([b, n, heads, d / heads]).swap_dims(1, 2)
}

/// [B, H, n, dk] → [B, n, H·dk].
fn merge_heads(x: Tensor<4>) -> Tensor<3> {
    let [b, h, n, dk] = x.dims();
    x.swap_dims(1, 2).reshape([b, n, h * dk])
}

impl GatLayer {
    fn new(config: &GatConfig, device: &Device) -> Self {
        let d = config.embed;
        GatLayer {
            query: LinearConfig::new(d, d).with_bias(false).init(device),
            key: LinearConfig::new(d, d).with_bias(false).init(device),
            value: LinearConfig::new(d, d).with_bias(false).init(device),
            out: LinearConfig::new(d, d).init(device),
            edge: EdgeMlp::new(config.edge_hidden, config.heads, device),
            norm1: LayerNormConfig::new(d).init(device),
            ff1: LinearConfig::new(d, config.feed_forward).init(device),
            ff2: LinearConfig::new(config.feed_forward, d).init(device),
            norm2: LayerNormConfig::new(d).init(device),
            heads: config.heads,
        }
    }

    /// # Shapes
    /// `h: [batch, n, embed]`, `edges: [batch, n, n, 2]` → `[batch, n, embed]`.
    fn forward(&self, h: Tensor<3>, edges: Tensor<4>) -> Tensor<3> {
        let q = split_heads(self.query.forward(h.clone()), self.heads);
        let k = split_heads(self.key.forward(h.clone()), self.heads);
        let v = split_heads(self.value.forward(h.clone()), self.heads);
        let dk = q.dims()[3] as f64;
        // [B, i, j, H] → [B, H, i, j].
        let bias = self.edge.forward(edges).swap_dims(2, 3).swap_dims(1, 2);
        let scores = q.matmul(k.swap_dims(2, 3)) / dk.sqrt() + bias;
        let attended = merge_heads(softmax(scores, 3).matmul(v));
        let h = self.norm1.forward(h + self.out.forward(attended));
        let ff = self.ff2.forward(relu(self.ff1.forward(h.clone())));
        self.norm2.forward(h + ff)
    }
}

/// The encoder-decoder.
#[derive(Module, Debug)]
pub struct Gat {
    depot_embed: Linear,
    node_embed: Linear,
    layers: Vec<GatLayer>,
    context: Linear,
    glimpse_key: Linear,
    glimpse_value: Linear,
    glimpse_out: Linear,
    logit_key: Linear,
    decoder_edge: EdgeMlp,
    heads: usize,
    clip: f64,
}

impl GatConfig {
    /// A network with fresh weights on `device`.
    pub fn init(&self, device: &Device) -> Gat {
        let d = self.embed;
        Gat {
            depot_embed: LinearConfig::new(NODE_FEATURES, d).init(device),
            node_embed: LinearConfig::new(NODE_FEATURES, d).init(device),
            layers: (0..self.layers)
                .map(|_| GatLayer::new(self, device))
                .collect(),
            context: LinearConfig::new(3 * d + 1, d)
                .with_bias(false)
                .init(device),
            glimpse_key: LinearConfig::new(d, d).with_bias(false).init(device),
            glimpse_value: LinearConfig::new(d, d).with_bias(false).init(device),
            glimpse_out: LinearConfig::new(d, d).with_bias(false).init(device),
            logit_key: LinearConfig::new(d, d).with_bias(false).init(device),
            decoder_edge: EdgeMlp::new(self.edge_hidden, 1, device),
            heads: self.heads,
            clip: self.clip,
        }
    }
}

/// A batch of instances of equal size as flat feature arrays.
#[derive(Debug, Clone, PartialEq)]
pub struct FeatureBatch {
    /// Instances.
    pub batch: usize,
    /// Nodes per instance (depot first).
    pub nodes: usize,
    /// [batch, nodes, 3].
    pub node_features: Vec<f32>,
    /// [batch, nodes, nodes, 2].
    pub edge_features: Vec<f32>,
    /// [batch]: λ̃ of each instance.
    pub lambda: Vec<f32>,
}

/// How the decoder picks the next node.
pub enum Decode<'a, R: Rng> {
    /// The most probable node.
    Greedy,
    /// A draw from the policy.
    Sample(&'a mut R),
}

impl Gat {
    /// Encodes and decodes a batch: one tour per instance (node 0 first) and the sum of the
    /// log-probabilities of its choices.
    ///
    /// # Shapes
    /// Returns tours of `nodes` entries and log-probabilities `[batch]`.
    pub fn rollout<R: Rng>(
        &self,
        features: &FeatureBatch,
        mut decode: Decode<'_, R>,
        device: &Device,
    ) -> (Vec<Vec<usize>>, Tensor<1>) {
        let (b, n) = (features.batch, features.nodes);
        let x = Tensor::<3>::from_data(
            TensorData::new(features.node_features.clone(), [b, n, NODE_FEATURES]),
            device,
        );
        let edges = Tensor::<4>::from_data(
            TensorData::new(features.edge_features.clone(), [b, n, n, EDGE_FEATURES]),
            device,
        );
        let lambda =
            Tensor::<3>::from_data(TensorData::new(features.lambda.clone(), [b, 1, 1]), device);
        // Depot and targets get their own embeddings.
        let depot = self.depot_embed.forward(x.clone().slice([0..b, 0..1]));
        let mut h = if n > 1 {
            let targets = self.node_embed.forward(x.slice([0..b, 1..n]));
            Tensor::cat(vec![depot, targets], 1)
        } else {
            depot
        };
        for layer in &self.layers {
            h = layer.forward(h, edges.clone());
        }
        let d = h.dims()[2];
        let mean = h.clone().mean_dim(1);
        let h_depot = h.clone().slice([0..b, 0..1]);
        let gk = split_heads(self.glimpse_key.forward(h.clone()), self.heads);
        let gv = split_heads(self.glimpse_value.forward(h.clone()), self.heads);
        let lk = self.logit_key.forward(h.clone()).swap_dims(1, 2);
        let edge_logit = self.decoder_edge.forward(edges).reshape([b, n, n]);
        let mut visited = vec![false; b * n];
        for row in 0..b {
            visited[row * n] = true;
        }
        let mut tours: Vec<Vec<usize>> = vec![vec![0]; b];
        let mut last = vec![0usize; b];
        let mut log_prob = Tensor::<1>::zeros([b], device);
        for _ in 1..n {
            let mask: Vec<f32> = visited
                .iter()
                .map(|&v| if v { MASKED } else { 0.0 })
                .collect();
            let mask = Tensor::<3>::from_data(TensorData::new(mask, [b, 1, n]), device);
            let last_rows = repeated_index(&last, d, device);
            let h_last = h.clone().gather(1, last_rows);
            let context = Tensor::cat(
                vec![mean.clone(), h_depot.clone(), h_last, lambda.clone()],
                2,
            );
            let q = split_heads(self.context.forward(context), self.heads);
            let dk = q.dims()[3] as f64;
            let scores =
                q.matmul(gk.clone().swap_dims(2, 3)) / dk.sqrt() + mask.clone().unsqueeze_dim(1);
            let glimpse = self
                .glimpse_out
                .forward(merge_heads(softmax(scores, 3).matmul(gv.clone())));
            let last_edges = repeated_index(&last, n, device);
            let bias = edge_logit.clone().gather(1, last_edges);
            let logits =
                (glimpse.matmul(lk.clone()) / (d as f64).sqrt() + bias).tanh() * self.clip + mask;
            let logp = log_softmax(logits.reshape([b, n]), 1);
            let probs: Vec<f32> = logp
                .clone()
                .exp()
                .into_data()
                .convert::<f32>()
                .try_into_vec::<f32>()
                .unwrap_or_default();
            let chosen: Vec<usize> = (0..b)
                .map(|row| {
                    choose_next(
                        &probs[row * n..(row + 1) * n],
                        &visited[row * n..(row + 1) * n],
                        &mut decode,
                    )
                })
                .collect();
            let index = Tensor::<2, Int>::from_data(
                TensorData::new(
                    chosen.iter().map(|&j| j as i32).collect::<Vec<i32>>(),
                    [b, 1],
                ),
                device,
            );
            log_prob = log_prob + logp.gather(1, index).reshape([b]);
            for (row, &j) in chosen.iter().enumerate() {
                visited[row * n + j] = true;
                tours[row].push(j);
                last[row] = j;
            }
        }
        (tours, log_prob)
    }
}

/// `[batch, 1, width]` indices, each row's `last` node repeated `width` times: what `gather`
/// along dimension 1 takes to read each row's last node.
fn repeated_index(last: &[usize], width: usize, device: &Device) -> Tensor<3, Int> {
    Tensor::<3, Int>::from_data(
        TensorData::new(
            last.iter()
                .flat_map(|&l| std::iter::repeat_n(l as i32, width))
                .collect::<Vec<i32>>(),
            [last.len(), 1, width],
        ),
        device,
    )
}

/// The next node of one row from its probabilities `p`, never a `visited` one: the most
/// likely, or a draw in proportion to `p` over the unvisited nodes.
fn choose_next<R: Rng>(p: &[f32], visited: &[bool], decode: &mut Decode<'_, R>) -> usize {
    let n = p.len();
    let allowed = |j: usize| !visited[j];
    match decode {
        Decode::Greedy => (0..n)
            .filter(|&j| allowed(j))
            .max_by(|&x, &y| p[x].total_cmp(&p[y]))
            .unwrap_or(0),
        Decode::Sample(rng) => {
            let total: f32 = (0..n).filter(|&j| allowed(j)).map(|j| p[j]).sum();
            let mut u = rng.random::<f32>() * total;
            let mut pick = None;
            for j in (0..n).filter(|&j| allowed(j)) {
                pick = Some(j);
                u -= p[j];
                if u <= 0.0 {
                    break;
                }
            }
            pick.unwrap_or(0)
        }
    }
}
