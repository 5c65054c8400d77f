//! A tiny hand-drawn 5×8 bitmap font for labels (ASCII 32–126).
//!
//! Each glyph is 5 pixels wide and 8 rows tall: capitals and digits use rows 0–6, the
//! lower-case x-height rows 2–6, and descenders (`g`, `j`, `p`, `q`, `y`, `,`, `_`) reach
//! row 7. Characters advance by [`GLYPH_ADVANCE`] pixels (times the scale).

use image::{Rgb, RgbImage};

/// Width of a glyph in font pixels.
pub const GLYPH_WIDTH: u32 = 5;
/// Height of a glyph cell in font pixels (including the descender row).
pub const GLYPH_HEIGHT: u32 = 8;
/// Horizontal distance between the starts of two consecutive characters, in font pixels.
pub const GLYPH_ADVANCE: u32 = GLYPH_WIDTH + 1;

/// Glyph art for ASCII 32..=126: eight groups of five characters (`#` = ink), rows top
/// to bottom, separated by single spaces.
const ART: [&str; 95] = [
    "..... ..... ..... ..... ..... ..... ..... .....", // ' '
    "..#.. ..#.. ..#.. ..#.. ..#.. ..... ..#.. .....", // !
    ".#.#. .#.#. .#.#. ..... ..... ..... ..... .....", // "
    ".#.#. .#.#. ##### .#.#. ##### .#.#. .#.#. .....", // #
    "..#.. .#### #.#.. .###. ..#.# ####. ..#.. .....", // $
    "##... ##..# ...#. ..#.. .#... #..## ...## .....", // %
    ".##.. #..#. #.#.. .#... #.#.# #..#. .##.# .....", // &
    "..#.. ..#.. .#... ..... ..... ..... ..... .....", // '
    "...#. ..#.. .#... .#... .#... ..#.. ...#. .....", // (
    ".#... ..#.. ...#. ...#. ...#. ..#.. .#... .....", // )
    "..... ..#.. #.#.# .###. #.#.# ..#.. ..... .....", // *
    "..... ..#.. ..#.. ##### ..#.. ..#.. ..... .....", // +
    "..... ..... ..... ..... ..... .##.. ..#.. .#...", // ,
    "..... ..... ..... ##### ..... ..... ..... .....", // -
    "..... ..... ..... ..... ..... .##.. .##.. .....", // .
    "..... ....# ...#. ..#.. .#... #.... ..... .....", // /
    ".###. #...# #..## #.#.# ##..# #...# .###. .....", // 0
    "..#.. .##.. ..#.. ..#.. ..#.. ..#.. .###. .....", // 1
    ".###. #...# ....# ...#. ..#.. .#... ##### .....", // 2
    "##### ...#. ..#.. ...#. ....# #...# .###. .....", // 3
    "...#. ..##. .#.#. #..#. ##### ...#. ...#. .....", // 4
    "##### #.... ####. ....# ....# #...# .###. .....", // 5
    "..##. .#... #.... ####. #...# #...# .###. .....", // 6
    "##### ....# ...#. ..#.. .#... .#... .#... .....", // 7
    ".###. #...# #...# .###. #...# #...# .###. .....", // 8
    ".###. #...# #...# .#### ....# ...#. .##.. .....", // 9
    "..... .##.. .##.. ..... .##.. .##.. ..... .....", // :
    "..... .##.. .##.. ..... .##.. ..#.. .#... .....", // ;
    "...#. ..#.. .#... #.... .#... ..#.. ...#. .....", // <
    "..... ..... ##### ..... ##### ..... ..... .....", // =
    ".#... ..#.. ...#. ....# ...#. ..#.. .#... .....", // >
    ".###. #...# ....# ...#. ..#.. ..... ..#.. .....", // ?
    ".###. #...# ....# .##.# #.#.# #.#.# .###. .....", // @
    ".###. #...# #...# ##### #...# #...# #...# .....", // A
    "####. #...# #...# ####. #...# #...# ####. .....", // B
    ".###. #...# #.... #.... #.... #...# .###. .....", // C
    "###.. #..#. #...# #...# #...# #..#. ###.. .....", // D
    "##### #.... #.... ####. #.... #.... ##### .....", // E
    "##### #.... #.... ####. #.... #.... #.... .....", // F
    ".###. #...# #.... #.### #...# #...# .#### .....", // G
    "#...# #...# #...# ##### #...# #...# #...# .....", // H
    ".###. ..#.. ..#.. ..#.. ..#.. ..#.. .###. .....", // I
    "..### ...#. ...#. ...#. ...#. #..#. .##.. .....", // J
    "#...# #..#. #.#.. ##... #.#.. #..#. #...# .....", // K
    "#.... #.... #.... #.... #.... #.... ##### .....", // L
    "#...# ##.## #.#.# #.#.# #...# #...# #...# .....", // M
    "#...# #...# ##..# #.#.# #..## #...# #...# .....", // N
    ".###. #...# #...# #...# #...# #...# .###. .....", // O
    "####. #...# #...# ####. #.... #.... #.... .....", // P
    ".###. #...# #...# #...# #.#.# #..#. .##.# .....", // Q
    "####. #...# #...# ####. #.#.. #..#. #...# .....", // R
    ".#### #.... #.... .###. ....# ....# ####. .....", // S
    "##### ..#.. ..#.. ..#.. ..#.. ..#.. ..#.. .....", // T
    "#...# #...# #...# #...# #...# #...# .###. .....", // U
    "#...# #...# #...# #...# #...# .#.#. ..#.. .....", // V
    "#...# #...# #...# #.#.# #.#.# #.#.# .#.#. .....", // W
    "#...# #...# .#.#. ..#.. .#.#. #...# #...# .....", // X
    "#...# #...# .#.#. ..#.. ..#.. ..#.. ..#.. .....", // Y
    "##### ....# ...#. ..#.. .#... #.... ##### .....", // Z
    ".###. .#... .#... .#... .#... .#... .###. .....", // [
    "..... #.... .#... ..#.. ...#. ....# ..... .....", // \
    ".###. ...#. ...#. ...#. ...#. ...#. .###. .....", // ]
    "..#.. .#.#. #...# ..... ..... ..... ..... .....", // ^
    "..... ..... ..... ..... ..... ..... ..... #####", // _
    ".#... ..#.. ...#. ..... ..... ..... ..... .....", // `
    "..... ..... .###. ....# .#### #...# .#### .....", // a
    "#.... #.... #.##. ##..# #...# #...# ####. .....", // b
    "..... ..... .###. #.... #.... #...# .###. .....", // c
    "....# ....# .##.# #..## #...# #...# .#### .....", // d
    "..... ..... .###. #...# ##### #.... .###. .....", // e
    "..##. .#..# .#... ###.. .#... .#... .#... .....", // f
    "..... ..... .#### #...# #...# .#### ....# .###.", // g
    "#.... #.... #.##. ##..# #...# #...# #...# .....", // h
    "..#.. ..... .##.. ..#.. ..#.. ..#.. .###. .....", // i
    "...#. ..... ..##. ...#. ...#. ...#. #..#. .##..", // j
    "#.... #.... #..#. #.#.. ##... #.#.. #..#. .....", // k
    ".##.. ..#.. ..#.. ..#.. ..#.. ..#.. .###. .....", // l
    "..... ..... ##.#. #.#.# #.#.# #...# #...# .....", // m
    "..... ..... #.##. ##..# #...# #...# #...# .....", // n
    "..... ..... .###. #...# #...# #...# .###. .....", // o
    "..... ..... ####. #...# #...# ####. #.... #....", // p
    "..... ..... .#### #...# #...# .#### ....# ....#", // q
    "..... ..... #.##. ##..# #.... #.... #.... .....", // r
    "..... ..... .###. #.... .###. ....# ####. .....", // s
    ".#... .#... ###.. .#... .#... .#..# ..##. .....", // t
    "..... ..... #...# #...# #...# #..## .##.# .....", // u
    "..... ..... #...# #...# #...# .#.#. ..#.. .....", // v
    "..... ..... #...# #...# #.#.# #.#.# .#.#. .....", // w
    "..... ..... #...# .#.#. ..#.. .#.#. #...# .....", // x
    "..... ..... #...# #...# #...# .#### ....# .###.", // y
    "..... ..... ##### ...#. ..#.. .#... ##### .....", // z
    "...#. ..#.. ..#.. .#... ..#.. ..#.. ...#. .....", // {
    "..#.. ..#.. ..#.. ..#.. ..#.. ..#.. ..#.. .....", // |
    ".#... ..#.. ..#.. ...#. ..#.. ..#.. .#... .....", // }
    "..... ..... .#... #.#.# ...#. ..... ..... .....", // ~
];

