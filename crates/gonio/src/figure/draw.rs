//! The four figures, laid out with plotters: a polar plot in the plane of incidence, a (φo, θo)
//! heat map, albedo against incidence, and a shaded lobe. Each takes one source or two (an
//! overlay: the second dashed, or side by side on a shared colour scale). Colours come from
//! viridis, whose lightness rises monotonically, so that every figure reads in greyscale too.

use super::data::{self, Incidence};
use super::{drawing, Figure};
use anyhow::Result;
use glam::DVec3;
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::colors::colormaps::ViridisRGB;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// Font family of every label (the embedded font is registered under this name).
const FAMILY: &str = "sans-serif";

pub(super) fn font(size: u32) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&BLACK)
}

/// The `i`-th of `n` line colours: dark to mid-light viridis (the lightest yellow would not
/// show on white).
pub fn line_color(i: usize, n: usize) -> RGBColor {
    let t = if n <= 1 {
        0.0
    } else {
        0.8 * i as f64 / (n - 1) as f64
    };
    ViridisRGB::get_color(t)
}

/// Colours for the channels of an RGB source; others use [`line_color`].
fn channel_color(names: &[String], i: usize) -> RGBColor {
    match names.get(i).map(String::as_str) {
        Some("r") if names.len() == 3 => RGBColor(200, 40, 40),
        Some("g") if names.len() == 3 => RGBColor(40, 140, 40),
        Some("b") if names.len() == 3 => RGBColor(40, 70, 200),
        _ => line_color(i, names.len()),
    }
}

/// How values map onto the radius or the colour.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scale {
    /// Decades, down to [`LOG_DECADES`] below the largest value.
    Log,
    /// Proportional, from 0.
    Linear,
}

/// Decades a log scale shows below its largest value.
pub const LOG_DECADES: f64 = 4.0;

/// A value range mapped onto [0, 1].
#[derive(Debug, Clone, Copy)]
struct Mapping {
    scale: Scale,
    lo: f64,
    hi: f64,
}

impl Mapping {
    /// The mapping for values up to `max` (positive).
    fn new(scale: Scale, max: f64) -> Self {
        let hi = if max > 0.0 && max.is_finite() {
            max
        } else {
            1.0
        };
        match scale {
            Scale::Log => Mapping {
                scale,
                lo: (hi.log10() - LOG_DECADES),
                hi: hi.log10(),
            },
            Scale::Linear => Mapping { scale, lo: 0.0, hi },
        }
    }

    /// `v` on [0, 1] (clamped).
    fn unit(&self, v: f64) -> f64 {
        let x = match self.scale {
            Scale::Log if v > 0.0 => v.log10(),
            Scale::Log => self.lo,
            Scale::Linear => v,
        };
        ((x - self.lo) / (self.hi - self.lo)).clamp(0.0, 1.0)
    }

    /// Tick values: the decades (log) or five even steps (linear).
    fn ticks(&self) -> Vec<f64> {
        match self.scale {
            Scale::Log => {
                let (a, b) = (self.lo.ceil() as i32, self.hi.floor() as i32);
                (a..=b).map(|k| 10f64.powi(k)).collect()
            }
            Scale::Linear => {
                let step = nice_step(self.hi / 4.0);
                (1..)
                    .map(|k| k as f64 * step)
                    .take_while(|v| *v <= self.hi * 1.0001)
                    .collect()
            }
        }
    }

    /// "log scale" or "linear scale".
    fn name(&self) -> &'static str {
        match self.scale {
            Scale::Log => "log scale",
            Scale::Linear => "linear scale",
        }
    }
}

/// 1, 2 or 5 times a power of ten, at least `raw`.
fn nice_step(raw: f64) -> f64 {
    let p = 10f64.powf(raw.log10().floor());
    [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * p)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * p)
}

/// A tick label: 1000 → "1000", 0.01 → "0.01", 1e-5 → "1e-5".
pub fn tick(v: f64) -> String {
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if (1e-3..1e5).contains(&a) {
        let s = format!("{v:.4}");
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        format!("{v:.0e}")
    }
}

/// One source's samples in a figure.
#[derive(Debug, Clone)]
pub struct Layer {
    /// Legend name (the file's name).
    pub name: String,
    /// Drawn dashed (the second source of an overlay).
    pub dashed: bool,
}

