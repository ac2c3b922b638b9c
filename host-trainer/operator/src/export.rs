//! Operator files and flashable images of a flight package: QGroundControl `.plan` and
//! ArduPilot `.waypoints` of each UAV's route in WGS84 through the package's origin, and the
//! package as a raw `.bin` and as Intel HEX at a flash address.
//!
//! Local frame: x east, y north (m), the east-north-up frame of the WGS84 ellipsoid at the
//! origin, mapped to latitude and longitude exactly (through Earth-centred coordinates, the
//! `map_3d` crate, a port of pymap3d): within 1 mm of pymap3d's `enu2geodetic` at 1, 5 and 20 km
//! in five bearings and both hemispheres (test below). A point of the plane is taken at the
//! latitude and longitude under it; mission altitudes stay relative to home.
//!
//! Heights: the package's origin altitude is above the WGS84 ellipsoid; the operator files'
//! absolute altitudes (QGroundControl's `plannedHomePosition`, the `.waypoints` home line,
//! MAVLink frame 0) are above mean sea level, so the home gets H = h − N with N the EGM96 geoid
//! height there (the `egm96` crate's degree-360 spherical-harmonic model, within 3 mm of NGA's
//! published test values). Mission altitudes stay relative to home.

use std::path::{Path, PathBuf};

use ckmfly_firmware::FlightPackage;
use ckmfly_shared::schema::GeoOrigin;
use serde_json::json;

use ckmfly_radio::files::write_folder_atomic;

use crate::ExportError;
use serde::{Deserialize, Serialize};

use crate::flash::FlashTarget;

/// MAVLink commands used in the route files.
const MAV_CMD_NAV_WAYPOINT: u32 = 16;
const MAV_CMD_NAV_RETURN_TO_LAUNCH: u32 = 20;
const MAV_CMD_NAV_TAKEOFF: u32 = 22;
const MAV_CMD_DO_CHANGE_SPEED: u32 = 178;
/// DO_CHANGE_SPEED's speed type: ground speed.
const SPEED_TYPE_GROUND: u32 = 1;
/// MAVLink frames: absolute (home line) and relative to home altitude.
const MAV_FRAME_GLOBAL: u32 = 0;
const MAV_FRAME_GLOBAL_RELATIVE_ALT: u32 = 3;
/// MAVLink frame of items without a position (DO commands).
const MAV_FRAME_MISSION: u32 = 2;
/// MAV_TYPE_QUADROTOR.
const VEHICLE_QUADROTOR: u32 = 2;

/// The autopilot the operator files are for (QGroundControl's `firmwareType`).
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Default,
    Serialize,
    Deserialize,
    strum::Display,
    strum::EnumString,
    strum::VariantArray,
    strum::EnumMessage,
    strum::AsRefStr,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum Autopilot {
    /// PX4 (MAV_AUTOPILOT_PX4 = 12).
    #[default]
    Px4,
    /// ArduPilot / ArduCopter (MAV_AUTOPILOT_ARDUPILOTMEGA = 3).
    Ardupilot,
}

impl Autopilot {
    /// MAV_AUTOPILOT code.
    pub fn mav_autopilot(self) -> u32 {
        match self {
            Autopilot::Px4 => 12,
            Autopilot::Ardupilot => 3,
        }
    }
}

/// Where and for what the files are written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ExportOptions {
    /// Flash address of the package slot.
    pub flash_address: u32,
    /// The flight controller's flash layout the slot is checked against.
    pub target: FlashTarget,
    /// The autopilot of the `.plan`.
    pub autopilot: Autopilot,
}

/// EGM96 geoid height N (m above the WGS84 ellipsoid) at a point: H(MSL) = h(ellipsoid) − N.
pub fn geoid_height_m(lat_deg: f64, lon_deg: f64) -> f64 {
    egm96::egm96_compute_altitude_offset(lat_deg, lon_deg)
}