/// Drawn for characters outside ASCII 32–126: a small hollow box.
const UNKNOWN: [u8; 8] = [0, 0b11111, 0b10001, 0b10001, 0b10001, 0b10001, 0b11111, 0];

/// Parses one glyph's art into bit rows (bit 4 = leftmost column). Panics (at compile
/// time, since it only runs in a `const`) on malformed art.
const fn parse(art: &str) -> [u8; 8] {
    let b = art.as_bytes();
    assert!(b.len() == 8 * 6 - 1, "glyph art must be 8 groups of 5");
    let mut rows = [0u8; 8];
    let mut r = 0;
    while r < 8 {
        let mut c = 0;
        while c < 5 {
            match b[r * 6 + c] {
                b'#' => rows[r] |= 1 << (4 - c),
                b'.' => {}
                _ => panic!("glyph art may only contain '#' and '.'"),
            }
            c += 1;
        }
        assert!(
            r == 7 || b[r * 6 + 5] == b' ',
            "rows are separated by spaces"
        );
        r += 1;
    }
    rows
}

/// The glyphs of ASCII 32..=126 as bit rows (bit 4 = leftmost column, row 0 = top).
pub const GLYPHS: [[u8; 8]; 95] = {
    let mut g = [[0u8; 8]; 95];
    let mut i = 0;
    while i < 95 {
        g[i] = parse(ART[i]);
        i += 1;
    }
    g
};

