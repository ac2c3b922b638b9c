use ckmfly_nn::ModelError;
use ckmfly_sac::error::SacError;
use ckmfly_sac::reward::*;
use ckmfly_types::file::FileError;

#[test]
fn each_term_by_hand() {
    let config = RewardConfig {
        progress_per_m: 2.0,
        link_penalty_per_db: 0.1,
        q_min_dbm: -90.0,
        effort_penalty: 0.5,
        capture_bonus: 7.0,
    };
    // 0.4 m closer, 6 dB under q_min, action (0.6, 0.8) of norm 1, one capture.
    let t = config.terms(10.0, 9.6, Some(-96.0), [0.6, 0.8], 1);
    assert!((t.progress - 0.8).abs() < 1e-12);
    assert!((t.link + 0.6).abs() < 1e-12);
    assert!((t.effort + 0.5).abs() < 1e-6);
    assert_eq!(t.capture, 7.0);
    assert!((t.total() - (0.8 - 0.6 - 0.5 + 7.0)).abs() < 1e-6);
    // Above q_min: no link term; moving away: negative progress; no-fly: charged at −150.
    let t = config.terms(5.0, 5.5, Some(-80.0), [0.0, 0.0], 0);
    assert_eq!(t.link, 0.0);
    assert!((t.progress + 1.0).abs() < 1e-12);
    let t = config.terms(5.0, 5.0, None, [0.0, 0.0], 0);
    assert!((t.link + 6.0).abs() < 1e-12);
}

#[test]
fn config_file_rejects_unknown_and_non_finite() {
    let dir = std::env::temp_dir().join(format!("ckmfly-reward-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("r.json");
    std::fs::write(
        &path,
        serde_json::to_string(&RewardConfig::default()).unwrap(),
    )
    .unwrap();
    assert_eq!(RewardConfig::load(&path).unwrap(), RewardConfig::default());
    std::fs::write(&path, r#"{"progress_per_m":1,"link_penalty_per_db":0.05,"q_min_dbm":-95,"effort_penalty":0.02,"capture_bonus":5,"extra":1}"#).unwrap();
    let err = RewardConfig::load(&path).unwrap_err();
    assert!(
        matches!(&err, SacError::Model(ModelError::File(FileError::Json { path: p, .. })) if *p == path),
        "{err}"
    );
    std::fs::write(&path, r#"{"progress_per_m":1e999,"link_penalty_per_db":0.05,"q_min_dbm":-95,"effort_penalty":0.02,"capture_bonus":5}"#).unwrap();
    let err = RewardConfig::load(&path).unwrap_err();
    assert!(
        matches!(&err, SacError::Model(ModelError::File(_))),
        "{err}"
    );
}
