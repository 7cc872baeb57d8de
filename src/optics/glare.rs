//! Blender's fog-glow glare, as the PoliMi tool's compositor applies it.

use super::conv::Conv2d;

/// Fog-glow glare: `strength` times the fog-glow blur of the excess over a threshold radiance,
/// added. A compositing effect, as in Blender: it adds light and conserves no energy; the
/// physical scattered-light model is the core-halo PSF. Blender's glare node thresholds the
/// composited image, where 1 is the exposure's white; here that is `threshold` times the
/// sequence's full-scale radiance, the same radiance in every frame (a threshold relative to
/// each frame's own maximum would make glare flicker along a sequence).
pub(super) struct Glare {
    /// Share of the full-scale radiance.
    pub(super) threshold: f32,
    pub(super) strength: f32,
    pub(super) conv: Conv2d,
}

impl Glare {
    /// Adds the glow of what lies above `threshold_radiance` (W m^-2 sr^-1).
    pub(super) fn apply(&self, img: &mut [f32], w: usize, h: usize, threshold_radiance: f32) {
        let excess: Vec<f32> = img.iter().map(|&l| (l - threshold_radiance).max(0.0)).collect();
        if excess.iter().all(|&e| e == 0.0) {
            return;
        }
        let glow = self.conv.apply(&excess, w, h);
        img.iter_mut().zip(glow).for_each(|(l, g)| *l += self.strength * g);
    }
}
