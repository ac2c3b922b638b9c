//! The mission file `ckmfly plan --config` reads (TOML, or JSON by extension). Paths in it are
//! relative to the file's own folder. Every field is checked before any work starts, and an
//! error names the file, the line (from the TOML parser) or the field.
//!
//! ```toml
//! targets = "targets.csv"              # CSV x_m,y_m or JSON [[x, y], …]
//! starts_m = [[30, 30], [480, 480]]    # one per UAV (its depot)
//! autopilot = "px4"                    # or ardupilot: the .plan files' firmwareType
//! flash_target = "stm32f405"           # or stm32f427 | stm32h743 | mps2-an386
//!
//! [origin]                             # WGS84 of the CKM grid's south-west corner
//! lat_deg = 48.8738
//! lon_deg = 2.295
//! alt_m = 35.0
//! alt_datum = "ellipsoid"              # or msl (EGM96); the package keeps the ellipsoid
//!
//! [signing]                            # optional: sign every package
//! key = "operator.key"                 # `ckmfly keygen`; numbers from operator.counter
//! valid_for = "6h"                     # the packages' validity window (default 6h)
//! valid_from = "2026-12-21T06:00:00Z"  # its start (default: when planned)
//!
//! [ckm]
//! logs = ["logs/day1.csv", "flights/uav0.ckrl"]  # or: completed = "ckm/lower.npy"
//! free_from = "buildings_free.npy"     # finite cells are flyable (sets the grid)
//! method = "auto"                      # or nearest | idw | kriging | regression | diffusion |
//!                                      # trend-kriging | geo-unet (last two: heights, stations_m)
//!
//! [routing]
//! planner = "fronts"                   # P0 over the leg fronts (default); order-only |
//!                                      # distance-only
//! p0 = "budget"                        # the best worst link within max_detour; or lambda
//! max_detour = 0.20                    # at most 20 % longer than the shortest tour
//!
//! [limits]                             # defaults: what the shipped actor was trained at
//! speed_max_m_s = 10.0
//! ```

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use ckmfly_ckm::build::CompletionMethod;
use ckmfly_fronts::p0::{P0Form, P0FormError};
use ckmfly_fronts::promise::CalibrationWorld;
use ckmfly_package::build::FlightLimits;
use ckmfly_package::signing::SigningError;
use ckmfly_route::objective::ObjectiveKind;
use ckmfly_route::plan::{Method, Partition, Planner};

use crate::error::{FieldError, MissionError};

/// Where the planning CKM comes from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CkmSource {
    /// Measurement logs (CSV) and aircraft flight RSS logs (`.ckrl`) to accumulate.
    #[serde(default)]
    pub logs: Vec<PathBuf>,
    /// Or an already completed CKM (`.npy`, dBm, NaN = no-fly), e.g. `build-ckm`'s lower.npy.
    #[serde(default)]
    pub completed: Option<PathBuf>,
    /// A grid whose finite cells are flyable; sets rows and columns (logs only).
    #[serde(default)]
    pub free_from: Option<PathBuf>,
    /// Grid rows without `free_from`.
    #[serde(default = "default_cells")]
    pub rows: u16,
    /// Grid columns without `free_from`.
    #[serde(default = "default_cells")]
    pub cols: u16,
    /// Cell size (m).
    #[serde(default = "default_cell_m")]
    pub cell_m: f64,
    /// Completion method: auto (the default: the best method for what is given, see
    /// [`CompletionMethod::resolve`]), nearest, idw, kriging, regression, diffusion,
    /// trend-kriging or geo-unet (both need `heights` and `stations_m`; no spread, so they plan
    /// on the mean).
    #[serde(default)]
    pub method: CompletionMethod,
    /// Surface heights on the CKM grid (`.npy`, m, buildings and terrain; the frame of the
    /// stations' heights and the flight altitude), for trend-kriging and geo-unet.
    #[serde(default)]
    pub heights: Option<PathBuf>,
    /// Base stations (x, y, z m), for trend-kriging and geo-unet.
    #[serde(default)]
    pub stations_m: Vec<[f64; 3]>,
    /// Training folder of the learned methods [default: models/ckm-diffusion or -regression].
    #[serde(default)]
    pub model: Option<PathBuf>,
    /// Diffusion samples.
    #[serde(default = "default_samples")]
    pub samples: usize,
    /// Seed of the samples.
    #[serde(default)]
    pub seed: u64,
    /// Plan on the calibrated lower bound at this confidence: the truth lies above it on this
    /// share of the unobserved cells of the calibration maps, in every band of distance to the
    /// data (`conformal.json` beside the method's weights, from `ckmfly calibrate-bound`).
    #[serde(default = "default_confidence")]
    pub confidence: f64,
    /// Plan on mean − z·spread instead, uncalibrated (0: the mean).
    #[serde(default)]
    pub z: Option<f32>,
    /// Which calibration states each tour's worst link in `plan.json`: `"ray-traced"` (the
    /// default: ray-traced cities, the physics closest to a real one) or `"procedural"` (the
    /// project's procedural cities, the demo's world).
    #[serde(default)]
    pub path_calibration: CalibrationWorld,
}

