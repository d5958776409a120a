//! A tiny raster plotter for the figures gonio draws (PNG, written atomically): lines, filled
//! rectangles and a 5×7 bitmap font, so that no plotting library is needed.

use anyhow::{Context, Result};
use std::path::Path;

/// An RGB image.
#[derive(Debug)]
pub struct Canvas {
    pub w: usize,
    pub h: usize,
    px: Vec<[u8; 3]>,
}

/// 5×7 glyphs, one string of 7 rows × 5 columns ('#' = ink) per character.
const GLYPHS: &[(char, &str)] = &[
    ('0', ".###.#...##..###.#.###..##...#.###."),
    ('1', "..#...##....#....#....#....#...###."),
    ('2', ".###.#...#....#...#...#...#...#####"),
    ('3', "#####...#...#.....#.....##...#.###."),
    ('4', "...#...##..#.#.#..#.#####...#....#."),
    ('5', "######....####.....#....##...#.###."),
    ('6', "..##..#...#....####.#...##...#.###."),
    ('7', "#####....#...#...#...#....#....#..."),
    ('8', ".###.#...##...#.###.#...##...#.###."),
    ('9', ".###.#...##...#.####....#...#..##.."),
    ('.', "..........................##...##.."),
    ('-', "...............#####..............."),
    ('+', ".......#....#..#####..#....#......."),
    ('(', "...#...#...#....#....#.....#.....#."),
    (')', ".#.....#.....#....#....#...#...#..."),
    ('&', ".##..#..#.#.#...#...#.#.##..#..##.#"),
    (':', "......##...##........##...##......."),
    (',', ".....................##....#...#..."),
    ('/', ".........#...#...#...#...#........."),
    ('a', "...........###.....#.#####...#.####"),
    ('b', "#....#....#.##.##..##...##...#####."),
    ('c', "...........###.#....#....#...#.###."),
    ('d', "....#....#.##.##..###...##...#.####"),
    ('e', "...........###.#...#######.....###."),
    ('f', "..##..#..#.#...###...#....#....#..."),
    ('g', "......#####...##...#.####....#.###."),
    ('h', "#....#....#.##.##..##...##...##...#"),
    ('i', "..#........##....#....#....#...###."),
    ('k', "#....#....#..#.#.#..##...#.#..#..#."),
    ('l', ".##....#....#....#....#....#...###."),
    ('m', "..........##.#.#.#.##.#.##...##...#"),
    ('n', "..........#.##.##..##...##...##...#"),
    ('o', "...........###.#...##...##...#.###."),
    ('p', "..........####.#...#####.#....#...."),
    ('r', "..........#.##.##..##....#....#...."),
    ('s', "...........#####.....###.....#####."),
    ('t', ".#....#...###...#....#....#..#..##."),
    ('u', "..........#...##...##...##..##.##.#"),
    ('x', "..........#...#.#.#...#...#.#.#...#"),
    ('y', "..........#...##...#.####....#.###."),
    ('A', ".###.#...##...#######...##...##...#"),
    ('S', ".#####....#.....###.....#....#####."),
];

impl Canvas {
    pub fn new(w: usize, h: usize) -> Self {
        Canvas {
            w,
            h,
            px: vec![[255, 255, 255]; w * h],
        }
    }

    pub fn set(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.w && (y as usize) < self.h {
            self.px[y as usize * self.w + x as usize] = c;
        }
    }

