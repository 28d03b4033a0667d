//! The rendered image: per pixel the composited colour `I` (premultiplied,
//! background not yet added) and the alpha `1 - T`.

/// An RGBA float image, row 0 at the top.
#[derive(Clone, Debug, PartialEq)]
pub struct Image {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `[I_r, I_g, I_b, 1 - T]` per pixel, row-major.
    pub pixels: Vec<[f32; 4]>,
}

impl Image {
    /// A transparent image.
    pub fn new(width: usize, height: usize) -> Image {
        Image { width, height, pixels: vec![[0.0; 4]; width * height] }
    }

    /// SPEC 6's output pixels: colour `I + T·background`, alpha `1 - T`.
    pub fn over_background(&self, bg: [f32; 3]) -> Vec<[f32; 4]> {
        self.pixels.iter().map(|p| over_background(p, bg)).collect()
    }

    /// SPEC 8's straight (not premultiplied) colour `I / (1 - T)`, 0 where
    /// `T = 1`, with alpha `1 - T`.
    pub fn straight(&self) -> Vec<[f32; 4]> {
        self.pixels.iter().map(straight).collect()
    }
}

/// [`Image::over_background`] of one pixel.
#[inline]
pub fn over_background(p: &[f32; 4], bg: [f32; 3]) -> [f32; 4] {
    let t = 1.0 - p[3];
    [p[0] + t * bg[0], p[1] + t * bg[1], p[2] + t * bg[2], p[3]]
}

/// [`Image::straight`] of one pixel.
#[inline]
pub fn straight(p: &[f32; 4]) -> [f32; 4] {
    if p[3] > 0.0 {
        [p[0] / p[3], p[1] / p[3], p[2] / p[3], p[3]]
    } else {
        [0.0, 0.0, 0.0, 0.0]
    }
}
