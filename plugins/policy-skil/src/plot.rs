//! The loss-curve picture `loss.png`: the training loss (mean between records) and the
//! validation loss of the EMA weights over the optimiser steps on a log scale, the best
//! validation point marked, and the learning rate on the right axis. Drawn with `skil_plot`.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use skil_dataset::write_atomic;
use skil_plot::{Chart, DrawResult, Format};

use crate::{LossRecord, PolicyError};

/// Canvas size of `loss.png`.
const SIZE: (u32, u32) = (720, 400);
const BLUE: RGBColor = RGBColor(31, 119, 180);
const ORANGE: RGBColor = RGBColor(255, 127, 14);
const GREY: RGBColor = RGBColor(150, 150, 150);

/// The chart of a loss history.
struct LossChart<'a>(&'a [LossRecord]);

/// A loss that can sit on a log axis.
fn plottable(v: f32) -> Option<f64> {
    (v.is_finite() && v > 0.0).then_some(f64::from(v))
}

impl Chart for LossChart<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let history = self.0;
        root.fill(&WHITE)?;
        let train: Vec<(f64, f64)> = history
            .iter()
            .filter_map(|r| plottable(r.train_loss).map(|v| (r.step as f64, v)))
            .collect();
        let val: Vec<(f64, f64)> = history
            .iter()
            .filter_map(|r| r.val_loss.and_then(plottable).map(|v| (r.step as f64, v)))
            .collect();
        let (lo, hi) = train
            .iter()
            .chain(&val)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), (_, v)| {
                (a.min(*v), b.max(*v))
            });
        // The y axis is log₁₀(loss) on a linear coordinate, labelled with the loss itself:
        // plotters' own log axis labels only the decades, and a run often spans one. Whole
        // decades, at least one.
        let (lo, hi) = if lo.is_finite() {
            let (a, b) = (lo.log10().floor(), hi.log10().ceil());
            (a, b.max(a + 1.0))
        } else {
            (-2.0, -1.0)
        };
        let log = |points: &[(f64, f64)]| -> Vec<(f64, f64)> {
            points.iter().map(|&(x, v)| (x, v.log10())).collect()
        };
        let max_step = history.iter().map(|r| r.step).max().unwrap_or(1).max(1) as f64;
        let max_lr = history.iter().map(|r| r.lr).fold(0.0, f64::max);
        let max_lr = if max_lr > 0.0 { max_lr * 1.05 } else { 1.0 };
        let mut chart = ChartBuilder::on(root)
            .caption("loss over training", ("sans-serif", 18))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(64)
            .right_y_label_area_size(64)
            .build_cartesian_2d(0.0..max_step, lo..hi)?
            .set_secondary_coord(0.0..max_step, 0.0..max_lr);
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .x_desc("optimiser step")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .y_desc("loss (log scale)")
            .y_labels(8)
            .y_label_formatter(&|v| {
                let loss = 10f64.powf(*v);
                if loss >= 0.01 {
                    format!("{loss:.2}")
                } else {
                    format!("{loss:.1e}")
                }
            })
            .draw()?;
        chart
            .configure_secondary_axes()
            .y_desc("learning rate")
            .y_label_formatter(&|v| format!("{v:.0e}"))
            .draw()?;
        chart
            .draw_secondary_series(LineSeries::new(
                history.iter().map(|r| (r.step as f64, r.lr)),
                GREY.stroke_width(1),
            ))?
            .label("learning rate (right axis)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], GREY.stroke_width(1)));
        chart
            .draw_series(LineSeries::new(log(&train), BLUE.stroke_width(2)))?
            .label("training (mean between points)")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2)));
        if !val.is_empty() {
            chart
                .draw_series(LineSeries::new(log(&val), ORANGE.stroke_width(2)).point_size(3))?
                .label("validation (EMA weights)")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 16, y)], ORANGE.stroke_width(2))
                });
            let best = val
                .iter()
                .copied()
                .fold(val[0], |b, p| if p.1 < b.1 { p } else { b });
            chart
                .draw_series(std::iter::once(Cross::new(
                    (best.0, best.1.log10()),
                    7,
                    BLACK.stroke_width(2),
                )))?
                .label(format!("best validation {:.4} at step {}", best.1, best.0))
                .legend(|(x, y)| Cross::new((x + 8, y), 5, BLACK.stroke_width(2)));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperRight)
            .border_style(BLACK)
            .background_style(WHITE.mix(0.85))
            .draw()?;
        Ok(())
    }
}

/// Renders the loss history as PNG bytes.
pub fn render_loss_curve(history: &[LossRecord]) -> Result<Vec<u8>, PolicyError> {
    skil_plot::render(&LossChart(history), Format::Png, SIZE).map_err(|e| PolicyError::Io {
        path: "loss curve".into(),
        message: e.to_string(),
    })
}

/// Writes [`render_loss_curve`] to `path` atomically.
pub fn write_loss_curve(path: &Path, history: &[LossRecord]) -> Result<(), PolicyError> {
    let bytes = render_loss_curve(history)?;
    write_atomic(path, &bytes).map_err(|e| PolicyError::io(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(step: usize, train: f32, val: Option<f32>) -> LossRecord {
        LossRecord {
            step,
            train_loss: train,
            val_loss: val,
            lr: 1e-4 * (1.0 - step as f64 / 1000.0),
        }
    }

    fn count(png: &[u8], colour: RGBColor) -> usize {
        let image = image::load_from_memory(png).expect("a PNG").to_rgb8();
        assert_eq!(image.dimensions(), SIZE);
        let near = |a: u8, b: u8| a.abs_diff(b) < 30;
        image
            .pixels()
            .filter(|p| near(p.0[0], colour.0) && near(p.0[1], colour.1) && near(p.0[2], colour.2))
            .count()
    }

    #[test]
    fn draws_both_curves_with_their_colours() {
        let history: Vec<LossRecord> = (1..=10)
            .map(|k: usize| {
                let step = 100 * k;
                let train = 1.0 / k as f32;
                (step, train, k.is_multiple_of(2).then_some(train * 1.3))
            })
            .map(|(s, t, v)| record(s, t, v))
            .collect();
        let png = render_loss_curve(&history).expect("render");
        assert!(count(&png, BLUE) > 300, "training curve");
        assert!(count(&png, ORANGE) > 200, "validation curve");
        // Without validation, no orange is drawn.
        let no_val: Vec<LossRecord> = history
            .iter()
            .map(|r| LossRecord {
                val_loss: None,
                ..r.clone()
            })
            .collect();
        assert_eq!(
            count(&render_loss_curve(&no_val).expect("render"), ORANGE),
            0
        );
    }

    #[test]
    fn renders_an_empty_or_diverged_history() {
        render_loss_curve(&[]).expect("empty");
        render_loss_curve(&[
            record(1, f32::NAN, Some(f32::INFINITY)),
            record(2, 0.0, None),
        ])
        .expect("nothing plottable");
    }
}
