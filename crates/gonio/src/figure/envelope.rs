//! Envelope plots of y(x): per pixel column, the range of many samples filled between its
//! minimum and maximum, one panel per series (the paper's figure 2: the error of acos).

use super::draw::{font, tick, titled};
use super::{drawing, Figure};
use anyhow::Result;
use plotters::coord::Shift;
use plotters::prelude::*;

/// One series: its (min, max) per x interval, the intervals evenly spread over the x range.
#[derive(Debug)]
pub struct Series {
    /// Panel title.
    pub title: String,
    /// The y axis spans ±`y_max`.
    pub y_max: f64,
    /// Fill colour.
    pub color: RGBColor,
    /// (min, max) of the samples in each interval, left to right.
    pub columns: Vec<(f64, f64)>,
}

/// Panels of [`Series`] stacked, sharing the x axis.
#[derive(Debug)]
pub struct Envelope {
    /// Figure title.
    pub title: String,
    /// What the figure shows, in one line.
    pub subtitle: String,
    /// x range of every panel.
    pub x: (f64, f64),
    /// x and y axis names.
    pub labels: (String, String),
    /// The panels, top to bottom.
    pub series: Vec<Series>,
}

impl Figure for Envelope {
    fn size(&self) -> (u32, u32) {
        (1000, 640)
    }

    fn paint<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()> {
        let body = titled(area, &self.title, &self.subtitle)?;
        let parts = body.split_evenly((self.series.len().max(1), 1));
        for (s, part) in self.series.iter().zip(&parts) {
            let mut chart = ChartBuilder::on(part)
                .caption(&s.title, font(15))
                .margin(8)
                .x_label_area_size(35)
                .y_label_area_size(75)
                .build_cartesian_2d(self.x.0..self.x.1, -s.y_max..s.y_max)
                .map_err(drawing)?;
            chart
                .configure_mesh()
                .x_labels(9)
                .y_labels(5)
                .y_label_formatter(&|v| tick(*v))
                .x_desc(self.labels.0.as_str())
                .y_desc(self.labels.1.as_str())
                .label_style(font(12))
                .axis_desc_style(font(13))
                .light_line_style(RGBColor(240, 240, 240))
                .draw()
                .map_err(drawing)?;
            let n = s.columns.len().max(1) as f64;
            let dx = (self.x.1 - self.x.0) / n;
            let clamp = |v: f64| v.clamp(-s.y_max, s.y_max);
            chart
                .draw_series(s.columns.iter().enumerate().map(|(i, &(lo, hi))| {
                    let x = self.x.0 + i as f64 * dx;
                    Rectangle::new([(x, clamp(lo)), (x + dx, clamp(hi))], s.color.filled())
                }))
                .map_err(drawing)?;
        }
        Ok(())
    }
}