/// Latitude and longitude (degrees) of local point (x east, y north) m, on the origin's
/// east-north plane.
pub fn local_to_wgs84(origin: &GeoOrigin, x_m: f64, y_m: f64) -> (f64, f64) {
    let lat0 = (origin.lat_e7 as f64 * 1e-7).to_radians();
    let lon0 = (origin.lon_e7 as f64 * 1e-7).to_radians();
    let (lat, lon, _) =
        map_3d::enu2geodetic(x_m, y_m, 0.0, lat0, lon0, 0.0, map_3d::Ellipsoid::WGS84);
    (lat.to_degrees(), lon.to_degrees())
}

/// One UAV's route in WGS84: take-off at the depot, every waypoint, return to launch.
struct GeoRoute {
    home: (f64, f64),
    waypoints: Vec<(f64, f64)>,
    /// Above home (m).
    altitude_m: f64,
    /// Home above mean sea level (EGM96) (m).
    home_altitude_amsl_m: f64,
    acceptance_radius_m: f64,
    speed_m_s: f64,
}

fn geo_route(package: &FlightPackage<'_>, uav: usize) -> Result<GeoRoute, ExportError> {
    let plan = package.plan(uav).ok_or_else(|| ExportError::Package {
        what: "exporting a route".into(),
        why: format!("the package has no UAV {uav}"),
    })?;
    let origin = package.payload().origin;
    let to_geo = |p: [i32; 2]| local_to_wgs84(&origin, p[0] as f64 / 1000.0, p[1] as f64 / 1000.0);
    let home = to_geo(plan.depot_mm);
    Ok(GeoRoute {
        home,
        waypoints: (0..plan.waypoint_count())
            .filter_map(|i| plan.waypoint_mm(i))
            .map(to_geo)
            .collect(),
        altitude_m: plan.altitude_mm as f64 / 1000.0,
        home_altitude_amsl_m: origin.alt_mm as f64 / 1000.0 - geoid_height_m(home.0, home.1),
        acceptance_radius_m: plan.capture_radius_mm as f64 / 1000.0,
        speed_m_s: plan.speed_max_mm_s as f64 / 1000.0,
    })
}

/// QGroundControl plan (JSON, file format version 1) of UAV `uav`'s route.
pub fn qgc_plan(
    package: &FlightPackage<'_>,
    uav: usize,
    autopilot: Autopilot,
) -> Result<serde_json::Value, ExportError> {
    let route = geo_route(package, uav)?;
    let item = |id: usize, command: u32, frame: u32, params: serde_json::Value| {
        json!({
            "AMSLAltAboveTerrain": null,
            "Altitude": route.altitude_m,
            "AltitudeMode": 1,
            "autoContinue": true,
            "command": command,
            "doJumpId": id,
            "frame": frame,
            "params": params,
            "type": "SimpleItem",
        })
    };
    let mut items = vec![
        item(
            1,
            MAV_CMD_NAV_TAKEOFF,
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
            json!([0, 0, 0, null, route.home.0, route.home.1, route.altitude_m]),
        ),
        // The plan's ξ_max, so the autopilot flies the speed the plan was made for.
        item(
            2,
            MAV_CMD_DO_CHANGE_SPEED,
            MAV_FRAME_MISSION,
            json!([SPEED_TYPE_GROUND, route.speed_m_s, -1, 0, 0, 0, 0]),
        ),
    ];
    for (k, (lat, lon)) in route.waypoints.iter().enumerate() {
        items.push(item(
            k + 3,
            MAV_CMD_NAV_WAYPOINT,
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
            json!([
                0,
                route.acceptance_radius_m,
                0,
                null,
                lat,
                lon,
                route.altitude_m
            ]),
        ));
    }
    items.push(item(
        route.waypoints.len() + 3,
        MAV_CMD_NAV_RETURN_TO_LAUNCH,
        MAV_FRAME_MISSION,
        json!([0, 0, 0, 0, 0, 0, 0]),
    ));
    Ok(json!({
        "fileType": "Plan",
        "geoFence": { "circles": [], "polygons": [], "version": 2 },
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": route.speed_m_s,
            "firmwareType": autopilot.mav_autopilot(),
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": route.speed_m_s,
            "items": items,
            "plannedHomePosition": [route.home.0, route.home.1, route.home_altitude_amsl_m],
            "vehicleType": VEHICLE_QUADROTOR,
            "version": 2,
        },
        "rallyPoints": { "points": [], "version": 2 },
        "version": 1,
    }))
}

