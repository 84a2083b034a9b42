//! The sweep's chart: each grid point's success rate on the test instances with its Wilson 95 %
//! interval, points in grid order along the x axis, labelled by their settings. Drawn with
//! `plotters` (`skil_plot`).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use skil_plot::{Chart, DrawResult};

use crate::sweep::SweepReport;

/// The chart of a report, for [`skil_plot::render`].
struct SweepChart<'a>(&'a SweepReport);

/// Writes the chart of `report` to `path` (SVG or PNG by the extension), atomically.
pub fn write(report: &SweepReport, path: &Path) -> anyhow::Result<()> {
    let chart = SweepChart(report);
    crate::outputs::write_chart(&chart, chart.size(), path, "sweep plot")
}

impl Chart for SweepChart<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let report = self.0;
        let n = report.points.len();
        root.fill(&WHITE)?;
        let labels: Vec<String> = report
            .points
            .iter()
            .map(|p| {
                p.settings
                    .iter()
                    .map(|(_, v)| v.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            })
            .collect();
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("{}: success over {}", report.task, report.keys.join(" × ")),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(56)
            .build_cartesian_2d((0..n as i32).into_segmented(), 0.0f64..100.0)?;
        chart
            .configure_mesh()
            .x_labels(n.max(1))
            .x_label_formatter(&|x| match x {
                SegmentValue::CenterOf(i) => usize::try_from(*i)
                    .ok()
                    .and_then(|i| labels.get(i).cloned())
                    .unwrap_or_default(),
                _ => String::new(),
            })
            .x_desc(report.keys.join(", "))
            .y_desc("success on unseen instances (%)")
            .draw()?;
        let blue = RGBColor(31, 119, 180);
        chart
            .draw_series(report.points.iter().enumerate().map(|(i, p)| {
                ErrorBar::new_vertical(
                    SegmentValue::CenterOf(i as i32),
                    100.0 * p.ci95[0],
                    100.0 * p.rate,
                    100.0 * p.ci95[1],
                    blue.filled(),
                    10,
                )
            }))?
            .label("success rate, Wilson 95 % interval")
            .legend(move |(x, y)| Circle::new((x + 8, y), 4, blue.filled()));
        chart.draw_series(report.points.iter().enumerate().map(|(i, p)| {
            Circle::new(
                (SegmentValue::CenterOf(i as i32), 100.0 * p.rate),
                4,
                blue.filled(),
            )
        }))?;
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()?;
        Ok(())
    }
}

impl SweepChart<'_> {
    /// The canvas size in pixels.
    fn size(&self) -> (u32, u32) {
        let n = self.0.points.len();
        ((160 + 110 * n as u32).max(480), 360)
    }
}