    pub fn rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: [u8; 3]) {
        for y in y0.min(y1)..=y0.max(y1) {
            for x in x0.min(x1)..=x0.max(x1) {
                self.set(x, y, c);
            }
        }
    }

    /// Text at (x, y), top-left, `scale` pixels per font pixel. Unknown characters are blank.
    pub fn text(&mut self, x: i64, y: i64, s: &str, scale: i64, c: [u8; 3]) {
        for (i, ch) in s.chars().enumerate() {
            let Some((_, g)) = GLYPHS.iter().find(|(k, _)| *k == ch) else {
                continue;
            };
            let g: Vec<char> = g.chars().collect();
            for (k, &p) in g.iter().enumerate() {
                if p == '#' {
                    let (gx, gy) = ((k % 5) as i64, (k / 5) as i64);
                    let ox = x + i as i64 * 6 * scale + gx * scale;
                    self.rect(
                        ox,
                        y + gy * scale,
                        ox + scale - 1,
                        y + gy * scale + scale - 1,
                        c,
                    );
                }
            }
        }
    }

    /// Width in pixels of `s` at `scale`.
    pub fn text_width(s: &str, scale: i64) -> i64 {
        s.chars().count() as i64 * 6 * scale
    }

    /// Write as PNG, atomically.
    pub fn save_png(&self, path: &Path) -> Result<()> {
        let mut bytes = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut bytes, self.w as u32, self.h as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut wr = enc.write_header().context("PNG header")?;
            let flat: Vec<u8> = self.px.iter().flatten().copied().collect();
            wr.write_image_data(&flat).context("PNG data")?;
        }
        gonio_brdf::io::write_atomic(path, &bytes)?;
        Ok(())
    }
}

/// One panel of a y(x) envelope plot: per pixel column the min and max of the samples that
/// fall in it, filled between, with a zero line, a frame, y ticks and a title.
pub struct Panel<'a> {
    pub title: &'a str,
    pub y_max: f64,
    pub y_label: &'a str,
    pub color: [u8; 3],
    /// (min, max) per column.
    pub columns: Vec<(f64, f64)>,
}

pub fn draw_panels(c: &mut Canvas, panels: &[Panel], x_min: f64, x_max: f64) {
    let (left, right, top) = (110i64, 30i64, 20i64);
    let ph = (c.h as i64 - top - 50) / panels.len() as i64;
    let pw = c.w as i64 - left - right;
    let ink = [40, 40, 40];
    let grid = [225, 225, 225];
    for (k, p) in panels.iter().enumerate() {
        let y0 = top + k as i64 * ph + 24;
        let h = ph - 44;
        let ymap = |v: f64| y0 + ((1.0 - (v / p.y_max + 1.0) / 2.0) * h as f64).round() as i64;
        for t in -2..=2 {
            let v = p.y_max * t as f64 / 2.0;
            c.rect(left, ymap(v), left + pw, ymap(v), grid);
            let label = format!("{v:+.1e}");
            c.text(
                left - 8 - Canvas::text_width(&label, 2),
                ymap(v) - 7,
                &label,
                2,
                ink,
            );
        }
        for (i, &(lo, hi)) in p.columns.iter().enumerate() {
            let x = left + (i as i64 * pw) / p.columns.len().max(1) as i64;
            c.rect(x, ymap(lo.max(-p.y_max)), x, ymap(hi.min(p.y_max)), p.color);
        }
        c.rect(left, ymap(0.0), left + pw, ymap(0.0), [120, 120, 120]);
        // Frame.
        c.rect(left, y0, left + pw, y0, ink);
        c.rect(left, y0 + h, left + pw, y0 + h, ink);
        c.rect(left, y0, left, y0 + h, ink);
        c.rect(left + pw, y0, left + pw, y0 + h, ink);
        c.text(left, y0 - 20, p.title, 2, ink);
        c.text(
            left + pw - Canvas::text_width(p.y_label, 2),
            y0 - 20,
            p.y_label,
            2,
            ink,
        );
        for t in 0..=4 {
            let xv = x_min + (x_max - x_min) * t as f64 / 4.0;
            let x = left + pw * t / 4;
            c.rect(x, y0 + h, x, y0 + h + 5, ink);
            if k + 1 == panels.len() {
                let l = format!("{xv:.1}");
                c.text(x - Canvas::text_width(&l, 2) / 2, y0 + h + 10, &l, 2, ink);
            }
        }
    }
    let xl = "x";
    c.text(left + pw / 2, c.h as i64 - 24, xl, 2, ink);
}