fn default_cells() -> u16 {
    64
}
fn default_cell_m() -> f64 {
    8.0
}
fn default_samples() -> usize {
    8
}
fn default_confidence() -> f64 {
    0.95
}

/// WGS84 position of the local frame's origin (the CKM grid's south-west corner).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OriginConfig {
    /// Latitude (degrees).
    pub lat_deg: f64,
    /// Longitude (degrees).
    pub lon_deg: f64,
    /// Altitude of the frame's ground (m), in `alt_datum`.
    #[serde(default)]
    pub alt_m: f64,
    /// What `alt_m` is measured from: `"ellipsoid"` (WGS84, the default; what GNSS reports)
    /// or `"msl"` (mean sea level, EGM96; what maps give). The package always carries the
    /// ellipsoidal height; the operator files get mean sea level.
    #[serde(default)]
    pub alt_datum: AltitudeDatum,
}

/// The reference of an altitude.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AltitudeDatum {
    /// Above the WGS84 ellipsoid.
    #[default]
    Ellipsoid,
    /// Above mean sea level (the EGM96 geoid).
    Msl,
}

impl OriginConfig {
    /// The origin's height above the WGS84 ellipsoid (m).
    pub fn ellipsoid_alt_m(&self) -> f64 {
        match self.alt_datum {
            AltitudeDatum::Ellipsoid => self.alt_m,
            AltitudeDatum::Msl => {
                self.alt_m + ckmfly_operator::export::geoid_height_m(self.lat_deg, self.lon_deg)
            }
        }
    }
}

/// Which form of P0 the front planner solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum P0FormName {
    /// The best worst link within `max_detour` of the shortest tour (the default).
    Budget,
    /// The least length − λ·(worst link), λ = `lambda_m_per_db`.
    Lambda,
}

/// How targets are split, ordered and joined.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RoutingConfig {
    /// fronts (P0 over the leg fronts: order and corridors together), order-only (the order
    /// by `method` on `objective`, shortest legs) or distance-only.
    #[serde(default = "default_planner")]
    pub planner: Planner,
    /// The front planner's P0: budget (the best worst link within `max_detour`) or lambda.
    #[serde(default = "default_p0")]
    pub p0: P0FormName,
    /// Extra length the budget form may fly, as a fraction of the shortest tour.
    #[serde(default = "default_max_detour")]
    pub max_detour: f64,
    /// kmeans, balanced or makespan.
    #[serde(default = "default_partition")]
    pub partition: Partition,
    /// The order-only planner's objective: bottleneck (P0: length − λ·worst link), mean-link
    /// or distance.
    #[serde(default = "default_objective")]
    pub objective: ObjectiveKind,
    /// λ (m/dB) of the lambda form and of the order-only objectives.
    #[serde(default = "default_lambda")]
    pub lambda_m_per_db: f64,
    /// Ordering method (see `ckmfly route --help`; the GAT methods need weights the planner
    /// does not load).
    #[serde(default = "default_order")]
    pub method: Method,
    /// Wall-time bound of the local search per UAV (ms).
    #[serde(default = "default_time_limit")]
    pub time_limit_ms: u64,
    /// Seed.
    #[serde(default)]
    pub seed: u64,
}

