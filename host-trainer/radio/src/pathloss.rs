//! Path-loss models: 3GPP TR 38.901 Table 7.4.1-1 (UMa, UMi street canyon) and TR 36.777
//! Annex B aerial UE (UMa-AV, UMi-AV). Distances in metres, frequency in GHz, loss in dB.

use serde::{Deserialize, Serialize};

/// Speed of light (m/s).
pub const SPEED_OF_LIGHT_M_S: f64 = 299_792_458.0;

/// Which scenario's formulas.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PathLossModel {
    /// TR 38.901 UMa (terrestrial UE, h_UT ≤ 22.5 m).
    Uma,
    /// TR 38.901 UMi street canyon (terrestrial UE, h_UT ≤ 22.5 m).
    Umi,
    /// TR 36.777 UMa-AV (aerial UE, 22.5 m < h_UT ≤ 300 m).
    UmaAerial,
    /// TR 36.777 UMi-AV (aerial UE, 22.5 m < h_UT ≤ 300 m).
    UmiAerial,
}

/// Geometry of one link.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Link {
    /// Horizontal distance (m).
    pub d2d_m: f64,
    /// Base-station antenna height (m).
    pub h_bs_m: f64,
    /// UE (UAV) height (m).
    pub h_ut_m: f64,
    /// Carrier frequency (GHz).
    pub fc_ghz: f64,
}

impl Link {
    /// 3-D distance (m), at least 1 m.
    pub fn d3d_m(&self) -> f64 {
        (self.d2d_m.powi(2) + (self.h_bs_m - self.h_ut_m).powi(2))
            .sqrt()
            .max(1.0)
    }
}

/// Free-space path loss (dB): 32.45 + 20 log10(fc/GHz) + 20 log10(d/m).
pub fn free_space_db(d3d_m: f64, fc_ghz: f64) -> f64 {
    32.45 + 20.0 * fc_ghz.log10() + 20.0 * d3d_m.max(1.0).log10()
}

/// Breakpoint distance d'_BP = 4 h'_BS h'_UT f_c / c with effective heights h − 1 m (m).
pub fn breakpoint_m(link: &Link) -> f64 {
    let h_e = 1.0;
    4.0 * (link.h_bs_m - h_e).max(0.0) * (link.h_ut_m - h_e).max(0.0) * link.fc_ghz * 1e9
        / SPEED_OF_LIGHT_M_S
}

impl PathLossModel {
    /// Line-of-sight path loss (dB).
    pub fn los_db(self, link: &Link) -> f64 {
        let d3 = link.d3d_m();
        let fc = link.fc_ghz;
        let dh2 = (link.h_bs_m - link.h_ut_m).powi(2);
        match self {
            PathLossModel::Uma | PathLossModel::Umi => {
                let (a, b, c) = match self {
                    PathLossModel::Uma => (28.0, 22.0, 9.0),
                    _ => (32.4, 21.0, 9.5),
                };
                let bp = breakpoint_m(link);
                if link.d2d_m <= bp {
                    a + b * d3.log10() + 20.0 * fc.log10()
                } else {
                    a + 40.0 * d3.log10() + 20.0 * fc.log10() - c * (bp * bp + dh2).log10()
                }
            }
            PathLossModel::UmaAerial => 28.0 + 22.0 * d3.log10() + 20.0 * fc.log10(),
            PathLossModel::UmiAerial => {
                let h = link.h_ut_m.max(1.0);
                free_space_db(d3, fc)
                    .max(30.9 + (22.25 - 0.5 * h.log10()) * d3.log10() + 20.0 * fc.log10())
            }
        }
    }

    /// Non-line-of-sight path loss (dB), never below the LoS value.
    pub fn nlos_db(self, link: &Link) -> f64 {
        let d3 = link.d3d_m();
        let fc = link.fc_ghz;
        let h = link.h_ut_m;
        let nlos = match self {
            PathLossModel::Uma => 13.54 + 39.08 * d3.log10() + 20.0 * fc.log10() - 0.6 * (h - 1.5),
            PathLossModel::Umi => 22.4 + 35.3 * d3.log10() + 21.3 * fc.log10() - 0.3 * (h - 1.5),
            PathLossModel::UmaAerial => {
                -17.5
                    + (46.0 - 7.0 * h.max(1.0).log10()) * d3.log10()
                    + 20.0 * (40.0 * std::f64::consts::PI * fc / 3.0).log10()
            }
            PathLossModel::UmiAerial => {
                32.4 + (43.2 - 7.6 * h.max(1.0).log10()) * d3.log10() + 20.0 * fc.log10()
            }
        };
        nlos.max(self.los_db(link))
    }

    /// Shadow-fading standard deviation (dB) for LoS or NLoS.
    pub fn shadow_sigma_db(self, los: bool, h_ut_m: f64) -> f64 {
        match (self, los) {
            (PathLossModel::Uma, true) | (PathLossModel::Umi, true) => 4.0,
            (PathLossModel::Uma, false) => 6.0,
            (PathLossModel::Umi, false) => 7.82,
            (PathLossModel::UmaAerial, true) => 4.64 * (-0.0066 * h_ut_m).exp(),
            (PathLossModel::UmaAerial, false) => 6.0,
            (PathLossModel::UmiAerial, true) => (5.0 * (-0.01 * h_ut_m).exp()).max(2.0),
            (PathLossModel::UmiAerial, false) => 8.0,
        }
    }

