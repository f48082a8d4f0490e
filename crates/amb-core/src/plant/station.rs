//! Mode values at one station, copied out of the modal model at start-up: the bridge between
//! modal coordinates C and physical displacement / force at a point of the rotor.

/// φ_k at a station, one per mode.
#[derive(Debug, Clone)]
pub struct StationShape {
    shape: Box<[f64]>,
}

impl StationShape {
    /// From the mode values at the station.
    pub fn new(shape: &[f64]) -> Self {
        StationShape {
            shape: shape.into(),
        }
    }

    /// Physical displacement (or rate) at the station: Σ φ_k·c_k, m (or m/s).
    #[inline]
    pub fn displacement(&self, c: &[f64]) -> f64 {
        self.shape.iter().zip(c).map(|(p, c)| p * c).sum()
    }

    /// Adds the generalized forces of a point force `force_n` at the station: F_k += φ_k·f.
    #[inline]
    pub fn add_force(&self, f: &mut [f64], force_n: f64) {
        for (fk, p) in f.iter_mut().zip(self.shape.iter()) {
            *fk += p * force_n;
        }
    }
}

/// Displacements and rates of a station in both transverse directions.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct StationMotion {
    /// x, m.
    pub x: f64,
    /// y, m.
    pub y: f64,
    /// ẋ, m/s.
    pub x_dot: f64,
    /// ẏ, m/s.
    pub y_dot: f64,
}

impl StationShape {
    /// Motion of the station from the modal state of both planes.
    #[inline]
    pub fn motion(&self, c1: &[f64], c2: &[f64], c1_dot: &[f64], c2_dot: &[f64]) -> StationMotion {
        StationMotion {
            x: self.displacement(c1),
            y: self.displacement(c2),
            x_dot: self.displacement(c1_dot),
            y_dot: self.displacement(c2_dot),
        }
    }
}
