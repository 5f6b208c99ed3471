//! An RGB raster for the PNG figures: filled rectangles, lines, alpha blending and text in the
//! 5 × 7 bitmap font of [`super::font`], written out through [`super::png`]. Coordinates are
//! pixels from the top-left corner; pixel (i, j) covers [i, i + 1) × [j, j + 1) and is painted
//! by a shape that contains its centre (i + ½, j + ½).

use std::path::Path;

use super::{font, png};
use crate::error::Result;

pub type Rgb = [u8; 3];
pub const BLACK: Rgb = [0, 0, 0];
pub const WHITE: Rgb = [255, 255, 255];

/// Horizontal placement of a text about its anchor point.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Align {
    Start,
    Middle,
    End,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Canvas {
    pub width: usize,
    pub height: usize,
    /// Row-major from the top row, 3 bytes per pixel.
    pub rgb: Vec<u8>,
}

impl Canvas {
    pub fn new(width: usize, height: usize, background: Rgb) -> Canvas {
        let mut rgb = Vec::with_capacity(width * height * 3);
        for _ in 0..width * height {
            rgb.extend_from_slice(&background);
        }
        Canvas { width, height, rgb }
    }

    pub fn get(&self, x: usize, y: usize) -> Rgb {
        let k = 3 * (y * self.width + x);
        [self.rgb[k], self.rgb[k + 1], self.rgb[k + 2]]
    }

    /// Paint pixel (x, y) (ignored outside the canvas).
    pub fn put(&mut self, x: i64, y: i64, c: Rgb) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let k = 3 * (y as usize * self.width + x as usize);
            self.rgb[k..k + 3].copy_from_slice(&c);
        }
    }

    /// Pixels whose centres lie in [x0, x1) × [y0, y1), as integer ranges clipped to the canvas.
    fn span(&self, x0: f64, y0: f64, x1: f64, y1: f64) -> (std::ops::Range<i64>, std::ops::Range<i64>) {
        let first = |a: f64| (a - 0.5).ceil().max(0.0) as i64;
        let end = |b: f64, n: usize| ((b - 0.5).ceil().max(0.0) as i64).min(n as i64);
        (first(x0)..end(x1, self.width), first(y0)..end(y1, self.height))
    }

    pub fn fill_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb) {
        let (xs, ys) = self.span(x0.min(x1), y0.min(y1), x0.max(x1), y0.max(y1));
        for y in ys {
            for x in xs.clone() {
                self.put(x, y, c);
            }
        }
    }

    /// Outline of a rectangle, 1 px wide, just inside [x0, x1] × [y0, y1].
    pub fn stroke_rect(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, c: Rgb) {
        self.fill_rect(x0, y0, x1, y0 + 1.0, c);
        self.fill_rect(x0, y1 - 1.0, x1, y1, c);
        self.fill_rect(x0, y0, x0 + 1.0, y1, c);
        self.fill_rect(x1 - 1.0, y0, x1, y1, c);
    }

    /// A line `width` px wide: squares of that side stamped every ¼ px along it.
    pub fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, width: f64, c: Rgb) {
        if !(x0.is_finite() && y0.is_finite() && x1.is_finite() && y1.is_finite()) {
            return;
        }
        let len = ((x1 - x0).powi(2) + (y1 - y0).powi(2)).sqrt();
        let n = (len * 4.0).ceil().clamp(1.0, 1e6) as usize;
        let h = width.max(1.0) / 2.0;
        for k in 0..=n {
            let t = k as f64 / n as f64;
            let (x, y) = (x0 + t * (x1 - x0), y0 + t * (y1 - y0));
            self.fill_rect(x - h, y - h, x + h, y + h, c);
        }
    }

    /// Width of `s` in pixels at `scale` (font pixels per glyph pixel).
    pub fn text_width(s: &str, scale: usize) -> usize {
        (s.chars().count() * font::ADVANCE).saturating_sub(1) * scale
    }

    /// Text with its vertical middle at `y`, placed about `x` as `align` says.
    pub fn text(&mut self, x: f64, y: f64, s: &str, scale: usize, align: Align, c: Rgb) {
        let w = Self::text_width(s, scale) as f64;
        let left = match align {
            Align::Start => x,
            Align::Middle => x - w / 2.0,
            Align::End => x - w,
        }
        .round() as i64;
        let top = (y - 3.5 * scale as f64).round() as i64;
        for (k, ch) in s.chars().enumerate() {
            let rows = font::glyph(ch);
            let gx = left + (k * font::ADVANCE * scale) as i64;
            for (r, bits) in rows.iter().enumerate() {
                for col in 0..5 {
                    if bits & (0x10 >> col) != 0 {
                        for dy in 0..scale as i64 {
                            for dx in 0..scale as i64 {
                                self.put(gx + col * scale as i64 + dx, top + (r * scale) as i64 + dy, c);
                            }
                        }
                    }
                }
            }
        }
    }

    /// Text turned 90° anticlockwise (read from the bottom up), centred on (x, y).
    pub fn text_up(&mut self, x: f64, y: f64, s: &str, scale: usize, c: Rgb) {
        let w = Self::text_width(s, scale);
        let h = 7 * scale;
        let mut t = Canvas::new(w.max(1), h, WHITE);
        // Draw black on white, then copy the ink turned.
        t.text(0.0, 3.5 * scale as f64, s, scale, Align::Start, BLACK);
        let (x0, y0) = ((x - h as f64 / 2.0).round() as i64, (y + w as f64 / 2.0).round() as i64);
        for ty in 0..h {
            for tx in 0..w {
                if t.get(tx, ty) == BLACK {
                    // (tx, ty) → (ty, −tx): the text's left end goes to the bottom.
                    self.put(x0 + ty as i64, y0 - tx as i64 - 1, c);
                }
            }
        }
    }

    /// The PNG file of the canvas.
    pub fn to_png(&self) -> Vec<u8> {
        png::encode_rgb(self.width as u32, self.height as u32, &self.rgb)
    }

    pub fn write_png(&self, path: &Path) -> Result<()> {
        png::write_rgb(path, self.width as u32, self.height as u32, &self.rgb)
    }
}