fn default_planner() -> Planner {
    Planner::DEFAULT
}
fn default_p0() -> P0FormName {
    match P0Form::DEFAULT {
        P0Form::Budget { .. } => P0FormName::Budget,
        P0Form::Lambda { .. } => P0FormName::Lambda,
    }
}
fn default_max_detour() -> f64 {
    match P0Form::DEFAULT {
        P0Form::Budget { max_detour } => max_detour,
        P0Form::Lambda { .. } => 0.10,
    }
}
fn default_partition() -> Partition {
    Partition::Kmeans
}
fn default_objective() -> ObjectiveKind {
    ObjectiveKind::Bottleneck
}
fn default_lambda() -> f64 {
    10.0
}
fn default_order() -> Method {
    Method::DEFAULT
}
fn default_time_limit() -> u64 {
    50
}

impl Default for RoutingConfig {
    fn default() -> Self {
        RoutingConfig {
            planner: default_planner(),
            p0: default_p0(),
            max_detour: default_max_detour(),
            partition: default_partition(),
            objective: default_objective(),
            lambda_m_per_db: default_lambda(),
            method: default_order(),
            time_limit_ms: default_time_limit(),
            seed: 0,
        }
    }
}

impl RoutingConfig {
    /// The P0 the front planner solves.
    pub fn p0_form(&self) -> P0Form {
        match self.p0 {
            P0FormName::Budget => P0Form::Budget {
                max_detour: self.max_detour,
            },
            P0FormName::Lambda => P0Form::Lambda {
                lambda_m_per_db: self.lambda_m_per_db,
            },
        }
    }
}

/// Limits as the mission file spells them (every field optional).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// Altitude (m).
    pub altitude_m: f64,
    /// Capture radius (m).
    pub capture_radius_m: f64,
    /// ξ_max (m/s).
    pub speed_max_m_s: f64,
    /// a_max (m/s²).
    pub accel_max_m_s2: f64,
    /// Control period (s).
    pub control_period_s: f64,
    /// Battery capacity at take-off (Wh): with the firmware's landing reserve and the
    /// airframe's power model it bounds how far one flight can go (`survey-plan --budget-m`).
    pub battery_wh: f64,
}

impl LimitsConfig {
    /// Energy the firmware keeps in reserve at the depot (Wh): its low-battery return starts
    /// above it.
    pub fn reserve_wh() -> f64 {
        ckmfly_firmware::control::ControllerConfig::default().battery_reserve_mwh as f64 / 1000.0
    }

    /// The farthest one flight goes on the battery in still air (m), at the best steady speed
    /// up to ξ_max by the HIL's power model.
    pub fn endurance_m(&self) -> f64 {
        ckmfly_hil::plant::PlantParams::default()
            .still_air_range_m(self.battery_wh - Self::reserve_wh(), self.speed_max_m_s)
    }
}

impl Default for LimitsConfig {
    fn default() -> Self {
        let d = FlightLimits::default();
        LimitsConfig {
            altitude_m: d.altitude_m,
            capture_radius_m: d.capture_radius_m,
            speed_max_m_s: d.speed_max_m_s,
            accel_max_m_s2: d.accel_max_m_s2,
            control_period_s: d.control_period_s,
            battery_wh: ckmfly_hil::plant::PlantParams::default().battery_capacity_wh,
        }
    }
}

impl From<LimitsConfig> for FlightLimits {
    fn from(l: LimitsConfig) -> Self {
        FlightLimits {
            altitude_m: l.altitude_m,
            capture_radius_m: l.capture_radius_m,
            speed_max_m_s: l.speed_max_m_s,
            accel_max_m_s2: l.accel_max_m_s2,
            control_period_s: l.control_period_s,
        }
    }
}

/// Everything `ckmfly plan` needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanConfig {
    /// Inspection targets file (CSV `x_m,y_m` or JSON).
    pub targets: PathBuf,
    /// One start (= depot) per UAV (m, local frame).
    pub starts_m: Vec<[f64; 2]>,
    /// WGS84 origin of the local frame.
    pub origin: OriginConfig,
    /// Planning CKM.
    pub ckm: CkmSource,
    /// Routing.
    #[serde(default)]
    pub routing: RoutingConfig,
    /// Flight limits.
    #[serde(default)]
    pub limits: LimitsConfig,
    /// Trained SAC actor folder (`actor_float.json`) to fly the legs; `""` (the default) flies
    /// the firmware's proportional law along the via-points, which keeps the planned corridors
    /// better than the shipped actor (BENCHMARKS.md, "Planning over leg fronts").
    #[serde(default = "default_actor")]
    pub actor: PathBuf,
    /// Flash address of the package slot, for the Intel HEX files.
    #[serde(default = "default_flash_address")]
    pub flash_address: u32,
    /// The flight controller whose flash the slot is checked against.
    #[serde(default)]
    pub flash_target: ckmfly_operator::flash::FlashTarget,
    /// The autopilot the `.plan` files are for.
    #[serde(default)]
    pub autopilot: ckmfly_operator::export::Autopilot,
    /// Signs every package with the operator's key (`[signing] key = "operator.key"`); an
    /// image built to trust only signed packages flies nothing else.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signing: Option<SigningConfig>,
}