/// ArduPilot / MAVLink plain-text mission (`QGC WPL 110`, tab separated) of UAV `uav`'s route:
/// line 0 is home (altitude above mean sea level), then take-off, the plan's speed, the
/// waypoints and return to launch, at altitudes relative to home.
pub fn ardupilot_waypoints(package: &FlightPackage<'_>, uav: usize) -> Result<String, ExportError> {
    let route = geo_route(package, uav)?;
    let mut out = String::from("QGC WPL 110\n");
    let mut line = |index: usize,
                    frame: u32,
                    command: u32,
                    p1: f64,
                    p2: f64,
                    lat: f64,
                    lon: f64,
                    alt: f64| {
        let current = u8::from(index == 0);
        // DO_CHANGE_SPEED's third parameter is the throttle, −1 for "no change" (as in the
        // .plan); the others' is 0.
        let p3 = if command == MAV_CMD_DO_CHANGE_SPEED {
            -1
        } else {
            0
        };
        out.push_str(&format!(
            "{index}\t{current}\t{frame}\t{command}\t{p1}\t{p2}\t{p3}\t0\t{lat:.8}\t{lon:.8}\t{alt:.3}\t1\n"
        ));
    };
    let (home_lat, home_lon) = route.home;
    line(
        0,
        MAV_FRAME_GLOBAL,
        MAV_CMD_NAV_WAYPOINT,
        0.0,
        0.0,
        home_lat,
        home_lon,
        route.home_altitude_amsl_m,
    );
    line(
        1,
        MAV_FRAME_GLOBAL_RELATIVE_ALT,
        MAV_CMD_NAV_TAKEOFF,
        0.0,
        0.0,
        0.0,
        0.0,
        route.altitude_m,
    );
    line(
        2,
        MAV_FRAME_MISSION,
        MAV_CMD_DO_CHANGE_SPEED,
        SPEED_TYPE_GROUND as f64,
        route.speed_m_s,
        0.0,
        0.0,
        0.0,
    );
    for (k, &(lat, lon)) in route.waypoints.iter().enumerate() {
        line(
            k + 3,
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
            MAV_CMD_NAV_WAYPOINT,
            0.0,
            route.acceptance_radius_m,
            lat,
            lon,
            route.altitude_m,
        );
    }
    line(
        route.waypoints.len() + 3,
        MAV_FRAME_GLOBAL_RELATIVE_ALT,
        MAV_CMD_NAV_RETURN_TO_LAUNCH,
        0.0,
        0.0,
        0.0,
        0.0,
        0.0,
    );
    Ok(out)
}

/// Bytes per Intel HEX data record.
const HEX_RECORD_BYTES: usize = 32;

/// Intel HEX (I32HEX) of `bytes` placed at `address`: extended linear address records at every
/// 64 KiB boundary, data records that never cross one, end of file.
pub fn intel_hex(bytes: &[u8], address: u32) -> Result<String, ExportError> {
    let end = address as u64 + bytes.len() as u64;
    if end > u32::MAX as u64 + 1 {
        return Err(ExportError::Image(format!(
            "{} bytes at {address:#010x} run past the 32-bit address space",
            bytes.len()
        )));
    }
    let mut records = Vec::new();
    let mut upper: Option<u16> = None;
    let mut at = 0usize;
    while at < bytes.len() {
        let absolute = address as u64 + at as u64;
        let high = (absolute >> 16) as u16;
        if upper != Some(high) {
            records.push(ihex::Record::ExtendedLinearAddress(high));
            upper = Some(high);
        }
        let offset = (absolute & 0xFFFF) as usize;
        let room = 0x1_0000 - offset;
        let take = HEX_RECORD_BYTES.min(room).min(bytes.len() - at);
        records.push(ihex::Record::Data {
            offset: offset as u16,
            value: bytes[at..at + take].to_vec(),
        });
        at += take;
    }
    records.push(ihex::Record::EndOfFile);
    ihex::create_object_file_representation(&records)
        .map_err(|e| ExportError::Image(format!("writing Intel HEX: {e}")))
}