/// `a` over `b` with opacity `alpha` in [0, 1], rounded to the nearest byte.
pub fn blend(a: Rgb, b: Rgb, alpha: f32) -> Rgb {
    [0, 1, 2].map(|i| (alpha * a[i] as f32 + (1.0 - alpha) * b[i] as f32).round().clamp(0.0, 255.0) as u8)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A filled rectangle paints exactly the pixels whose centres it contains.
    #[test]
    fn fill_rect_paints_pixel_centres_inside() {
        let mut c = Canvas::new(10, 10, WHITE);
        c.fill_rect(1.4, 2.6, 4.5, 5.5, BLACK);
        let n = c.rgb.chunks(3).filter(|p| p == &BLACK).count();
        // x centres 1.5, 2.5, 3.5 (4.5 excluded), y centres 3.5, 4.5: 3 × 2.
        assert_eq!(n, 6);
        assert_eq!(c.get(1, 3), BLACK);
        assert_eq!(c.get(4, 3), WHITE);
    }

    /// Turned text has the ink of the straight text: the same pixel count.
    #[test]
    fn turned_text_keeps_its_ink() {
        let mut a = Canvas::new(80, 80, WHITE);
        a.text(40.0, 40.0, "depth (mm)", 1, Align::Middle, BLACK);
        let mut b = Canvas::new(80, 80, WHITE);
        b.text_up(40.0, 40.0, "depth (mm)", 1, BLACK);
        let ink = |c: &Canvas| c.rgb.chunks(3).filter(|p| p == &BLACK).count();
        assert!(ink(&a) > 50);
        assert_eq!(ink(&a), ink(&b));
    }
}
