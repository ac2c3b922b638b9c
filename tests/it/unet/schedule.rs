use ckmfly_unet::schedule::*;

#[test]
fn schedule_by_hand() {
    let s = Schedule::default();
    assert_eq!(s.beta.len(), 1000);
    assert!((s.beta[0] - 1e-4).abs() < 1e-15 && (s.beta[999] - 0.02).abs() < 1e-15);
    assert!((s.alpha_bar[0] - (1.0 - 1e-4)).abs() < 1e-15);
    assert!((s.alpha_bar[1] - (1.0 - 1e-4) * (1.0 - (1e-4 + 0.0199 / 999.0))).abs() < 1e-15);
    // ᾱ_T ≈ 4e-5: the last step is almost pure noise.
    assert!(s.alpha_bar[999] < 1e-4 && s.alpha_bar[999] > 1e-5);
    let ts = s.ddim_timesteps(20);
    assert_eq!((ts.len(), ts[0], ts[19]), (20, 999, 0));
    assert!(ts.windows(2).all(|w| w[0] > w[1]));
}