/// The export of a package as (file name, bytes): `package.bin`, `package.hex` (at the flash
/// address, checked against the target's flash) and per UAV `{uav_name(k)}.plan` and
/// `.waypoints`. The package is parsed and validated by the firmware's parser first.
pub fn export_files(
    package_bytes: &[u8],
    options: &ExportOptions,
    uav_name: impl Fn(usize) -> String,
) -> Result<Vec<(PathBuf, Vec<u8>)>, ExportError> {
    let package = ckmfly_firmware::signature::parse_unverified(package_bytes).map_err(|e| {
        ExportError::Package {
            what: "the firmware refuses this package".into(),
            why: e.to_string(),
        }
    })?;
    options
        .target
        .check_slot(options.flash_address, package_bytes.len())
        .map_err(|source| ExportError::Slot {
            address: options.flash_address,
            target: options.target.to_string(),
            source,
        })?;
    let mut files: Vec<(PathBuf, Vec<u8>)> = vec![
        ("package.bin".into(), package_bytes.to_vec()),
        (
            "package.hex".into(),
            intel_hex(package_bytes, options.flash_address)?.into_bytes(),
        ),
    ];
    for uav in 0..package.uav_count() {
        files.push((
            format!("{}.plan", uav_name(uav)).into(),
            ckmfly_types::file::json_pretty(&qgc_plan(&package, uav, options.autopilot)?)
                .into_bytes(),
        ));
        files.push((
            format!("{}.waypoints", uav_name(uav)).into(),
            ardupilot_waypoints(&package, uav)?.into_bytes(),
        ));
    }
    Ok(files)
}

/// The mission index of a one-UAV package's UAV, from the notes `plan` writes ("ckmfly plan:
/// UAV k of n, …"); `None` for other packages.
pub fn mission_uav_index(package_bytes: &[u8]) -> Option<usize> {
    let package = ckmfly_firmware::signature::parse_unverified(package_bytes).ok()?;
    if package.uav_count() != 1 {
        return None;
    }
    let rest = package
        .payload()
        .meta
        .notes
        .strip_prefix("ckmfly plan: UAV ")?;
    rest.split(' ').next()?.parse().ok()
}