/// Package signing.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SigningConfig {
    /// The operator's Ed25519 key (PKCS#8 PEM, `ckmfly keygen`); its sequence counter is the
    /// `.counter` file beside it.
    pub key: PathBuf,
    /// How long the packages may fly, from `valid_from` (`6h`, `90m`, `2days`) [default: 6h].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub valid_for: Option<String>,
    /// When the window starts, RFC 3339 UTC (`2026-12-21T06:00:00Z`) [default: when planned].
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub valid_from: Option<String>,
}

impl SigningConfig {
    /// Signing with `key` and the default window.
    pub fn with_key(key: PathBuf) -> Self {
        SigningConfig {
            key,
            valid_for: None,
            valid_from: None,
        }
    }

    /// The validity window the packages get (refused by name if it cannot be read).
    pub fn validity(&self) -> Result<ckmfly_shared::signature::Validity, SigningError> {
        use ckmfly_package::signing;
        let valid_for = match &self.valid_for {
            Some(text) => signing::parse_valid_for(text)?,
            None => signing::DEFAULT_VALID_FOR,
        };
        let from = self
            .valid_from
            .as_deref()
            .map(signing::parse_valid_from)
            .transpose()?;
        signing::window(from, valid_for)
    }

    /// The key, its counter checked, ready to sign with this window.
    pub fn signer(&self) -> Result<ckmfly_package::signing::Signer, SigningError> {
        ckmfly_package::signing::Signer::open(&self.key, self.validity()?)
    }
}

fn default_actor() -> PathBuf {
    PathBuf::new()
}
/// The package slot `ckmfly export` also defaults to: 512 KiB into an STM32F4's flash, the
/// sector flashing commands in the README write (the QEMU image's slot is 0x0030_0000).
pub fn default_flash_address() -> u32 {
    0x0808_0000
}

fn in_range(field: &str, value: f64, lo: f64, hi: f64, unit: &str) -> Result<(), FieldError> {
    if !(value.is_finite() && (lo..=hi).contains(&value)) {
        let problem = format!("must lie in {lo}..={hi} {unit}");
        return Err(FieldError::with_value(field, value, problem.trim_end()));
    }
    Ok(())
}

impl PlanConfig {
    /// Reads a mission file (`.json` as JSON, anything else as TOML); relative paths are made
    /// relative to the file's folder.
    pub fn load(path: &Path) -> Result<Self, MissionError> {
        let text = ckmfly_types::file::read_to_string(path)?;
        let syntax = |why: String| MissionError::MissionSyntax {
            path: path.to_path_buf(),
            why,
        };
        let mut config: PlanConfig = if path.extension().is_some_and(|e| e == "json") {
            serde_json::from_str(&text).map_err(|e| syntax(e.to_string()))?
        } else {
            toml::from_str(&text).map_err(|e| syntax(e.to_string()))?
        };
        let base = path.parent().unwrap_or(Path::new(""));
        config.rebase(base);
        config
            .validate()
            .map_err(|source| MissionError::MissionField {
                path: path.to_path_buf(),
                source,
            })?;
        Ok(config)
    }

    /// Calls `f` on every file path the mission names (empty ones, such as `actor = ""`, are
    /// not paths and are skipped).
    fn for_each_path(&mut self, mut f: impl FnMut(&mut PathBuf)) {
        let signing = self.signing.as_mut().map(|s| &mut s.key);
        let ckm = &mut self.ckm;
        std::iter::once(&mut self.targets)
            .chain(signing)
            .chain(ckm.logs.iter_mut())
            .chain(
                [
                    &mut ckm.completed,
                    &mut ckm.free_from,
                    &mut ckm.model,
                    &mut ckm.heights,
                ]
                .into_iter()
                .flatten(),
            )
            .chain(std::iter::once(&mut self.actor))
            .filter(|p| !p.as_os_str().is_empty())
            .for_each(&mut f);
    }

