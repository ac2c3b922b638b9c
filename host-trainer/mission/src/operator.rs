//! Operator files and flashable images of a flight package: QGroundControl `.plan` and
//! ArduPilot `.waypoints` of each UAV's route in WGS84 through the package's origin, and the
//! package as a raw `.bin` and as Intel HEX at a flash address.
//!
//! Local frame: x east, y north (m) on the tangent plane at the origin, mapped to latitude and
//! longitude with the WGS84 meridian and prime-vertical radii of curvature there. Over 1.1 km
//! from the origin this differs from the WGS84 geodesic by 0.09 m (test below), well inside
//! a capture radius.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use ckmfly_firmware::FlightPackage;
use ckmfly_shared::schema::GeoOrigin;
use serde_json::json;

use ckmfly_radio::files::write_atomic;

/// WGS84 semi-major axis (m).
const WGS84_A_M: f64 = 6_378_137.0;
/// WGS84 flattening.
const WGS84_F: f64 = 1.0 / 298.257_223_563;

/// MAVLink commands used in the route files.
const MAV_CMD_NAV_WAYPOINT: u32 = 16;
const MAV_CMD_NAV_RETURN_TO_LAUNCH: u32 = 20;
const MAV_CMD_NAV_TAKEOFF: u32 = 22;
/// MAVLink frames: absolute (home line) and relative to home altitude.
const MAV_FRAME_GLOBAL: u32 = 0;
const MAV_FRAME_GLOBAL_RELATIVE_ALT: u32 = 3;

/// Latitude and longitude (degrees) of local point (x east, y north) m.
pub fn local_to_wgs84(origin: &GeoOrigin, x_m: f64, y_m: f64) -> (f64, f64) {
    let lat0 = origin.lat_e7 as f64 * 1e-7;
    let lon0 = origin.lon_e7 as f64 * 1e-7;
    let e2 = WGS84_F * (2.0 - WGS84_F);
    let (sin, cos) = lat0.to_radians().sin_cos();
    let w = 1.0 - e2 * sin * sin;
    let meridian_m = WGS84_A_M * (1.0 - e2) / (w * w.sqrt());
    let prime_vertical_m = WGS84_A_M / w.sqrt();
    (
        lat0 + (y_m / meridian_m).to_degrees(),
        lon0 + (x_m / (prime_vertical_m * cos)).to_degrees(),
    )
}

/// One UAV's route in WGS84: take-off at the depot, every waypoint, return to launch.
struct GeoRoute {
    home: (f64, f64),
    waypoints: Vec<(f64, f64)>,
    /// Above home (m).
    altitude_m: f64,
    /// Above the ellipsoid (m).
    home_altitude_m: f64,
    acceptance_radius_m: f64,
    speed_m_s: f64,
}

fn geo_route(package: &FlightPackage<'_>, uav: usize) -> anyhow::Result<GeoRoute> {
    let plan = package
        .plan(uav)
        .with_context(|| format!("package has no UAV {uav}"))?;
    let origin = package.payload().origin;
    let to_geo = |p: [i32; 2]| local_to_wgs84(&origin, p[0] as f64 / 1000.0, p[1] as f64 / 1000.0);
    Ok(GeoRoute {
        home: to_geo(plan.depot_mm),
        waypoints: (0..plan.waypoint_count())
            .filter_map(|i| plan.waypoint_mm(i))
            .map(to_geo)
            .collect(),
        altitude_m: plan.altitude_mm as f64 / 1000.0,
        home_altitude_m: origin.alt_mm as f64 / 1000.0,
        acceptance_radius_m: plan.capture_radius_mm as f64 / 1000.0,
        speed_m_s: plan.speed_max_mm_s as f64 / 1000.0,
    })
}