/// The bit rows drawn for `c` (a hollow box for characters outside ASCII 32–126).
pub fn glyph(c: char) -> [u8; 8] {
    match c {
        ' '..='~' => GLYPHS[c as usize - 32],
        _ => UNKNOWN,
    }
}

/// Width in pixels of `text` drawn at `scale`: [`GLYPH_ADVANCE`] per character, less the
/// spacing after the last one (0 for an empty string).
pub fn text_width(text: &str, scale: u32) -> u32 {
    let n = text.chars().count() as u32;
    (n * GLYPH_ADVANCE).saturating_sub(1) * scale
}

/// Height in pixels of a line of text at `scale` (the glyph cell, descenders included).
pub fn text_height(scale: u32) -> u32 {
    GLYPH_HEIGHT * scale
}

/// Draws `text` with its top-left corner at `(x, y)`, each font pixel a `scale × scale`
/// square of `colour`. Pixels outside the image are clipped; `scale` 0 draws nothing.
pub fn draw_text(img: &mut RgbImage, x: i32, y: i32, text: &str, colour: [u8; 3], scale: u32) {
    let (w, h) = (i64::from(img.width()), i64::from(img.height()));
    let s = i64::from(scale);
    for (k, c) in text.chars().enumerate() {
        let gx = i64::from(x) + k as i64 * i64::from(GLYPH_ADVANCE) * s;
        if gx >= w {
            break;
        }
        for (r, bits) in glyph(c).into_iter().enumerate() {
            for col in 0..GLYPH_WIDTH as i64 {
                if bits & (1 << (4 - col)) == 0 {
                    continue;
                }
                let (px, py) = (gx + col * s, i64::from(y) + r as i64 * s);
                for yy in py.max(0)..(py + s).min(h) {
                    for xx in px.max(0)..(px + s).min(w) {
                        img.put_pixel(xx as u32, yy as u32, Rgb(colour));
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn inked(img: &RgbImage) -> Vec<(u32, u32)> {
        img.enumerate_pixels()
            .filter(|(_, _, p)| p.0 == [0, 0, 0])
            .map(|(x, y, _)| (x, y))
            .collect()
    }

    #[test]
    fn one_sets_pixels_within_its_width() {
        let mut img = RgbImage::from_pixel(40, 20, Rgb([255; 3]));
        draw_text(&mut img, 2, 3, "1", [0, 0, 0], 2);
        let ink = inked(&img);
        assert!(!ink.is_empty());
        let w = text_width("1", 2);
        assert_eq!(w, 10);
        let (min_x, max_x) = (
            ink.iter().map(|p| p.0).min().unwrap(),
            ink.iter().map(|p| p.0).max().unwrap(),
        );
        assert!(min_x >= 2 && max_x < 2 + w, "{min_x}..{max_x}");
        let max_y = ink.iter().map(|p| p.1).max().unwrap();
        assert!(max_y < 3 + text_height(2));
        // The foot of the "1" spans three font pixels.
        assert!(img.get_pixel(2 + 2, 3 + 12).0 == [0, 0, 0]);
    }

    #[test]
    fn widths_and_clipping() {
        assert_eq!(text_width("", 3), 0);
        assert_eq!(text_width("ab", 1), 11);
        assert_eq!(text_width("100 %", 2), (5 * 6 - 1) * 2);
        let mut img = RgbImage::from_pixel(8, 8, Rgb([255; 3]));
        draw_text(&mut img, -3, -2, "Wg%é~", [0, 0, 0], 1); // must not panic
        draw_text(&mut img, 100, 100, "x", [0, 0, 0], 1);
        assert!(!inked(&img).is_empty());
    }

    #[test]
    fn glyph_table() {
        assert_eq!(glyph(' '), [0; 8]);
        assert_eq!(glyph('é'), UNKNOWN);
        // Every printable character other than space has ink; letters differ.
        for c in '!'..='~' {
            assert!(glyph(c).iter().any(|&r| r != 0), "{c:?}");
        }
        let mut seen = std::collections::HashSet::new();
        for c in ('A'..='Z').chain('a'..='z').chain('0'..='9') {
            assert!(seen.insert(glyph(c)), "{c:?} duplicates another glyph");
        }
        // Descenders reach the last row; capitals do not.
        assert_ne!(glyph('g')[7], 0);
        assert_eq!(glyph('G')[7], 0);
    }
}