/// Writes the export into `out`, whole or not at all: the files are staged beside `out` and
/// renamed into place, so a failure leaves `out` as it was. An existing `out` is replaced
/// (stale files included) only with `force`. Per-UAV files are named for the mission's UAVs:
/// `uav{k}` for the k-th plan of a mission package, and for a package `plan` made for UAV k.
pub fn export_all(
    package_bytes: &[u8],
    out: &Path,
    options: &ExportOptions,
    force: bool,
) -> Result<Vec<PathBuf>, ExportError> {
    let first = mission_uav_index(package_bytes).unwrap_or(0);
    let files = export_files(package_bytes, options, |k| format!("uav{}", first + k))?;
    write_folder_atomic(out, &files, force)?;
    Ok(files.iter().map(|(name, _)| out.join(name)).collect())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::flash::SlotError;
    use ckmfly_radio::files::FolderWriteError;

    #[test]
    fn local_points_land_where_pymap3d_puts_them() {
        // pymap3d 3.2.0 `enu2geodetic(e, n, 0, lat0, lon0, 0, deg=True)` (its own ECEF path, run in
        // Python): origin lat, lon (°), range (m), bearing (° from north), then lat, lon (°).
        #[rustfmt::skip]
        let reference: [(f64, f64, f64, f64, f64, f64); 30] = [
            (48.8566, 2.3522, 1000.0, 0.000, 48.86559223590903, 2.3522),
            (48.8566, 2.3522, 1000.0, 45.000, 48.86295806973277, 2.361837240155636),
            (48.8566, 2.3522, 1000.0, 116.565, 48.85257790828903, 2.364387736922985),
            (48.8566, 2.3522, 1000.0, 200.000, 48.84814995524163, 2.3475399425556143),
            (48.8566, 2.3522, 1000.0, 300.000, 48.861095515670094, 2.3403972774797053),
            (48.8566, 2.3522, 5000.0, 0.000, 48.901561029730416, 2.3522),
            (48.8566, 2.3522, 5000.0, 45.000, 48.8883822112453, 2.4004106165902512),
            (48.8566, 2.3522, 5000.0, 116.565, 48.83647664002801, 2.4131191454445133),
            (48.8566, 2.3522, 5000.0, 200.000, 48.81434777835576, 2.3289153874512016),
            (48.8566, 2.3522, 5000.0, 300.000, 48.879065451021106, 2.2931652579911472),
            (48.8566, 2.3522, 20000.0, 0.000, 49.03644145150733, 2.3522),
            (48.8566, 2.3522, 20000.0, 45.000, 48.98360612432271, 2.54540906448995),
            (48.8566, 2.3522, 20000.0, 116.565, 48.775913594605576, 2.5955828975521875),
            (48.8566, 2.3522, 20000.0, 200.000, 48.68756165279457, 2.2592959784338977),
            (48.8566, 2.3522, 20000.0, 300.000, 48.946279301047404, 2.11574450808311),
            (-33.8688, 151.2093, 1000.0, 0.000, -33.8597844882977, 151.2093),
            (-33.8688, 151.2093, 1000.0, 45.000, -33.8624248350052, 151.2169416337933),
            (-33.8688, 151.2093, 1000.0, 116.565, -33.872831468803184, 151.21896716438644),
            (-33.8688, 151.2093, 1000.0, 200.000, -33.87727174233867, 151.2056031818334),
            (-33.8688, 151.2093, 1000.0, 300.000, -33.86429189043355, 151.19994074448024),
            (-33.8688, 151.2093, 5000.0, 0.000, -33.823722318345645, 151.2093),
            (-33.8688, 151.2093, 5000.0, 45.000, -33.83691938029079, 151.2474968073003),
            (-33.8688, 151.2093, 5000.0, 116.565, -33.88894972807302, 151.25764490250933),
            (-33.8688, 151.2093, 5000.0, 200.000, -33.911157476858264, 151.1908086025504),
            (-33.8688, 151.2093, 5000.0, 300.000, -33.846252319500216, 151.1625135684557),
            (-33.8688, 151.2093, 20000.0, 0.000, -33.6884878519762, 151.2093),
            (-33.8688, 151.2093, 20000.0, 45.000, -33.74120607370719, 151.36191678760105),
            (-33.8688, 151.2093, 20000.0, 116.565, -33.9492843091986, 151.40281541589405),
            (-33.8688, 151.2093, 20000.0, 200.000, -34.038210931269575, 151.13522463428234),
            (-33.8688, 151.2093, 20000.0, 300.000, -33.778502684352446, 151.02230229007648),
        ];
        for (lat0, lon0, range_m, bearing_deg, lat_ref, lon_ref) in reference {
            let origin = GeoOrigin {
                lat_e7: (lat0 * 1e7_f64).round() as i32,
                lon_e7: (lon0 * 1e7_f64).round() as i32,
                alt_mm: 0,
            };
            let (sin, cos) = bearing_deg.to_radians().sin_cos();
            let (lat, lon) = local_to_wgs84(&origin, range_m * sin, range_m * cos);
            // Angles to metres on the ground: 1° of latitude ≈ 111.1 km.
            let north_mm = (lat - lat_ref) * 111_132_000.0;
            let east_mm = (lon - lon_ref) * 111_320_000.0 * lat_ref.to_radians().cos();
            let off_mm = north_mm.hypot(east_mm);
            assert!(
                off_mm <= 1.0,
                "{range_m} m at {bearing_deg}° from ({lat0}, {lon0}): {off_mm:.3} mm off"
            );
        }
    }

    #[test]
    fn intel_hex_round_trips_across_a_64k_boundary() {
        let bytes: Vec<u8> = (0..200u32).map(|i| (i * 7 + 3) as u8).collect();
        let address = 0x0801_FFA0; // 96 bytes before a 64 KiB boundary
        let text = intel_hex(&bytes, address).unwrap();
        let mut upper = 0u32;
        let mut seen = Vec::new();
        for record in ihex::Reader::new(&text) {
            match record.unwrap() {
                ihex::Record::ExtendedLinearAddress(high) => upper = (high as u32) << 16,
                ihex::Record::Data { offset, value } => {
                    seen.push((upper + offset as u32, value));
                }
                ihex::Record::EndOfFile => break,
                other => panic!("unexpected {other:?}"),
            }
        }
        assert_eq!(seen[0].0, address);
        let joined: Vec<u8> = seen.iter().flat_map(|(_, v)| v.clone()).collect();
        assert_eq!(joined, bytes);
        // No record crosses the boundary, and contiguous addresses follow each other.
        for pair in seen.windows(2) {
            assert_eq!(pair[0].0 + pair[0].1.len() as u32, pair[1].0);
            assert_eq!(
                pair[0].0 >> 16,
                (pair[0].0 + pair[0].1.len() as u32 - 1) >> 16
            );
        }
        assert!(text.lines().any(|l| l == ":020000040802F0"), "{text}");
        assert!(matches!(
            intel_hex(&bytes, u32::MAX - 10),
            Err(ExportError::Image(_))
        ));
    }

    /// The demo package moved to an origin whose EGM96 geoid height NGA publishes (`outintpt.dat`
    /// of the EGM96 release: 38.6254730 N, 359.9995000 E, N = 50.066 m), 120 m above the ellipsoid.
    fn package_at_nga_point() -> Vec<u8> {
        let package = ckmfly_firmware::parse(ckmfly_hil::demo::DEMO_PACKAGE).unwrap();
        let mut payload = package.payload().clone();
        payload.origin = GeoOrigin {
            lat_e7: 386_254_730,
            lon_e7: -5_000,
            alt_mm: 120_000,
        };
        let mut slot = vec![0u8; ckmfly_hil::demo::DEMO_PACKAGE.len() + 64];
        let len = ckmfly_shared::encode::encode(&payload, &mut slot).unwrap();
        slot.truncate(len);
        slot
    }

    #[test]
    fn geoid_heights_match_ngas_published_egm96_values() {
        // NGA's EGM96 interpolation test points (lat, lon east, N in m).
        for (lat, lon, n) in [
            (38.628_155, 269.779_155, -31.628),
            (-14.621_217, 305.021_114, -2.969),
            (46.874_319, 102.448_729, -43.575),
            (-23.617_446, 133.874_712, 15.871),
            (38.625_473, 359.999_500, 50.066),
            (-0.466_744, 0.002_300, 17.329),
        ] {
            let got = geoid_height_m(lat, lon);
            assert!((got - n).abs() < 0.01, "({lat}, {lon}): {got} vs {n}");
        }
    }

    /// Both operator files read back by the formats' own rules: QGroundControl's plan-file keys
    /// (`fileType`, `mission.items[].command/frame/params`, `plannedHomePosition` in AMSL) and
    /// MAVLink mission items as `QGC WPL 110` lines (index, current, frame, command, param1–4,
    /// x = lat, y = lon, z = alt, autocontinue).
    #[test]
    fn route_files_round_trip_with_speed_datum_and_autopilot() {
        let bytes = package_at_nga_point();
        let package = ckmfly_firmware::parse(&bytes).unwrap();
        let plan = *package.plan(0).unwrap();
        let origin = package.payload().origin;
        let speed_m_s = plan.speed_max_mm_s as f64 / 1000.0;
        let (home_lat, home_lon) = local_to_wgs84(
            &origin,
            plan.depot_mm[0] as f64 / 1000.0,
            plan.depot_mm[1] as f64 / 1000.0,
        );
        for (autopilot, firmware_type) in [(Autopilot::Px4, 12), (Autopilot::Ardupilot, 3)] {
            let json = qgc_plan(&package, 0, autopilot).unwrap();
            assert_eq!(json["fileType"], "Plan");
            assert_eq!(json["version"], 1);
            let mission = &json["mission"];
            assert_eq!(mission["version"], 2);
            assert_eq!(mission["firmwareType"], firmware_type);
            assert_eq!(mission["vehicleType"], VEHICLE_QUADROTOR);
            let home = mission["plannedHomePosition"].as_array().unwrap();
            assert_eq!(home[0].as_f64().unwrap(), home_lat);
            assert_eq!(home[1].as_f64().unwrap(), home_lon);
            // AMSL: 120 m above the ellipsoid where the geoid is 50.066 m above it.
            let amsl = home[2].as_f64().unwrap();
            assert!((amsl - (120.0 - 50.066)).abs() < 0.05, "{amsl}");
            let items = mission["items"].as_array().unwrap();
            assert_eq!(items.len(), plan.waypoint_count() + 3);
            let commands: Vec<u64> = items
                .iter()
                .map(|i| i["command"].as_u64().unwrap())
                .collect();
            assert_eq!(
                commands[..2],
                [MAV_CMD_NAV_TAKEOFF as u64, MAV_CMD_DO_CHANGE_SPEED as u64]
            );
            assert_eq!(items[1]["frame"], MAV_FRAME_MISSION);
            assert_eq!(items[1]["params"][0], SPEED_TYPE_GROUND);
            assert_eq!(items[1]["params"][1].as_f64().unwrap(), speed_m_s);
            assert_eq!(items[1]["params"][2], -1, "throttle: no change");
            assert_eq!(
                *commands.last().unwrap(),
                MAV_CMD_NAV_RETURN_TO_LAUNCH as u64
            );
            let w = plan.waypoint_mm(3).unwrap();
            let (lat, lon) = local_to_wgs84(&origin, w[0] as f64 / 1000.0, w[1] as f64 / 1000.0);
            // Take-off and the speed come first: waypoint k is item k + 2.
            let item = &items[3 + 2];
            assert_eq!(item["command"], MAV_CMD_NAV_WAYPOINT);
            assert_eq!(item["frame"], MAV_FRAME_GLOBAL_RELATIVE_ALT);
            assert_eq!(item["params"][4].as_f64().unwrap(), lat);
            assert_eq!(item["params"][5].as_f64().unwrap(), lon);
            assert_eq!(
                item["params"][1].as_f64().unwrap(),
                plan.capture_radius_mm as f64 / 1000.0
            );
            assert_eq!(
                item["params"][6].as_f64().unwrap(),
                plan.altitude_mm as f64 / 1000.0
            );
        }
        let text = ardupilot_waypoints(&package, 0).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "QGC WPL 110");
        assert_eq!(lines.len(), 1 + 1 + 2 + plan.waypoint_count() + 1);
        let items: Vec<Vec<f64>> = lines[1..]
            .iter()
            .map(|l| {
                let fields: Vec<f64> = l.split('\t').map(|f| f.parse().unwrap()).collect();
                assert_eq!(fields.len(), 12, "{l}");
                fields
            })
            .collect();
        for (k, item) in items.iter().enumerate() {
            assert_eq!(item[0] as usize, k, "index");
            assert_eq!(item[1], f64::from(u8::from(k == 0)), "current");
            assert_eq!(item[11], 1.0, "autocontinue");
        }
        // Home: absolute (frame 0, mean sea level).
        assert_eq!((items[0][2], items[0][3]), (MAV_FRAME_GLOBAL as f64, 16.0));
        assert!(
            (items[0][10] - (120.0 - 50.066)).abs() < 0.05,
            "{}",
            items[0][10]
        );
        assert_eq!(
            (items[1][3], items[1][10]),
            (22.0, plan.altitude_mm as f64 / 1000.0)
        );
        assert_eq!(
            (
                items[2][2],
                items[2][3],
                items[2][4],
                items[2][5],
                items[2][6]
            ),
            (MAV_FRAME_MISSION as f64, 178.0, 1.0, speed_m_s, -1.0),
            "speed line, throttle −1 (no change) as in the .plan"
        );
        let w = plan.waypoint_mm(3).unwrap();
        let (lat, lon) = local_to_wgs84(&origin, w[0] as f64 / 1000.0, w[1] as f64 / 1000.0);
        let waypoint = &items[3 + 3];
        assert_eq!(
            (waypoint[2], waypoint[3]),
            (MAV_FRAME_GLOBAL_RELATIVE_ALT as f64, 16.0)
        );
        assert!((waypoint[8] - lat).abs() < 1e-8 && (waypoint[9] - lon).abs() < 1e-8);
        assert_eq!(items.last().unwrap()[3], 20.0);
    }

    #[test]
    fn export_refusals_and_failed_writes_leave_the_destination_as_it_was() {
        let root = std::env::temp_dir().join(format!("ckmfly-export-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let dir = root.join("export");
        let options = ExportOptions {
            flash_address: 0x0808_0000,
            target: FlashTarget::Stm32f405,
            autopilot: Autopilot::Px4,
        };
        let mut bytes = ckmfly_hil::demo::DEMO_PACKAGE.to_vec();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        let err = export_all(&bytes, &dir, &options, false).unwrap_err();
        assert!(matches!(err, ExportError::Package { .. }), "{err}");
        assert!(err.to_string().contains("refuses"), "{err}");
        assert!(!dir.exists());
        let files = export_all(ckmfly_hil::demo::DEMO_PACKAGE, &dir, &options, false).unwrap();
        assert_eq!(files.len(), 2 + 2 * 2);
        assert_eq!(
            std::fs::read(&files[0]).unwrap(),
            ckmfly_hil::demo::DEMO_PACKAGE
        );
        let before = |dir: &Path| {
            let mut names: Vec<_> = std::fs::read_dir(dir)
                .unwrap()
                .map(|e| e.unwrap().file_name())
                .collect();
            names.sort();
            names
        };
        std::fs::write(dir.join("uav7.plan"), "stale").unwrap();
        let kept = before(&dir);
        // No --force: refused, nothing touched.
        let err = export_all(ckmfly_hil::demo::DEMO_PACKAGE, &dir, &options, false).unwrap_err();
        assert!(
            matches!(err, ExportError::Folder(FolderWriteError::Exists(_))),
            "{err}"
        );
        assert_eq!(before(&dir), kept);
        // Slots the target cannot hold: refused before anything is written.
        // Each slot, and the refusal it must get.
        type Expected = fn(&SlotError) -> bool;
        let outside: Expected = |e| matches!(e, SlotError::OutsideFlash { .. });
        let misaligned: Expected = |e| matches!(e, SlotError::Misaligned { .. });
        let overlaps: Expected = |e| matches!(e, SlotError::OverlapsImage { .. });
        for (address, problem) in [
            (0u32, outside),
            (0x0808_0001, misaligned),
            (0x2000_0000, outside),
            (0x0800_4000, overlaps),
        ] {
            let options = ExportOptions {
                flash_address: address,
                ..options
            };
            let result = export_all(ckmfly_hil::demo::DEMO_PACKAGE, &dir, &options, true);
            let err = result.unwrap_err();
            assert!(
                matches!(&err, ExportError::Slot { source, .. } if problem(source)),
                "{address:#x}: {err}"
            );
            assert_eq!(before(&dir), kept);
        }
        // A write that fails midway (the staging folder cannot be made) keeps the old export.
        let staging = root.join(format!(".export.partial-{}", std::process::id()));
        std::fs::write(&staging, "in the way").unwrap();
        let err = export_all(ckmfly_hil::demo::DEMO_PACKAGE, &dir, &options, true).unwrap_err();
        assert!(
            matches!(err, ExportError::Folder(FolderWriteError::File(_))),
            "{err}"
        );
        std::fs::remove_file(&staging).unwrap();
        // With --force the folder is replaced whole: the stale file is gone.
        export_all(ckmfly_hil::demo::DEMO_PACKAGE, &dir, &options, true).unwrap();
        assert!(!dir.join("uav7.plan").exists());
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn a_plan_package_of_uav_k_exports_as_uav_k() {
        let package = ckmfly_firmware::parse(ckmfly_hil::demo::DEMO_PACKAGE).unwrap();
        let mut payload = package.payload().clone();
        payload.mission.uavs.truncate(1);
        payload.meta.notes = "ckmfly plan: UAV 1 of 2, 6 targets, planned on the mean";
        let mut slot = vec![0u8; ckmfly_hil::demo::DEMO_PACKAGE.len() + 64];
        let len = ckmfly_shared::encode::encode(&payload, &mut slot).unwrap();
        slot.truncate(len);
        assert_eq!(mission_uav_index(&slot), Some(1));
        assert_eq!(mission_uav_index(ckmfly_hil::demo::DEMO_PACKAGE), None);
    }
}