/// QGroundControl plan (JSON, file format version 1) of UAV `uav`'s route.
pub fn qgc_plan(package: &FlightPackage<'_>, uav: usize) -> anyhow::Result<serde_json::Value> {
    let route = geo_route(package, uav)?;
    let item = |id: usize, command: u32, params: serde_json::Value| {
        json!({
            "AMSLAltAboveTerrain": null,
            "Altitude": route.altitude_m,
            "AltitudeMode": 1,
            "autoContinue": true,
            "command": command,
            "doJumpId": id,
            "frame": MAV_FRAME_GLOBAL_RELATIVE_ALT,
            "params": params,
            "type": "SimpleItem",
        })
    };
    let mut items = vec![item(
        1,
        MAV_CMD_NAV_TAKEOFF,
        json!([0, 0, 0, null, route.home.0, route.home.1, route.altitude_m]),
    )];
    for (k, (lat, lon)) in route.waypoints.iter().enumerate() {
        items.push(item(
            k + 2,
            MAV_CMD_NAV_WAYPOINT,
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
        route.waypoints.len() + 2,
        MAV_CMD_NAV_RETURN_TO_LAUNCH,
        json!([0, 0, 0, 0, 0, 0, 0]),
    ));
    Ok(json!({
        "fileType": "Plan",
        "geoFence": { "circles": [], "polygons": [], "version": 2 },
        "groundStation": "QGroundControl",
        "mission": {
            "cruiseSpeed": route.speed_m_s,
            "firmwareType": 12,
            "globalPlanAltitudeMode": 1,
            "hoverSpeed": route.speed_m_s,
            "items": items,
            "plannedHomePosition": [route.home.0, route.home.1, route.home_altitude_m],
            "vehicleType": 2,
            "version": 2,
        },
        "rallyPoints": { "points": [], "version": 2 },
        "version": 1,
    }))
}

/// ArduPilot / MAVLink plain-text mission (`QGC WPL 110`, tab separated) of UAV `uav`'s route:
/// line 0 is home (absolute altitude), then take-off, the waypoints and return to launch at
/// altitudes relative to home.
pub fn ardupilot_waypoints(package: &FlightPackage<'_>, uav: usize) -> anyhow::Result<String> {
    let route = geo_route(package, uav)?;
    let mut out = String::from("QGC WPL 110\n");
    let mut line = |index: usize,
                    frame: u32,
                    command: u32,
                    p2: f64,
                    lat: f64,
                    lon: f64,
                    alt: f64| {
        let current = u8::from(index == 0);
        out.push_str(&format!(
            "{index}\t{current}\t{frame}\t{command}\t0\t{p2}\t0\t0\t{lat:.8}\t{lon:.8}\t{alt:.3}\t1\n"
        ));
    };
    let (home_lat, home_lon) = route.home;
    line(
        0,
        MAV_FRAME_GLOBAL,
        MAV_CMD_NAV_WAYPOINT,
        0.0,
        home_lat,
        home_lon,
        route.home_altitude_m,
    );
    line(
        1,
        MAV_FRAME_GLOBAL_RELATIVE_ALT,
        MAV_CMD_NAV_TAKEOFF,
        0.0,
        0.0,
        0.0,
        route.altitude_m,
    );
    for (k, &(lat, lon)) in route.waypoints.iter().enumerate() {
        line(
            k + 2,
            MAV_FRAME_GLOBAL_RELATIVE_ALT,
            MAV_CMD_NAV_WAYPOINT,
            route.acceptance_radius_m,
            lat,
            lon,
            route.altitude_m,
        );
    }
    line(
        route.waypoints.len() + 2,
        MAV_FRAME_GLOBAL_RELATIVE_ALT,
        MAV_CMD_NAV_RETURN_TO_LAUNCH,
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
pub fn intel_hex(bytes: &[u8], address: u32) -> anyhow::Result<String> {
    let end = address as u64 + bytes.len() as u64;
    if end > u32::MAX as u64 + 1 {
        bail!(
            "{} bytes at {address:#010x} run past the 32-bit address space",
            bytes.len()
        );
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
        .map_err(|e| anyhow::anyhow!("writing Intel HEX: {e}"))
}

/// The export of a package as (file name, bytes): `package.bin`, `package.hex` (at
/// `flash_address`) and per UAV `{uav_name(k)}.plan` and `.waypoints`. The package is parsed
/// and validated by the firmware's parser first.
pub fn export_files(
    package_bytes: &[u8],
    flash_address: u32,
    uav_name: impl Fn(usize) -> String,
) -> anyhow::Result<Vec<(PathBuf, Vec<u8>)>> {
    let package = ckmfly_firmware::signature::parse_unverified(package_bytes)
        .map_err(|e| anyhow::anyhow!("the firmware refuses this package: {e}"))?;
    let mut files: Vec<(PathBuf, Vec<u8>)> = vec![
        ("package.bin".into(), package_bytes.to_vec()),
        (
            "package.hex".into(),
            intel_hex(package_bytes, flash_address)?.into_bytes(),
        ),
    ];
    for uav in 0..package.uav_count() {
        files.push((
            format!("{}.plan", uav_name(uav)).into(),
            serde_json::to_string_pretty(&qgc_plan(&package, uav)?)?.into_bytes(),
        ));
        files.push((
            format!("{}.waypoints", uav_name(uav)).into(),
            ardupilot_waypoints(&package, uav)?.into_bytes(),
        ));
    }
    Ok(files)
}

/// Writes, into `out`, the package as `package.bin` and `package.hex` (at `flash_address`) and
/// per UAV `uav{k}.plan` and `uav{k}.waypoints`. The package is parsed and validated by the
/// firmware's parser first; nothing is written if it is refused.
pub fn export_all(
    package_bytes: &[u8],
    out: &Path,
    flash_address: u32,
) -> anyhow::Result<Vec<PathBuf>> {
    // Everything is built before the first write: a failure leaves no partial export.
    let files = export_files(package_bytes, flash_address, |k| format!("uav{k}"))?;
    let mut written = Vec::with_capacity(files.len());
    for (name, bytes) in &files {
        let path = out.join(name);
        write_atomic(&path, bytes)?;
        written.push(path);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    const PARIS: GeoOrigin = GeoOrigin {
        lat_e7: 488_566_000,
        lon_e7: 23_522_000,
        alt_mm: 35_000,
    };

    #[test]
    fn a_known_point_lands_where_the_ellipsoid_puts_it() {
        // 1 km east, 500 m south of (48.8566°, 2.3522°). Radii of curvature there, by hand:
        // M = a(1 − e²)/(1 − e² sin²φ)^{3/2} = 6,371,689.39 m, N = a/√(1 − e² sin²φ) =
        // 6,390,278.66 m; Δφ = −500/M rad, Δλ = 1000/(N cos φ) rad.
        let (lat, lon) = local_to_wgs84(&PARIS, 1000.0, -500.0);
        assert!((lat - 48.852_103_878).abs() < 1e-9, "{lat}");
        assert!((lon - 2.365_827_390).abs() < 1e-9, "{lon}");
        // The WGS84 geodesic from the origin, 1,118.03 m at azimuth 116.565° (GeographicLib
        // Direct), ends 0.09 m away: the tangent-plane error at this range.
        assert!((lat - 48.852_103_072).abs() < 2e-6 && (lon - 2.365_826_169).abs() < 2e-6);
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
        assert!(intel_hex(&bytes, u32::MAX - 10).is_err());
    }

    #[test]
    fn route_files_carry_every_waypoint_through_the_origin() {
        let bytes = ckmfly_hil::demo::DEMO_PACKAGE;
        let package = ckmfly_firmware::parse(bytes).unwrap();
        let plan = *package.plan(0).unwrap();
        let origin = package.payload().origin;
        let json = qgc_plan(&package, 0).unwrap();
        let items = json["mission"]["items"].as_array().unwrap();
        assert_eq!(items.len(), plan.waypoint_count() + 2);
        assert_eq!(items[0]["command"], MAV_CMD_NAV_TAKEOFF);
        assert_eq!(
            items.last().unwrap()["command"],
            MAV_CMD_NAV_RETURN_TO_LAUNCH
        );
        let w = plan.waypoint_mm(3).unwrap();
        let (lat, lon) = local_to_wgs84(&origin, w[0] as f64 / 1000.0, w[1] as f64 / 1000.0);
        assert_eq!(items[4]["params"][4].as_f64().unwrap(), lat);
        assert_eq!(items[4]["params"][5].as_f64().unwrap(), lon);
        assert_eq!(
            items[4]["params"][1].as_f64().unwrap(),
            plan.capture_radius_mm as f64 / 1000.0
        );
        let text = ardupilot_waypoints(&package, 0).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "QGC WPL 110");
        assert_eq!(lines.len(), 1 + plan.waypoint_count() + 3);
        // Header, home, take-off, then waypoint k on line k + 3.
        let fields: Vec<&str> = lines[6].split('\t').collect();
        assert_eq!(fields.len(), 12);
        assert_eq!(fields[3], "16");
        assert_eq!(fields[8], format!("{lat:.8}"));
        assert_eq!(fields[9], format!("{lon:.8}"));
    }

    #[test]
    fn a_refused_package_writes_nothing() {
        let dir = std::env::temp_dir().join(format!("ckmfly-export-{}", std::process::id()));
        let mut bytes = ckmfly_hil::demo::DEMO_PACKAGE.to_vec();
        let last = bytes.len() - 1;
        bytes[last] ^= 1;
        let err = format!("{:#}", export_all(&bytes, &dir, 0x0804_0000).unwrap_err());
        assert!(err.contains("refuses"), "{err}");
        assert!(!dir.exists());
        let files = export_all(ckmfly_hil::demo::DEMO_PACKAGE, &dir, 0x0804_0000).unwrap();
        assert_eq!(files.len(), 2 + 2 * 2);
        assert_eq!(
            std::fs::read(&files[0]).unwrap(),
            ckmfly_hil::demo::DEMO_PACKAGE
        );
        let _ = std::fs::remove_dir_all(&dir);
    }
}
