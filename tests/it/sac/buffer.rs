use ckmfly_sac::buffer::*;
use ckmfly_sac::env::Transition;
use ckmfly_sac::error::SacError;
use ckmfly_shared::observation::OBS_LEN;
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

#[test]
fn bytes_round_trip_exactly_and_refuse_a_cut_file() {
    let mut buffer = ReplayBuffer::new(4);
    for r in 0..6 {
        buffer.push(t(r as f32 * 0.7));
    }
    let bytes = buffer.to_bytes();
    let back = ReplayBuffer::from_bytes(&bytes).unwrap();
    assert_eq!(back, buffer);
    assert_eq!(back.to_bytes(), bytes);
    for bad in [&bytes[..bytes.len() - 1], b"nope"] {
        assert!(matches!(
            ReplayBuffer::from_bytes(bad),
            Err(SacError::Buffer(_))
        ));
    }
}
