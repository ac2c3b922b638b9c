//! The paper's learned ordering: a graph attention encoder over node features [x, y, k] and
//! edge features [d, k], an attention pointer decoder from the depot, trained with REINFORCE
//! and a greedy-rollout baseline (burn, Flex CPU backend).

pub mod data;
pub mod inference;
pub mod model;
pub mod training;