/// The title block of every figure: what is drawn, and of which files.
pub(super) fn titled<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: &str,
    subtitle: &str,
) -> Result<DrawingArea<DB, Shift>> {
    let body = area.titled(title, font(22)).map_err(drawing)?;
    if subtitle.is_empty() {
        return Ok(body);
    }
    body.titled(subtitle, font(15).color(&RGBColor(70, 70, 70)))
        .map_err(drawing)
}

/// A polyline, solid or dashed.
fn line<DB, CT>(
    chart: &mut ChartContext<'_, DB, CT>,
    pts: Vec<(f64, f64)>,
    style: ShapeStyle,
    dashed: bool,
    label: Option<String>,
) -> Result<()>
where
    DB: DrawingBackend,
    CT: CoordTranslate<From = (f64, f64)>,
{
    let legend = move |(x, y): (i32, i32)| {
        if dashed {
            PathElement::new(vec![(x, y), (x + 8, y)], style)
        } else {
            PathElement::new(vec![(x, y), (x + 20, y)], style)
        }
    };
    let ann = if dashed {
        chart
            .draw_series(DashedLineSeries::new(pts, 8, 5, style))
            .map_err(drawing)?
    } else {
        chart
            .draw_series(LineSeries::new(pts, style))
            .map_err(drawing)?
    };
    if let Some(l) = label {
        ann.label(l).legend(legend);
    }
    Ok(())
}

/// The legend of a chart's labelled series, top right.
fn legend<'a, DB, CT>(chart: &mut ChartContext<'a, DB, CT>) -> Result<()>
where
    DB: DrawingBackend + 'a,
    CT: CoordTranslate,
{
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperRight)
        .label_font(font(13))
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(150, 150, 150))
        .draw()
        .map_err(drawing)?;
    Ok(())
}

/// A chart in which one unit is as long across as up: x spans `x0..x1`, y is centred on
/// `y_mid` with the span the area's shape gives.
fn square_chart<'a, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, Shift>,
    x: (f64, f64),
    y_mid: f64,
) -> Result<ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>> {
    let (w, h) = area.dim_in_pixel();
    let span = (x.1 - x.0) * h.max(1) as f64 / w.max(1) as f64;
    ChartBuilder::on(area)
        .build_cartesian_2d(x.0..x.1, (y_mid - span / 2.0)..(y_mid + span / 2.0))
        .map_err(drawing)
}

/// Polar plots of f in the plane of incidence: one curve per incidence and source.
#[derive(Debug)]
pub struct Polar {
    /// Title (the files' names).
    pub title: String,
    /// What is shown (channel).
    pub what: String,
    /// The sources.
    pub layers: Vec<Layer>,
    /// The incidences.
    pub incidences: Vec<Incidence>,
    /// Per source, per incidence: (signed θo°, f) samples.
    pub curves: Vec<Vec<Vec<(f64, f64)>>>,
    /// Radius scale.
    pub scale: Scale,
}

impl Figure for Polar {
    fn size(&self) -> (u32, u32) {
        (1000, 640)
    }

    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()> {
        let max = self
            .curves
            .iter()
            .flatten()
            .flatten()
            .map(|p| p.1)
            .fold(0.0, f64::max);
        let map = Mapping::new(self.scale, max);
        let sub = format!(
            "{} in the plane of incidence, radius f (1/sr), {}; θo > 0 toward the mirror direction",
            self.what,
            map.name()
        );
        let body = titled(area, &self.title, &sub)?.margin(8, 8, 20, 20);
        let mut chart = square_chart(&body, (-1.3, 1.3), 0.5)?;
        let grey = RGBColor(200, 200, 200);
        // Rings at the ticks, labelled on the baseline, and spokes every 30°.
        for v in map.ticks() {
            let r = map.unit(v);
            let arc: Vec<(f64, f64)> = (0..=180)
                .map(|k| {
                    let a = (k as f64).to_radians();
                    (r * a.cos(), r * a.sin())
                })
                .collect();
            line(&mut chart, arc, grey.stroke_width(1), false, None)?;
            let label = Text::new(
                tick(v),
                (r, -0.015),
                font(12).pos(Pos::new(HPos::Center, VPos::Top)),
            );
            chart.draw_series(std::iter::once(label)).map_err(drawing)?;
        }
        for k in -3i32..=3 {
            let a = (k as f64 * 30.0).to_radians();
            let (x, y) = (a.sin(), a.cos());
            line(
                &mut chart,
                vec![(0.0, 0.0), (x, y)],
                grey.stroke_width(1),
                false,
                None,
            )?;
            let label = Text::new(
                format!("{}°", k * 30),
                (1.07 * x, 1.07 * y),
                font(13).pos(Pos::new(HPos::Center, VPos::Center)),
            );
            chart.draw_series(std::iter::once(label)).map_err(drawing)?;
        }
        line(
            &mut chart,
            vec![(-1.05, 0.0), (1.05, 0.0)],
            BLACK.stroke_width(2),
            false,
            None,
        )?;
        let n = self.incidences.len();
        for (i, inc) in self.incidences.iter().enumerate() {
            let c = line_color(i, n);
            // The light's direction, drawn to the rim on the negative side.
            let a = -inc.theta.to_radians();
            let head = (1.0 * a.sin(), 1.0 * a.cos());
            line(
                &mut chart,
                vec![head, (0.0, 0.0)],
                c.stroke_width(1),
                true,
                None,
            )?;
            chart
                .draw_series(std::iter::once(Circle::new(head, 4, c.filled())))
                .map_err(drawing)?;
            for (l, layer) in self.layers.iter().enumerate() {
                let pts = self.curves[l][i]
                    .iter()
                    .map(|&(t, v)| {
                        let (r, a) = (map.unit(v), t.to_radians());
                        (r * a.sin(), r * a.cos())
                    })
                    .collect();
                let label = if self.layers.len() > 1 {
                    format!("{}, {}", layer.name, inc.label())
                } else {
                    inc.label()
                };
                line(
                    &mut chart,
                    pts,
                    c.stroke_width(2),
                    layer.dashed,
                    Some(label),
                )?;
            }
        }
        legend(&mut chart)
    }
}

