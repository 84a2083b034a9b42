//! The keypoint-accuracy chart: over the tenths of the episodes, the median and 90th-percentile
//! 3D error of the visible keypoints and the share of keypoints that are occluded. SVG, drawn
//! with `plotters`.

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use skil_plot::{Chart, DrawResult};

use crate::accuracy::{AccuracyReport, PHASES};

/// The chart of a report, for [`skil_plot::render`].
struct AccuracyChart<'a>(&'a AccuracyReport);

/// Writes the chart of `report` to `path` (SVG or PNG by the extension), atomically.
pub fn write(report: &AccuracyReport, path: &Path) -> anyhow::Result<()> {
    let chart = AccuracyChart(report);
    crate::outputs::write_chart(&chart, chart.size(), path, "accuracy plot")
}

impl Chart for AccuracyChart<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let report = self.0;
        root.fill(&WHITE)?;
        let top = report
            .by_phase
            .iter()
            .map(|p| p.visible.mm_p90)
            .fold(50.0f64, f64::max)
            * 1.1;
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!(
                    "{}: matched keypoints vs ground truth ({} episodes)",
                    report.task, report.episodes
                ),
                ("sans-serif", 16),
            )
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .right_y_label_area_size(48)
            .build_cartesian_2d(0.0f64..100.0, 0.0f64..top)?
            .set_secondary_coord(0.0f64..100.0, 0.0f64..100.0);
        chart
            .configure_mesh()
            .x_desc("episode progress (%)")
            .y_desc("3D error of visible keypoints (mm)")
            .draw()?;
        chart
            .configure_secondary_axes()
            .y_desc("occluded (%)")
            .draw()?;
        let centre = |k: usize| 100.0 * (k as f64 + 0.5) / PHASES as f64;
        let blue = RGBColor(31, 119, 180);
        let orange = RGBColor(255, 127, 14);
        let grey = RGBColor(120, 120, 120);
        let series = |f: &dyn Fn(usize) -> f64| -> Vec<(f64, f64)> {
            (0..report.by_phase.len())
                .map(|k| (centre(k), f(k)))
                .collect()
        };
        chart
            .draw_series(LineSeries::new(
                series(&|k| report.by_phase[k].visible.mm_median),
                blue.stroke_width(2),
            ))?
            .label("median")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], blue.stroke_width(2))
            });
        chart
            .draw_series(LineSeries::new(
                series(&|k| report.by_phase[k].visible.mm_p90),
                orange.stroke_width(2),
            ))?
            .label("90th percentile")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], orange.stroke_width(2))
            });
        chart
            .draw_secondary_series(LineSeries::new(
                series(&|k| 100.0 * report.by_phase[k].occluded),
                grey.stroke_width(1),
            ))?
            .label("occluded (right axis)")
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 16, y)], grey.stroke_width(1))
            });
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::UpperLeft)
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()?;
        Ok(())
    }
}

impl AccuracyChart<'_> {
    /// The canvas size in pixels.
    fn size(&self) -> (u32, u32) {
        (640, 380)
    }
}
