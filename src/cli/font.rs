//! A tiny 5x7 bitmap font for the labels `ocray compare` draws into its
//! panel, so the picture needs no font files or font crates.
//!
//! Covers A–Z, 0–9, space and `| - x . = ( ) : , % + /`; other lower-case
//! letters are drawn as their capitals, and anything else as a box, so a
//! missing glyph is visible instead of silently vanishing.

/// Glyph width in font pixels.
pub const GLYPH_W: usize = 5;
/// Glyph height in font pixels.
pub const GLYPH_H: usize = 7;
/// Horizontal advance per character in font pixels (glyph plus one column of space).
pub const ADVANCE: usize = GLYPH_W + 1;

/// Drawn for characters the font lacks.
const BOX: [u8; GLYPH_H] = [0b11111, 0b10001, 0b10001, 0b10001, 0b10001, 0b10001, 0b11111];

/// The rows of `c`'s glyph, top first; bit 4 is the leftmost column.
fn glyph(c: char) -> [u8; GLYPH_H] {
    match c {
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1E],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x0A, 0x04, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        ' ' => [0; GLYPH_H],
        '|' => [0x04; GLYPH_H],
        '-' => [0x00, 0x00, 0x00, 0x1F, 0x00, 0x00, 0x00],
        // A lower-case x (smaller than X) reads as "times" in `x12.3`.
        'x' => [0x00, 0x00, 0x11, 0x0A, 0x04, 0x0A, 0x11],
        '.' => [0x00, 0x00, 0x00, 0x00, 0x00, 0x0C, 0x0C],
        '=' => [0x00, 0x00, 0x1F, 0x00, 0x1F, 0x00, 0x00],
        '(' => [0x02, 0x04, 0x08, 0x08, 0x08, 0x04, 0x02],
        ')' => [0x08, 0x04, 0x02, 0x02, 0x02, 0x04, 0x08],
        ':' => [0x00, 0x0C, 0x0C, 0x00, 0x0C, 0x0C, 0x00],
        ',' => [0x00, 0x00, 0x00, 0x00, 0x0C, 0x04, 0x08],
        '%' => [0x18, 0x19, 0x02, 0x04, 0x08, 0x13, 0x03],
        '+' => [0x00, 0x04, 0x04, 0x1F, 0x04, 0x04, 0x00],
        '/' => [0x01, 0x02, 0x02, 0x04, 0x08, 0x08, 0x10],
        c if c.is_ascii_lowercase() => glyph(c.to_ascii_uppercase()),
        _ => BOX,
    }
}

/// Width in image pixels of `text` drawn at `scale` (no trailing space
/// column; 0 for empty text).
pub fn text_width(text: &str, scale: usize) -> usize {
    let n = text.chars().count();
    if n == 0 {
        0
    } else {
        (n * ADVANCE - 1) * scale
    }
}

/// Height in image pixels of a line of text at `scale`.
pub fn text_height(scale: usize) -> usize {
    GLYPH_H * scale
}

/// Draws `text` into `buf`, an RGB8 image `width` pixels wide (3 bytes a
/// pixel, row-major), with its top-left corner at (`x`, `y`), each font
/// pixel a `scale` × `scale` square of colour `rgb`. Pixels outside the
/// image are clipped, so no position can panic.
pub fn draw_text(buf: &mut [u8], width: usize, x: usize, y: usize, text: &str, rgb: [u8; 3], scale: usize) {
    if width == 0 || scale == 0 {
        return;
    }
    let height = buf.len() / (3 * width);
    for (i, c) in text.chars().enumerate() {
        let rows = glyph(c);
        let gx = x.saturating_add(i.saturating_mul(ADVANCE * scale));
        for (row, bits) in rows.iter().enumerate() {
            for col in 0..GLYPH_W {
                if bits & (1 << (GLYPH_W - 1 - col)) == 0 {
                    continue;
                }
                for dy in 0..scale {
                    let py = y.saturating_add(row * scale + dy);
                    if py >= height {
                        continue;
                    }
                    for dx in 0..scale {
                        let px = gx.saturating_add(col * scale + dx);
                        if px >= width {
                            continue;
                        }
                        let o = 3 * (py * width + px);
                        buf[o..o + 3].copy_from_slice(&rgb);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Renders `text` into a fresh black buffer just large enough.
    fn render(text: &str, scale: usize) -> (Vec<u8>, usize, usize) {
        let w = text_width(text, scale).max(1);
        let h = text_height(scale);
        let mut buf = vec![0u8; 3 * w * h];
        draw_text(&mut buf, w, 0, 0, text, [255, 255, 255], scale);
        (buf, w, h)
    }

    fn lit(buf: &[u8], w: usize, x: usize, y: usize) -> bool {
        buf[3 * (y * w + x)] == 255
    }

    #[test]
    fn a_glyph_draws_pixels() {
        let (buf, _, _) = render("A", 1);
        let n = buf.chunks(3).filter(|p| p[0] == 255).count();
        // 'A' has 5 rows x 2 sides + the bar + the top: well over a handful.
        assert!(n > 10, "only {n} pixels lit");
        let (blank, _, _) = render(" ", 1);
        assert!(blank.iter().all(|&b| b == 0));
    }

    #[test]
    fn text_width_is_consistent() {
        assert_eq!(text_width("", 1), 0);
        assert_eq!(text_width("A", 1), GLYPH_W);
        assert_eq!(text_width("AB", 1), 2 * ADVANCE - 1);
        assert_eq!(text_width("AB", 3), 3 * text_width("AB", 1));
        // The rightmost drawn column is within the reported width: 'E' fills
        // its last column on the top row.
        let (buf, w, _) = render("EE", 2);
        assert!(lit(&buf, w, w - 1, 0));
    }

    #[test]
    fn unknown_char_draws_a_box() {
        let (buf, w, h) = render("\u{263A}", 1);
        for y in 0..h {
            for x in 0..w {
                let edge = x == 0 || y == 0 || x == w - 1 || y == h - 1;
                assert_eq!(lit(&buf, w, x, y), edge, "pixel ({x}, {y})");
            }
        }
    }

    #[test]
    fn drawing_off_the_image_is_clipped() {
        let mut buf = vec![0u8; 3 * 4 * 4];
        draw_text(&mut buf, 4, 2, 2, "WWW", [1, 2, 3], 2);
        draw_text(&mut buf, 4, usize::MAX, usize::MAX, "W", [1, 2, 3], 2);
        assert!(buf.chunks(3).any(|p| p == [1, 2, 3]));
    }

    #[test]
    fn lower_case_uses_capitals_except_x() {
        assert_eq!(glyph('a'), glyph('A'));
        assert_ne!(glyph('x'), glyph('X'));
    }
}