/// Heat maps of f over (φo, θo) at one incidence, one panel per source on a shared colour bar.
#[derive(Debug)]
pub struct Heat {
    /// Title (the files' names).
    pub title: String,
    /// What is shown.
    pub what: String,
    /// The sources.
    pub layers: Vec<Layer>,
    /// The incidence.
    pub incidence: Incidence,
    /// Per source: [`data::heat_grid`] values.
    pub grids: Vec<Vec<f64>>,
    /// Colour scale.
    pub scale: Scale,
}

impl Figure for Heat {
    fn size(&self) -> (u32, u32) {
        (180 + 720 * self.layers.len() as u32, 520)
    }

    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()> {
        let max = self.grids.iter().flatten().copied().fold(0.0, f64::max);
        let map = Mapping::new(self.scale, max);
        let sub = format!(
            "{} (1/sr, {}) at {}; + marks the mirror direction",
            self.what,
            map.name(),
            self.incidence.label()
        );
        let body = titled(area, &self.title, &sub)?;
        let (w, _) = body.dim_in_pixel();
        let (panels, bar) = body.split_horizontally(w.saturating_sub(170));
        let parts = panels.split_evenly((1, self.layers.len()));
        for ((layer, grid), part) in self.layers.iter().zip(&self.grids).zip(&parts) {
            self.panel(part, layer, grid, &map)?;
        }
        color_bar(&bar, &map)
    }
}

impl Heat {
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        layer: &Layer,
        grid: &[f64],
        map: &Mapping,
    ) -> Result<()> {
        let mut builder = ChartBuilder::on(area);
        if self.layers.len() > 1 {
            builder.caption(&layer.name, font(15));
        }
        let mut chart = builder
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(55)
            .build_cartesian_2d(0f64..360f64, 0f64..90f64)
            .map_err(drawing)?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_labels(13)
            .y_labels(7)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| format!("{v:.0}"))
            .x_desc("φo (°)")
            .y_desc("θo (°)")
            .label_style(font(13))
            .axis_desc_style(font(14))
            .draw()
            .map_err(drawing)?;
        let (dt, dp) = (
            90.0 / data::HEAT_THETA as f64,
            360.0 / data::HEAT_PHI as f64,
        );
        let cells = grid.iter().enumerate().map(|(k, &v)| {
            let (r, c) = (k / data::HEAT_PHI, k % data::HEAT_PHI);
            let (t, p) = (r as f64 * dt, c as f64 * dp);
            let color = ViridisRGB::get_color(map.unit(v));
            Rectangle::new([(p, t), (p + dp, t + dt)], color.filled())
        });
        chart.draw_series(cells).map_err(drawing)?;
        let mirror = (
            (self.incidence.phi + 180.0).rem_euclid(360.0),
            self.incidence.theta,
        );
        chart
            .draw_series(std::iter::once(Cross::new(
                mirror,
                7,
                WHITE.stroke_width(2),
            )))
            .map_err(drawing)?;
        Ok(())
    }
}