    /// Makes every relative path relative to `base`. The actor and the models are named from
    /// the working folder by default (`models/…`, found by the shipped-model search); a
    /// mission file that names its own keeps them relative to itself.
    pub fn rebase(&mut self, base: &Path) {
        self.for_each_path(|p| {
            if p.is_relative() {
                *p = base.join(&*p);
            }
        });
    }

    /// The same mission with every path written relative to `dir` (the folder a record such
    /// as `plan.json` is written to), so the record names the mission's files wherever the
    /// folders are moved together and holds no working folder of the machine that planned it.
    /// A path with no common ancestor below the filesystem root stays absolute.
    pub fn relative_to(&self, dir: &Path) -> PlanConfig {
        let mut c = self.clone();
        let dir = std::path::absolute(dir).unwrap_or_else(|_| dir.to_path_buf());
        c.for_each_path(|p| {
            if let Some(rel) = relative_path(p, &dir) {
                *p = rel;
            }
        });
        c
    }

    /// Checks every field against what the pipeline and the aircraft accept; the error names
    /// the field.
    pub fn validate(&self) -> Result<(), FieldError> {
        if let Some(signing) = &self.signing {
            signing
                .validity()
                .map_err(|e| FieldError::new("[signing]", e.to_string()))?;
        }
        if self.starts_m.is_empty() {
            return Err(FieldError::new(
                "starts_m",
                "give one start per UAV, none given",
            ));
        }
        if self.starts_m.len() > ckmfly_shared::schema::MAX_UAVS {
            let problem = format!(
                "{} UAVs, at most {}",
                self.starts_m.len(),
                ckmfly_shared::schema::MAX_UAVS
            );
            return Err(FieldError::new("starts_m", problem));
        }
        for (k, s) in self.starts_m.iter().enumerate() {
            if !s.iter().all(|v| v.is_finite()) {
                let field = format!("starts_m[{k}]");
                return Err(FieldError::with_value(
                    field,
                    format!("{s:?}"),
                    "not finite",
                ));
            }
        }
        in_range("origin.lat_deg", self.origin.lat_deg, -89.0, 89.0, "°")?;
        in_range("origin.lon_deg", self.origin.lon_deg, -180.0, 180.0, "°")?;
        in_range("origin.alt_m", self.origin.alt_m, -500.0, 9000.0, "m")?;
        validate_ckm(&self.ckm)?;
        validate_routing(&self.routing)?;
        validate_limits(&self.limits)
    }
}

/// The `[ckm]` section: one source of the map, the geometry a method needs, grid and bound.
fn validate_ckm(c: &CkmSource) -> Result<(), FieldError> {
    match (c.logs.is_empty(), &c.completed) {
        (true, None) => {
            let problem = "give `logs` (measurement logs) or `completed` (a .npy)";
            return Err(FieldError::new("ckm", problem));
        }
        (false, Some(_)) => {
            return Err(FieldError::new(
                "ckm",
                "give `logs` or `completed`, not both",
            ));
        }
        _ => {}
    }
    if matches!(
        c.method,
        CompletionMethod::TrendKriging | CompletionMethod::GeoUnet
    ) && (c.heights.is_none() || c.stations_m.is_empty())
    {
        let problem = "needs ckm.heights and ckm.stations_m";
        return Err(FieldError::with_value("ckm.method", c.method, problem));
    }
    for (k, s) in c.stations_m.iter().enumerate() {
        if !s.iter().all(|v| v.is_finite()) {
            let field = format!("ckm.stations_m[{k}]");
            return Err(FieldError::with_value(
                field,
                format!("{s:?}"),
                "not finite",
            ));
        }
    }
    in_range("ckm.cell_m", c.cell_m, 0.1, 100.0, "m")?;
    if c.free_from.is_none() && (c.rows < 2 || c.cols < 2) {
        let value = format!("{}×{}", c.rows, c.cols);
        return Err(FieldError::with_value(
            "ckm.rows / ckm.cols",
            value,
            "at least 2×2",
        ));
    }
    if !(1..=64).contains(&c.samples) {
        return Err(FieldError::with_value(
            "ckm.samples",
            c.samples,
            "must lie in 1..=64",
        ));
    }
    match c.z {
        Some(z) => in_range("ckm.z", z as f64, 0.0, 5.0, "")?,
        None => {
            ckmfly_types::Confidence::new(c.confidence).map_err(|_| {
                let (lo, hi) = ckmfly_types::Confidence::RANGE;
                let rule = format!("must lie in ({lo}, {hi})");
                FieldError::with_value("ckm.confidence", c.confidence, rule)
            })?;
        }
    }
    Ok(())
}

