//! Uniform replay buffer (ring, flat f32 storage).

use crate::error::SacError;
use ckmfly_shared::observation::OBS_LEN;
use rand::Rng;

use crate::env::Transition;
use crate::model::ACTION_LEN;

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

/// Floats per stored transition: observation, action, reward, next observation, terminal.
const TRANSITION_FLOATS: usize = 2 * OBS_LEN + ACTION_LEN + 2;
const BUFFER_MAGIC: &[u8; 4] = b"CKRB";

/// Ring buffer of transitions.
#[derive(Debug, Clone, PartialEq)]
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

    /// The buffer as bytes, for an exact resume: `CKRB`, then capacity, next write index and
    /// length as u64, then each transition (observation, action, reward, next observation,
    /// terminal as 0/1) as little-endian f32.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(28 + self.items.len() * TRANSITION_FLOATS * 4);
        out.extend_from_slice(BUFFER_MAGIC);
        for v in [self.capacity, self.next, self.items.len()] {
            out.extend_from_slice(&(v as u64).to_le_bytes());
        }
        for t in &self.items {
            let terminal = [if t.terminal { 1.0f32 } else { 0.0 }];
            for v in t
                .obs
                .iter()
                .chain(&t.action)
                .chain(std::iter::once(&t.reward))
                .chain(&t.next_obs)
                .chain(&terminal)
            {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        out
    }

    /// The buffer [`Self::to_bytes`] wrote; a wrong length or layout is an error.
    pub fn from_bytes(bytes: &[u8]) -> Result<Self, SacError> {
        if !(bytes.len() >= 28 && &bytes[..4] == BUFFER_MAGIC) {
            return Err(SacError::Buffer("not a replay buffer file".into()));
        }
        let word = |k: usize| -> usize {
            let mut b = [0u8; 8];
            b.copy_from_slice(&bytes[4 + 8 * k..12 + 8 * k]);
            u64::from_le_bytes(b) as usize
        };
        let (capacity, next, len) = (word(0), word(1), word(2));
        let row = TRANSITION_FLOATS * 4;
        if !(capacity >= 1
            && len <= capacity
            && next < capacity
            && Some(bytes.len() - 28) == len.checked_mul(row))
        {
            return Err(SacError::Buffer(format!(
                "the file holds {} bytes of rows for {len} transitions of {row} bytes \
                 (capacity {capacity}, next {next})",
                bytes.len() - 28
            )));
        }
        let items = bytes[28..]
            .chunks_exact(row)
            .map(|chunk| {
                let f: Vec<f32> = chunk
                    .chunks_exact(4)
                    .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                    .collect();
                let mut obs = [0.0; OBS_LEN];
                let mut next_obs = [0.0; OBS_LEN];
                obs.copy_from_slice(&f[..OBS_LEN]);
                let action = [f[OBS_LEN], f[OBS_LEN + 1]];
                let reward = f[OBS_LEN + 2];
                next_obs.copy_from_slice(&f[OBS_LEN + 3..2 * OBS_LEN + 3]);
                Transition {
                    obs,
                    action,
                    reward,
                    next_obs,
                    terminal: f[2 * OBS_LEN + 3] != 0.0,
                }
            })
            .collect();
        Ok(ReplayBuffer {
            capacity,
            items,
            next,
        })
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
