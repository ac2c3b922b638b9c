//! The installed command as an operator runs it: from a folder outside the repository, make a
//! key, plan a signed mission with a method that reads shipped files (the kriging bound's
//! calibration), and export a package for a flash target.

use std::path::{Path, PathBuf};
use std::process::Command;

fn ckmfly(dir: &Path, args: &[&str]) -> std::process::Output {
    let output = Command::new(env!("CARGO_BIN_EXE_ckmfly"))
        .args(args)
        .current_dir(dir)
        // Found next to the binary or in the source tree, not through the environment.
        .env_remove("CKMFLY_MODELS")
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "ckmfly {args:?}: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    output
}

fn mission_folder(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ckmfly-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // 16 × 16 cells of 8 m, a 4 × 4 building, a survey of every third free cell.
    let (mut free, mut survey) = (
        Vec::new(),
        String::from("time_s,receiver,x_m,y_m,rss_dbm\n"),
    );
    for r in 0..16 {
        for c in 0..16 {
            let building = (6..10).contains(&r) && (6..10).contains(&c);
            free.push(if building { f32::NAN } else { 0.0 });
            if !building && (r * 16 + c) % 3 == 0 {
                let rss = -60.0 - (r + c) as f32;
                survey += &format!("{},0,{},{},{rss}\n", r * 16 + c, c * 8 + 4, r * 8 + 4);
            }
        }
    }
    let grid = ckmfly_shared::grid::GridSpec::square_cells(0, 0, 16, 16, 8_000);
    let map = ckmfly_radio::map::RadioMap {
        grid,
        rss_dbm: free,
    };
    ckmfly_radio::npy::save_rss_npy(&dir.join("free.npy"), &map).unwrap();
    std::fs::write(dir.join("survey.csv"), survey).unwrap();
    std::fs::write(
        dir.join("targets.csv"),
        "x_m,y_m\n20,100\n100,20\n110,110\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("mission.toml"),
        r#"targets = "targets.csv"
starts_m = [[12, 12], [116, 116]]
actor = ""
autopilot = "ardupilot"

[origin]
lat_deg = 48.85
lon_deg = 2.35
alt_m = 35
alt_datum = "msl"

[ckm]
logs = ["survey.csv"]
free_from = "free.npy"
method = "kriging"

[signing]
key = "operator.key"
"#,
    )
    .unwrap();
    dir
}

#[test]
fn plan_and_export_run_from_a_folder_outside_the_repository() {
    let dir = mission_folder("outside");
    ckmfly(&dir, &["keygen", "--out", "operator.key"]);
    let out = ckmfly(&dir, &["plan", "--config", "mission.toml", "--out", "plan"]);
    let said = String::from_utf8_lossy(&out.stdout);
    assert!(said.contains("UAV 1"), "{said}");
    let trusted = [ckmfly_package::signing::read_public_key(&dir.join("operator.pub")).unwrap()];
    for k in 0..2 {
        let uav = dir.join(format!("plan/uav{k}"));
        let bytes = std::fs::read(uav.join("package.bin")).unwrap();
        let package =
            ckmfly_firmware::parse_signed(&bytes, ckmfly_firmware::Trust::signed_by(&trusted))
                .unwrap();
        // MSL in, ellipsoid in the package: the geoid is about 44.6 m above it at Paris.
        let alt_m = package.payload().origin.alt_mm as f64 / 1000.0;
        assert!((alt_m - 35.0 - 44.6).abs() < 1.0, "{alt_m}");
        let plan: serde_json::Value =
            serde_json::from_slice(&std::fs::read(uav.join(format!("uav{k}.plan"))).unwrap())
                .unwrap();
        assert_eq!(plan["mission"]["firmwareType"], 3);
        let home_amsl = plan["mission"]["plannedHomePosition"][2].as_f64().unwrap();
        assert!((home_amsl - 35.0).abs() < 0.05, "{home_amsl}");
    }
    // Export UAV 1's package for an STM32H743: its files are named for UAV 1; a slot in the
    // image's sector is refused by name and writes nothing.
    ckmfly(
        &dir,
        &[
            "export",
            "--package",
            "plan/uav1/package.bin",
            "--out",
            "export",
            "--target",
            "stm32h743",
            "--flash-address",
            "0x08100000",
        ],
    );
    assert!(dir.join("export/uav1.plan").exists() && !dir.join("export/uav0.plan").exists());
    let refused = Command::new(env!("CARGO_BIN_EXE_ckmfly"))
        .args([
            "export",
            "--package",
            "plan/uav1/package.bin",
            "--out",
            "export2",
        ])
        .args(["--target", "stm32h743", "--flash-address", "0x08000000"])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&refused.stderr);
    assert!(
        !refused.status.success() && err.contains("overlaps the flight image"),
        "{err}"
    );
    assert!(!dir.join("export2").exists());
    let negative = Command::new(env!("CARGO_BIN_EXE_ckmfly"))
        .args([
            "export",
            "--package",
            "plan/uav1/package.bin",
            "--flash-address",
            "-1",
        ])
        .current_dir(&dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&negative.stderr);
    assert!(err.contains("is not a 32-bit address"), "{err}");
    // --max-detour overrides the mission file's budget, checked as the file's field is.
    let budget = |value: &str, out: &str| {
        Command::new(env!("CARGO_BIN_EXE_ckmfly"))
            .args([
                "plan",
                "--config",
                "mission.toml",
                "--max-detour",
                value,
                "--out",
                out,
            ])
            .current_dir(&dir)
            .output()
            .unwrap()
    };
    let too_long = budget("5", "plan-too-long");
    let err = String::from_utf8_lossy(&too_long.stderr);
    assert!(
        !too_long.status.success() && err.contains("routing.max_detour"),
        "{err}"
    );
    assert!(!dir.join("plan-too-long").exists());
    assert!(budget("0", "plan-shortest").status.success());
    let _ = std::fs::remove_dir_all(&dir);
}