/// The `[routing]` section: P0's settings, a method the planner runs, the time limit.
fn validate_routing(r: &RoutingConfig) -> Result<(), FieldError> {
    // Both forms' settings are checked, whichever is chosen: a budget below the shortest
    // tour cannot be flown, and is refused, not relaxed.
    let p0 = |e: P0FormError| {
        FieldError::with_value(format!("routing.{}", e.setting()), e.value(), e.rule())
    };
    P0Form::lambda(r.lambda_m_per_db).map_err(p0)?;
    P0Form::budget(r.max_detour).map_err(p0)?;
    if r.method.needs_gat() {
        let problem =
            "needs the GAT weights; the planner takes ils, exact, greedy, distance-only or random";
        return Err(FieldError::with_value("routing.method", r.method, problem));
    }
    if !(1..=600_000).contains(&r.time_limit_ms) {
        let (field, value) = ("routing.time_limit_ms", r.time_limit_ms);
        return Err(FieldError::with_value(
            field,
            value,
            "must lie in 1..=600000",
        ));
    }
    Ok(())
}

/// The `[limits]` section, within the bounds the firmware's parser enforces.
fn validate_limits(l: &LimitsConfig) -> Result<(), FieldError> {
    use ckmfly_firmware::bounds;
    let mm = |(lo, hi): (i32, i32)| (lo as f64 / 1000.0, hi as f64 / 1000.0);
    let (lo, hi) = mm(bounds::ALTITUDE_MM);
    in_range("limits.altitude_m", l.altitude_m, lo, hi, "m")?;
    let (lo, hi) = mm(bounds::CAPTURE_RADIUS_MM);
    in_range("limits.capture_radius_m", l.capture_radius_m, lo, hi, "m")?;
    let (lo, hi) = mm(bounds::SPEED_MAX_MM_S);
    in_range("limits.speed_max_m_s", l.speed_max_m_s, lo, hi, "m/s")?;
    let (lo, hi) = mm(bounds::ACCEL_MAX_MM_S2);
    in_range("limits.accel_max_m_s2", l.accel_max_m_s2, lo, hi, "m/s²")?;
    let (lo, hi) = bounds::CONTROL_PERIOD_US;
    in_range(
        "limits.control_period_s",
        l.control_period_s,
        lo as f64 * 1e-6,
        hi as f64 * 1e-6,
        "s",
    )?;
    // Above the reserve, and no more than a large multirotor carries.
    in_range(
        "limits.battery_wh",
        l.battery_wh,
        LimitsConfig::reserve_wh() + 1.0,
        5_000.0,
        "Wh",
    )?;
    Ok(())
}

/// `p`'s components with `.` dropped and `name/..` folded (lexically, as `absolute` leaves them).
fn normal_components(p: &Path) -> Vec<std::path::Component<'_>> {
    use std::path::Component;
    let mut parts: Vec<Component<'_>> = Vec::new();
    for c in p.components() {
        match c {
            Component::CurDir => {}
            Component::ParentDir if matches!(parts.last(), Some(Component::Normal(_))) => {
                parts.pop();
            }
            c => parts.push(c),
        }
    }
    parts
}

/// `path` relative to the absolute folder `base` (lexically: `..` steps up from `base` to the
/// deepest common ancestor), or `None` when they share nothing below the filesystem root or
/// `path` is empty.
pub fn relative_path(path: &Path, base: &Path) -> Option<PathBuf> {
    use std::path::Component;
    if path.as_os_str().is_empty() {
        return None;
    }
    let path = std::path::absolute(path).ok()?;
    let (to, from) = (normal_components(&path), normal_components(base));
    let common = to.iter().zip(&from).take_while(|(a, b)| a == b).count();
    // Only the root (and a Windows prefix) in common: an unrelated place, kept absolute.
    let roots = to
        .iter()
        .take_while(|c| matches!(c, Component::RootDir | Component::Prefix(_)))
        .count();
    if common <= roots {
        return None;
    }
    let mut rel = PathBuf::new();
    for _ in common..from.len() {
        rel.push("..");
    }
    for c in &to[common..] {
        rel.push(c.as_os_str());
    }
    Some(rel)
}