/// A vertical colour bar for `map`, ticks labelled.
fn color_bar<DB: DrawingBackend>(area: &DrawingArea<DB, Shift>, map: &Mapping) -> Result<()> {
    let mut chart = ChartBuilder::on(area)
        .margin_top(40)
        .margin_bottom(55)
        .margin_right(70)
        .y_label_area_size(0)
        .right_y_label_area_size(60)
        .build_cartesian_2d(0f64..1f64, 0f64..1f64)
        .map_err(drawing)?;
    let steps = 200;
    chart
        .draw_series((0..steps).map(|k| {
            let (a, b) = (k as f64 / steps as f64, (k + 1) as f64 / steps as f64);
            Rectangle::new([(0.0, a), (1.0, b)], ViridisRGB::get_color(a).filled())
        }))
        .map_err(drawing)?;
    let ticks = map.ticks();
    chart
        .draw_series(ticks.iter().map(|&v| {
            Text::new(
                format!(" {}", tick(v)),
                (1.0, map.unit(v)),
                font(12).pos(Pos::new(HPos::Left, VPos::Center)),
            )
        }))
        .map_err(drawing)?;
    chart
        .draw_series(std::iter::once(Text::new(
            "f (1/sr)",
            (0.5, 1.0),
            font(13).pos(Pos::new(HPos::Center, VPos::Bottom)),
        )))
        .map_err(drawing)?;
    Ok(())
}

/// Albedo against incidence: one line per channel and source, the file's TIS as dots.
#[derive(Debug)]
pub struct Albedo {
    /// Title (the files' names).
    pub title: String,
    /// The sources.
    pub layers: Vec<Layer>,
    /// Per source: its channel names.
    pub channels: Vec<Vec<String>>,
    /// The incidence azimuth, degrees.
    pub phi: f64,
    /// Per source: [`data::albedo_curves`].
    pub curves: Vec<data::AlbedoCurves>,
}

impl Figure for Albedo {
    fn size(&self) -> (u32, u32) {
        (900, 560)
    }

    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()> {
        let max = self
            .curves
            .iter()
            .flat_map(|(c, t)| c.iter().chain(t))
            .flat_map(|(_, v)| v.iter().copied())
            .fold(0.0, f64::max);
        let top = (max * 1.1).max(0.05);
        let sub = format!(
            "directional albedo (f cos θo integrated over the outgoing hemisphere) against θi at φi {}°; dots: the file's own TIS",
            data::short(self.phi)
        );
        let body = titled(area, &self.title, &sub)?;
        let mut chart = ChartBuilder::on(&body)
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(0f64..90f64, 0f64..top)
            .map_err(drawing)?;
        chart
            .configure_mesh()
            .x_labels(10)
            .x_label_formatter(&|v| format!("{v:.0}"))
            .y_label_formatter(&|v| tick(*v))
            .x_desc("θi (°)")
            .y_desc("albedo")
            .label_style(font(13))
            .axis_desc_style(font(14))
            .light_line_style(RGBColor(235, 235, 235))
            .draw()
            .map_err(drawing)?;
        for (l, layer) in self.layers.iter().enumerate() {
            let (curve, tis) = &self.curves[l];
            let names = &self.channels[l];
            for (c, name) in names.iter().enumerate() {
                let color = channel_color(names, c);
                let pts = curve.iter().map(|(t, v)| (*t, v[c])).collect();
                let label = if self.layers.len() > 1 {
                    format!("{} {name}", layer.name)
                } else {
                    name.clone()
                };
                line(
                    &mut chart,
                    pts,
                    color.stroke_width(2),
                    layer.dashed,
                    Some(label),
                )?;
                chart
                    .draw_series(
                        tis.iter()
                            .map(|(t, v)| Circle::new((*t, v[c]), 4, color.stroke_width(2))),
                    )
                    .map_err(drawing)?;
            }
        }
        legend(&mut chart)
    }
}

/// The lobe at one incidence as a shaded surface (distance from the origin: f·cos θo), seen
/// from above and to the side; one panel per source, on a shared scale.
#[derive(Debug)]
pub struct Lobe {
    /// Title (the files' names).
    pub title: String,
    /// What is shown.
    pub what: String,
    /// The sources.
    pub layers: Vec<Layer>,
    /// The incidence.
    pub incidence: Incidence,
    /// Per source: [`data::lobe_points`].
    pub surfaces: Vec<Vec<Vec<DVec3>>>,
}

/// The view of a lobe: azimuth and elevation of the eye, degrees.
const LOBE_VIEW: (f64, f64) = (-60.0, 28.0);

