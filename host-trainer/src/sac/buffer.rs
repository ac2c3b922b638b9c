//! Uniform replay buffer (ring, flat f32 storage).

use ckmfly_shared::observation::OBS_LEN;
use rand::Rng;

use super::env::Transition;
use super::model::ACTION_LEN;

/// A sampled batch, flat row-major.
#[derive(Debug, Clone, PartialEq)]
pub struct Batch {
    /// Rows.
    pub len: usize,
    /// `[len, 12]`.
    pub obs: Vec<f32>,
    /// `[len, 2]`.
    pub action: Vec<f32>,
    /// `[len]`.
    pub reward: Vec<f32>,
    /// `[len, 12]`.
    pub next_obs: Vec<f32>,
    /// `[len]`: 1 where the step is terminal.
    pub terminal: Vec<f32>,
}

/// Ring buffer of transitions.
#[derive(Debug, Clone)]
pub struct ReplayBuffer {
    capacity: usize,
    items: Vec<Transition>,
    next: usize,
}

impl ReplayBuffer {
    /// Empty buffer holding at most `capacity` (≥ 1) transitions.
    pub fn new(capacity: usize) -> Self {
        ReplayBuffer {
            capacity: capacity.max(1),
            items: Vec::with_capacity(capacity.clamp(1, 1 << 20)),
            next: 0,
        }
    }

    /// Stored transitions.
    pub fn len(&self) -> usize {
        self.items.len()
    }

    /// True when nothing is stored.
    pub fn is_empty(&self) -> bool {
        self.items.is_empty()
    }

    /// Adds one, overwriting the oldest when full.
    pub fn push(&mut self, t: Transition) {
        if self.items.len() < self.capacity {
            self.items.push(t);
        } else {
            self.items[self.next] = t;
        }
        self.next = (self.next + 1) % self.capacity;
    }

    /// `size` transitions drawn uniformly with replacement (empty buffer: empty batch).
    pub fn sample<R: Rng>(&self, size: usize, rng: &mut R) -> Batch {
        let size = if self.items.is_empty() { 0 } else { size };
        let mut batch = Batch {
            len: size,
            obs: Vec::with_capacity(size * OBS_LEN),
            action: Vec::with_capacity(size * ACTION_LEN),
            reward: Vec::with_capacity(size),
            next_obs: Vec::with_capacity(size * OBS_LEN),
            terminal: Vec::with_capacity(size),
        };
        for _ in 0..size {
            let t = &self.items[rng.random_range(0..self.items.len())];
            batch.obs.extend_from_slice(&t.obs);
            batch.action.extend_from_slice(&t.action);
            batch.reward.push(t.reward);
            batch.next_obs.extend_from_slice(&t.next_obs);
            batch.terminal.push(if t.terminal { 1.0 } else { 0.0 });
        }
        batch
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    fn t(r: f32) -> Transition {
        Transition {
            obs: [r; OBS_LEN],
            action: [r, -r],
            reward: r,
            next_obs: [r + 1.0; OBS_LEN],
            terminal: r > 2.5,
        }
    }

    #[test]
    fn ring_overwrites_oldest_and_samples_rows_intact() {
        let mut buffer = ReplayBuffer::new(3);
        for r in 0..5 {
            buffer.push(t(r as f32));
        }
        assert_eq!(buffer.len(), 3);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let batch = buffer.sample(200, &mut rng);
        let mut seen = std::collections::BTreeSet::new();
        for i in 0..batch.len {
            let r = batch.reward[i];
            seen.insert(r as i32);
            assert!(
                batch.obs[i * OBS_LEN..(i + 1) * OBS_LEN]
                    .iter()
                    .all(|&x| x == r)
            );
            assert_eq!(&batch.action[i * 2..i * 2 + 2], &[r, -r]);
            assert_eq!(batch.next_obs[i * OBS_LEN], r + 1.0);
            assert_eq!(batch.terminal[i], if r > 2.5 { 1.0 } else { 0.0 });
        }
        assert_eq!(seen.into_iter().collect::<Vec<_>>(), vec![2, 3, 4]);
    }
}
