//! The local metric frame: a spherical Mercator projection scaled to be true at the
//! region's centre latitude (x east, y north, metres, origin at the centre).
//!
//! Mercator is conformal, so shapes and angles are exact everywhere; its scale drifts away from
//! the centre latitude by `cos(lat0) / cos(lat)` (0.14 % at 5 km north of 60 deg N), which
//! [`Projection::scale_at`] returns so patches can be cut at exact metric size.

/// Earth radius of the spherical Mercator (WGS 84 semi-major axis), metres.
pub const EARTH_RADIUS_M: f64 = 6_378_137.0;

/// Local conformal projection around `(lat0, lon0)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    pub lat0: f64,
    pub lon0: f64,
    /// `EARTH_RADIUS_M * cos(lat0)`: metres per radian along the centre parallel.
    k: f64,
    /// Mercator ordinate of `lat0` (radians).
    m0: f64,
}

fn merc(lat_rad: f64) -> f64 {
    (std::f64::consts::FRAC_PI_4 + lat_rad / 2.0).tan().ln()
}

impl Projection {
    /// A projection true at `lat0` with origin `(lat0, lon0)` (degrees). `lat0` is clamped to
    /// +-85 deg.
    pub fn new(lat0: f64, lon0: f64) -> Self {
        let lat0 = lat0.clamp(-85.0, 85.0);
        let k = EARTH_RADIUS_M * lat0.to_radians().cos();
        Projection { lat0, lon0, k, m0: merc(lat0.to_radians()) }
    }

    /// `(lat, lon)` degrees -> `(x east, y north)` metres.
    pub fn forward(&self, lat: f64, lon: f64) -> [f64; 2] {
        let mut dlon = lon - self.lon0;
        if dlon > 180.0 {
            dlon -= 360.0;
        } else if dlon < -180.0 {
            dlon += 360.0;
        }
        let lat = lat.clamp(-89.9, 89.9);
        [self.k * dlon.to_radians(), self.k * (merc(lat.to_radians()) - self.m0)]
    }

    /// `(x, y)` metres -> `(lat, lon)` degrees.
    pub fn inverse(&self, x: f64, y: f64) -> (f64, f64) {
        let lat = 2.0 * (y / self.k + self.m0).exp().atan() - std::f64::consts::FRAC_PI_2;
        (lat.to_degrees(), self.lon0 + (x / self.k).to_degrees())
    }

    /// Projected metres per true metre at projected northing `y` (1 at the centre).
    pub fn scale_at(&self, y: f64) -> f64 {
        let (lat, _) = self.inverse(0.0, y);
        self.lat0.to_radians().cos() / lat.to_radians().cos()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_metric_scale() {
        let p = Projection::new(60.17, 24.94);
        for &(lat, lon) in &[(60.17, 24.94), (60.2, 25.0), (59.9, 24.5)] {
            let [x, y] = p.forward(lat, lon);
            let (a, b) = p.inverse(x, y);
            assert!((a - lat).abs() < 1e-9 && (b - lon).abs() < 1e-9);
        }
        // 0.001 deg of latitude ~ 111.3 m (spherical earth: R * pi / 180 / 1000)
        let [_, y] = p.forward(60.171, 24.94);
        let true_m = EARTH_RADIUS_M * 0.001f64.to_radians();
        assert!((y / p.scale_at(y / 2.0) - true_m).abs() < 0.01, "{y} {true_m}");
        let [x, _] = p.forward(60.17, 24.941);
        assert!((x - true_m * 60.17f64.to_radians().cos()).abs() < 1e-6);
    }
}