/// Screen coordinates (x right, y up) and depth (larger is nearer) of a point.
fn project(p: DVec3) -> (f64, f64, f64) {
    let (az, el) = (LOBE_VIEW.0.to_radians(), LOBE_VIEW.1.to_radians());
    let eye = DVec3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
    let right = DVec3::Z.cross(eye).normalize();
    let up = eye.cross(right);
    (p.dot(right), p.dot(up), p.dot(eye))
}

impl Figure for Lobe {
    fn size(&self) -> (u32, u32) {
        (60 + 640 * self.layers.len() as u32, 600)
    }

    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()> {
        let reach = self
            .surfaces
            .iter()
            .flatten()
            .flatten()
            .map(|p| p.length())
            .fold(0.0, f64::max);
        let sub = format!(
            "{} at {}: distance from the centre f·cos θo (largest {} /sr); grey: the light",
            self.what,
            self.incidence.label(),
            tick(reach)
        );
        let body = titled(area, &self.title, &sub)?;
        let parts = body.split_evenly((1, self.layers.len()));
        let scale = if reach > 0.0 { 1.0 / reach } else { 1.0 };
        for ((layer, surface), part) in self.layers.iter().zip(&self.surfaces).zip(&parts) {
            self.panel(part, layer, surface, scale)?;
        }
        Ok(())
    }
}

impl Lobe {
    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        layer: &Layer,
        surface: &[Vec<DVec3>],
        scale: f64,
    ) -> Result<()> {
        let area = if self.layers.len() > 1 {
            area.titled(&layer.name, font(15)).map_err(drawing)?
        } else {
            area.clone()
        }
        .margin(5, 5, 5, 5);
        let mut chart = square_chart(&area, (-1.25, 1.25), 0.35)?;
        // The surface disk's rim and the axes, behind the lobe.
        let rim: Vec<(f64, f64)> = (0..=120)
            .map(|k| {
                let a = (k as f64 * 3.0).to_radians();
                let (x, y, _) = project(DVec3::new(a.cos(), a.sin(), 0.0));
                (x, y)
            })
            .collect();
        line(
            &mut chart,
            rim,
            RGBColor(160, 160, 160).stroke_width(1),
            false,
            None,
        )?;
        for (axis, name) in [(DVec3::X, "x"), (DVec3::Y, "y"), (DVec3::Z, "n")] {
            let (x, y, _) = project(axis * 1.1);
            line(
                &mut chart,
                vec![(0.0, 0.0), (x, y)],
                RGBColor(120, 120, 120).stroke_width(1),
                false,
                None,
            )?;
            chart
                .draw_series(std::iter::once(Text::new(name, (x, y), font(13))))
                .map_err(drawing)?;
        }
        let (lx, ly, _) = project(self.incidence.wi() * 1.15);
        line(
            &mut chart,
            vec![(lx, ly), (0.0, 0.0)],
            RGBColor(150, 150, 150).stroke_width(2),
            true,
            None,
        )?;
        // Quads back to front (painter's algorithm), lit by a light over the eye's shoulder.
        let light = DVec3::new(0.3, -0.6, 0.75).normalize();
        let mut quads = Vec::new();
        for r in 0..surface.len().saturating_sub(1) {
            for c in 0..surface[r].len().saturating_sub(1) {
                let q = [
                    surface[r][c] * scale,
                    surface[r][c + 1] * scale,
                    surface[r + 1][c + 1] * scale,
                    surface[r + 1][c] * scale,
                ];
                let n = (q[2] - q[0]).cross(q[3] - q[1]);
                if n.length_squared() < 1e-18 {
                    continue;
                }
                let shade = 0.3 + 0.7 * n.normalize().dot(light).abs();
                let mid = (q[0] + q[1] + q[2] + q[3]) * 0.25;
                let pts: Vec<(f64, f64)> = q
                    .iter()
                    .map(|p| {
                        let (x, y, _) = project(*p);
                        (x, y)
                    })
                    .collect();
                quads.push((project(mid).2, pts, mid.length(), shade));
            }
        }
        quads.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(quads.into_iter().map(|(_, pts, dist, shade)| {
                let base = ViridisRGB::get_color(0.25 + 0.7 * dist.min(1.0));
                let c = RGBColor(
                    (base.0 as f64 * shade) as u8,
                    (base.1 as f64 * shade) as u8,
                    (base.2 as f64 * shade) as u8,
                );
                Polygon::new(pts, c.filled())
            }))
            .map_err(drawing)?;
        Ok(())
    }
}
