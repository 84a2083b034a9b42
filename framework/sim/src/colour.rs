//! Colours: linear RGB in [0, 1], and random draws for instances and situations.

use rand::Rng;

/// An RGB colour with components in [0, 1] (used directly as display values: the renderer
/// applies no gamma, which keeps flat-shaded renders simple and reproducible).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rgb(pub [f32; 3]);

impl Rgb {
    /// A colour from f64 components, clamped into [0, 1].
    pub fn from_f64(c: [f64; 3]) -> Self {
        Self(c.map(|x| x.clamp(0.0, 1.0) as f32))
    }

    /// A colour from hue (degrees), saturation and value in [0, 1].
    pub fn from_hsv(h: f64, s: f64, v: f64) -> Self {
        let h = h.rem_euclid(360.0) / 60.0;
        let c = v * s;
        let x = c * (1.0 - (h % 2.0 - 1.0).abs());
        let (r, g, b) = match h as u32 {
            0 => (c, x, 0.0),
            1 => (x, c, 0.0),
            2 => (0.0, c, x),
            3 => (0.0, x, c),
            4 => (x, 0.0, c),
            _ => (c, 0.0, x),
        };
        let m = v - c;
        Self::from_f64([r + m, g + m, b + m])
    }

    /// A saturated colour of random hue, the way object instances and situations draw them.
    pub fn random(rng: &mut impl Rng) -> Self {
        Self::from_hsv(
            rng.random_range(0.0..360.0),
            rng.random_range(0.45..0.9),
            rng.random_range(0.45..0.95),
        )
    }

    /// The colour as 8-bit values.
    pub fn to_u8(self) -> [u8; 3] {
        self.0.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hsv_primaries() {
        assert_eq!(Rgb::from_hsv(0.0, 1.0, 1.0).to_u8(), [255, 0, 0]);
        assert_eq!(Rgb::from_hsv(120.0, 1.0, 1.0).to_u8(), [0, 255, 0]);
        assert_eq!(Rgb::from_hsv(240.0, 1.0, 0.5).to_u8(), [0, 0, 128]);
    }
}