    /// Shadowing decorrelation distance (m), TR 38.901 Table 7.5-6 (UMa 37/50 m, UMi 10/13 m).
    pub fn decorrelation_m(self, los: bool) -> f64 {
        match (self, los) {
            (PathLossModel::Uma | PathLossModel::UmaAerial, true) => 37.0,
            (PathLossModel::Uma | PathLossModel::UmaAerial, false) => 50.0,
            (PathLossModel::Umi | PathLossModel::UmiAerial, true) => 10.0,
            (PathLossModel::Umi | PathLossModel::UmiAerial, false) => 13.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) {
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }

    #[test]
    fn uma_los_below_breakpoint_by_hand() {
        // d2D = 100, hBS = 25, hUT = 1.5, fc = 3.5: d3D = √(100² + 23.5²) = 102.7242.
        let link = Link {
            d2d_m: 100.0,
            h_bs_m: 25.0,
            h_ut_m: 1.5,
            fc_ghz: 3.5,
        };
        let d3: f64 = (100.0f64 * 100.0 + 23.5 * 23.5).sqrt();
        // d'BP = 4 · 24 · 0.5 · 3.5e9 / c = 560.4 m > 100 m.
        close(
            breakpoint_m(&link),
            4.0 * 24.0 * 0.5 * 3.5e9 / SPEED_OF_LIGHT_M_S,
        );
        close(
            PathLossModel::Uma.los_db(&link),
            28.0 + 22.0 * d3.log10() + 20.0 * 3.5f64.log10(),
        );
        // ≈ 28 + 44.253 + 10.881 = 83.13 dB.
        assert!((PathLossModel::Uma.los_db(&link) - 83.134).abs() < 0.01);
    }

    #[test]
    fn uma_los_beyond_breakpoint_by_hand() {
        let link = Link {
            d2d_m: 1_000.0,
            h_bs_m: 25.0,
            h_ut_m: 1.5,
            fc_ghz: 3.5,
        };
        let bp = breakpoint_m(&link);
        let d3: f64 = (1_000.0f64.powi(2) + 23.5f64.powi(2)).sqrt();
        let expected = 28.0 + 40.0 * d3.log10() + 20.0 * 3.5f64.log10()
            - 9.0 * (bp * bp + 23.5 * 23.5).log10();
        close(PathLossModel::Uma.los_db(&link), expected);
    }

    #[test]
    fn nlos_formulas_by_hand() {
        let link = Link {
            d2d_m: 200.0,
            h_bs_m: 25.0,
            h_ut_m: 1.5,
            fc_ghz: 3.5,
        };
        let d3: f64 = (200.0f64.powi(2) + 23.5f64.powi(2)).sqrt();
        close(
            PathLossModel::Uma.nlos_db(&link),
            13.54 + 39.08 * d3.log10() + 20.0 * 3.5f64.log10(),
        );
        close(
            PathLossModel::Umi.nlos_db(&link),
            22.4 + 35.3 * d3.log10() + 21.3 * 3.5f64.log10(),
        );
        // Aerial UMa at 40 m: −17.5 + (46 − 7·log10 40)·log10 d3 + 20·log10(40π·3.5/3).
        let air = Link {
            d2d_m: 300.0,
            h_bs_m: 25.0,
            h_ut_m: 40.0,
            fc_ghz: 3.5,
        };
        let d3a = (300.0f64.powi(2) + 15.0f64.powi(2)).sqrt();
        let expected = -17.5
            + (46.0 - 7.0 * 40.0f64.log10()) * d3a.log10()
            + 20.0 * (40.0 * std::f64::consts::PI * 3.5 / 3.0).log10();
        close(PathLossModel::UmaAerial.nlos_db(&air), expected);
    }

    #[test]
    fn nlos_never_below_los_and_loss_grows_with_distance() {
        for model in [
            PathLossModel::Uma,
            PathLossModel::Umi,
            PathLossModel::UmaAerial,
            PathLossModel::UmiAerial,
        ] {
            let mut last = 0.0;
            for d in [20.0, 50.0, 100.0, 300.0, 800.0, 2_000.0] {
                let link = Link {
                    d2d_m: d,
                    h_bs_m: 25.0,
                    h_ut_m: 40.0,
                    fc_ghz: 3.5,
                };
                let (los, nlos) = (model.los_db(&link), model.nlos_db(&link));
                assert!(nlos >= los);
                assert!(los > last, "{model:?} at {d}");
                last = los;
            }
        }
    }

    #[test]
    fn free_space_by_hand() {
        // 1 km at 3.5 GHz: 32.45 + 10.88 + 60 = 103.33 dB.
        assert!((free_space_db(1_000.0, 3.5) - 103.331).abs() < 0.01);
    }
}
