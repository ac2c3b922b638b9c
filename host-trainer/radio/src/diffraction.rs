//! Single knife-edge diffraction, ITU-R P.526-15 eq. 31.

/// Diffraction loss J(ν) in dB: 6.9 + 20 log10(√((ν − 0.1)² + 1) + ν − 0.1) for ν > −0.78, else 0.
pub fn knife_edge_loss_db(nu: f64) -> f64 {
    if nu <= -0.78 {
        return 0.0;
    }
    let t = nu - 0.1;
    6.9 + 20.0 * ((t * t + 1.0).sqrt() + t).log10()
}

/// Fresnel–Kirchhoff parameter ν = h √(2/λ · (1/d1 + 1/d2)) for an edge `h_m` above the ray.
pub fn fresnel_nu(h_m: f64, d1_m: f64, d2_m: f64, wavelength_m: f64) -> f64 {
    let (d1, d2) = (d1_m.max(1e-3), d2_m.max(1e-3));
    h_m * (2.0 / wavelength_m * (1.0 / d1 + 1.0 / d2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn known_values() {
        // Grazing edge (ν = 0): ≈ 6.0 dB; ν = 1: ≈ 13.9 dB; ν = 2.4: ≈ 20.6 dB (P.526 fig. 9).
        assert!((knife_edge_loss_db(0.0) - 6.03).abs() < 0.05);
        assert!((knife_edge_loss_db(1.0) - 13.9).abs() < 0.1);
        assert!((knife_edge_loss_db(2.4) - 20.6).abs() < 0.2);
        assert_eq!(knife_edge_loss_db(-1.0), 0.0);
    }

    #[test]
    fn nu_by_hand() {
        // h = 10 m, d1 = d2 = 100 m, λ = 0.0857 m (3.5 GHz): ν = 10 · √(2/0.0857 · 0.02) = 6.83.
        let nu = fresnel_nu(10.0, 100.0, 100.0, 0.085_655);
        assert!((nu - 6.833).abs() < 0.01, "{nu}");
    }
}
