//! The sRGB transfer functions (IEC 61966-2-1): decoding textures on import, encoding film
//! for display.

/// Linear to sRGB-encoded, both in [0, 1] (input clamped).
pub fn encode(linear: f32) -> f32 {
    let x = linear.clamp(0.0, 1.0);
    if x <= 0.003_130_8 { 12.92 * x } else { 1.055 * x.powf(1.0 / 2.4) - 0.055 }
}

/// sRGB-encoded to linear, both in [0, 1] (input clamped).
pub fn decode(encoded: f32) -> f32 {
    let x = encoded.clamp(0.0, 1.0);
    if x <= 0.040_45 { x / 12.92 } else { ((x + 0.055) / 1.055).powf(2.4) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips() {
        for i in 0..=100 {
            let x = i as f32 / 100.0;
            assert!((decode(encode(x)) - x).abs() < 1e-5);
        }
        assert!((encode(1.0) - 1.0).abs() < 1e-6);
        assert_eq!(encode(0.0), 0.0);
    }
}