fn ckmfly_refused(dir: &Path, args: &[&str]) -> String {
    let output = Command::new(env!("CARGO_BIN_EXE_ckmfly"))
        .args(args)
        .current_dir(dir)
        .env_remove("CKMFLY_MODELS")
        .output()
        .unwrap();
    assert!(!output.status.success(), "ckmfly {args:?} succeeded");
    format!(
        "{}{}",
        String::from_utf8_lossy(&output.stdout),
        String::from_utf8_lossy(&output.stderr)
    )
}

/// The operator's day with numbered, windowed packages: every package gets its own number
/// from the counter beside the key, `verify` says what the aircraft would, a re-plan numbers
/// on, a key rotation hands the numbers on, and bad input writes nothing.
#[test]
fn signed_packages_are_numbered_windowed_and_verified_as_the_aircraft_would() {
    let dir = mission_folder("signed");
    ckmfly(&dir, &["keygen", "--out", "operator.key"]);
    ckmfly(
        &dir,
        &[
            "plan",
            "--config",
            "mission.toml",
            "--out",
            "plan",
            "--valid-for",
            "2h",
        ],
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("plan/plan.json")).unwrap()).unwrap();
    let sequences: Vec<u64> = (0..2)
        .map(|k| summary["uavs"][k]["signed"]["sequence"].as_u64().unwrap())
        .collect();
    assert_eq!(sequences, [1, 2]);
    let from = summary["uavs"][0]["signed"]["valid_from"].as_str().unwrap();
    let until = summary["uavs"][0]["signed"]["valid_until"]
        .as_str()
        .unwrap();
    let said = ckmfly(
        &dir,
        &[
            "verify",
            "plan/uav0/package.bin",
            "--trusted-keys",
            "operator.pub",
        ],
    );
    let said = String::from_utf8_lossy(&said.stdout);
    assert!(
        said.contains("would fly it") && said.contains(until),
        "{said}"
    );
    let parse = |t: &str| {
        std::time::SystemTime::UNIX_EPOCH
            + std::time::Duration::from_secs(
                ckmfly_package::signing::parse_valid_from(t)
                    .unwrap()
                    .duration_since(std::time::UNIX_EPOCH)
                    .unwrap()
                    .as_secs(),
            )
    };
    assert_eq!(
        parse(until).duration_since(parse(from)).unwrap().as_secs(),
        2 * 3600
    );
    for (args, error) in [
        (
            vec!["--time", "2000-01-01T00:00:00Z"],
            "error=not-yet-valid",
        ),
        (vec!["--time", "2100-01-01T00:00:00Z"], "error=expired"),
        (vec!["--highest-sequence", "2"], "error=rolled-back"),
        (
            vec!["--retired-keys", "operator.pub"],
            "error=retired-signer",
        ),
    ] {
        let mut all = vec![
            "verify",
            "plan/uav0/package.bin",
            "--trusted-keys",
            "operator.pub",
        ];
        all.extend(args);
        let said = ckmfly_refused(&dir, &all);
        assert!(said.contains(error), "{all:?}: {said}");
    }
    // A re-plan numbers on; the old packages are then older than the aircraft's highest.
    ckmfly(
        &dir,
        &[
            "plan",
            "--config",
            "mission.toml",
            "--out",
            "plan",
            "--force",
        ],
    );
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("plan/plan.json")).unwrap()).unwrap();
    assert_eq!(summary["uavs"][1]["signed"]["sequence"], 4);
    // Rotation: the new key goes on from the old counter, with a trust record the aircraft
    // applies; the old key signs nothing more.
    ckmfly(
        &dir,
        &[
            "keygen",
            "--out",
            "operator2.key",
            "--continue-from",
            "operator.key",
        ],
    );
    let said = ckmfly(
        &dir,
        &[
            "export",
            "--package",
            "plan/uav0/package.bin",
            "--out",
            "export2",
            "--sign-key",
            "operator2.key",
        ],
    );
    assert!(String::from_utf8_lossy(&said.stdout).contains("sequence 6"));
    let said = ckmfly(
        &dir,
        &[
            "verify",
            "export2/package.bin",
            "--trusted-keys",
            "operator.pub",
            "--key-update",
            "operator2.trust.bin",
            "--highest-sequence",
            "4",
        ],
    );
    assert!(
        String::from_utf8_lossy(&said.stdout).contains("key update operator2.trust.bin: applied")
    );
    let said = ckmfly_refused(
        &dir,
        &[
            "export",
            "--package",
            "plan/uav0/package.bin",
            "--out",
            "export3",
            "--sign-key",
            "operator.key",
        ],
    );
    assert!(said.contains("was replaced by"), "{said}");
    assert!(!dir.join("export3").exists());
    // Bad input: a window that ends before it starts, a missing or corrupt counter, a key
    // others can read. Named, and nothing written, no number taken.
    let counter = std::fs::read(dir.join("operator2.counter")).unwrap();
    // A signed plan that must be refused with `why`, writing nothing.
    let plan_refused = |extra: &[&str], why: &str| {
        let mut args = vec![
            "plan",
            "--config",
            "mission.toml",
            "--out",
            "plan-bad",
            "--sign-key",
            "operator2.key",
        ];
        args.extend_from_slice(extra);
        let said = ckmfly_refused(&dir, &args);
        assert!(said.contains(why), "{args:?}: {said}");
    };
    plan_refused(
        &["--valid-from", "2026-12-21T06:00:00Z", "--valid-for", "0s"],
        "at least one second",
    );
    std::fs::rename(dir.join("operator2.counter"), dir.join("kept.counter")).unwrap();
    plan_refused(&[], "operator2.counter is missing");
    std::fs::write(dir.join("operator2.counter"), "next = 7").unwrap();
    plan_refused(&[], "is not a ckmfly sequence counter");
    std::fs::rename(dir.join("kept.counter"), dir.join("operator2.counter")).unwrap();
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let key = dir.join("operator2.key");
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o640)).unwrap();
        plan_refused(&[], "readable by others");
        std::fs::set_permissions(&key, std::fs::Permissions::from_mode(0o600)).unwrap();
    }
    assert!(!dir.join("plan-bad").exists());
    assert_eq!(
        std::fs::read(dir.join("operator2.counter")).unwrap(),
        counter
    );
    // The secret is never printed: no command's output holds the key file's base64 body.
    let secret = std::fs::read_to_string(dir.join("operator2.key")).unwrap();
    let body = secret.lines().nth(1).unwrap();
    let said = ckmfly(&dir, &["keygen", "--out", "operator3.key"]);
    assert!(!String::from_utf8_lossy(&said.stdout).contains(body));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The library enums on the command line: kebab-case names parse, and a wrong one is refused
/// with every variant listed (the binary has no unit-test target: BENCHMARKS.md, "Build times").
#[test]
fn enum_flags_take_kebab_names_and_list_every_variant() {
    let dir = std::env::temp_dir();
    let err = ckmfly_refused(&dir, &["route", "--method", "nope"]);
    assert!(
        err.contains("invalid value 'nope'")
            && err.contains("gat-three-opt")
            && err.contains("ils"),
        "{err}"
    );
    let help = ckmfly(&dir, &["route", "--help"]);
    let help = String::from_utf8_lossy(&help.stdout);
    assert!(help.contains("distance-only"), "{help}");
    let err = ckmfly_refused(&dir, &["plan", "--config", "x.toml", "--method", "Kriging"]);
    assert!(
        err.contains("invalid value 'Kriging'") && err.contains("kriging"),
        "{err}"
    );
}
