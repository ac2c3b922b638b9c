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

fn mission_folder() -> PathBuf {
    let dir = std::env::temp_dir().join(format!("ckmfly-outside-{}", std::process::id()));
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
    let dir = mission_folder();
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
