//! The comparison's chart: one bar per (cell, policy) — the success rate with its Wilson 95 %
//! interval — grouped by cell, one colour per policy. Drawn with `plotters` into SVG
//! and PNG (`skil_plot`).

use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use skil_plot::{Chart, DrawResult};

use crate::compare::CompareReport;

/// Colours of the rows (policies), in order; they repeat beyond the sixth.
const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// The chart of a report, for [`skil_plot::render`].
struct CompareChart<'a>(&'a CompareReport);

/// Writes the chart of `report` to `path` (SVG or PNG by the extension), atomically.
pub fn write(report: &CompareReport, path: &Path) -> anyhow::Result<()> {
    let chart = CompareChart(report);
    crate::outputs::write_chart(&chart, chart.size(), path, "compare plot")
}

impl Chart for CompareChart<'_> {
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        let report = self.0;
        let rows = report.rows.len();
        let cells = report.rows.first().map_or(0, |r| r.cells.len());
        let bars = rows * cells;
        root.fill(&WHITE)?;
        // Bar k is cell k / rows, row k % rows.
        let label = |k: usize| -> String {
            let (cell, row) = (k / rows.max(1), k % rows.max(1));
            match (
                report.rows.get(row),
                report.rows.first().and_then(|r| r.cells.get(cell)),
            ) {
                (Some(r), Some(c)) if row == 0 => {
                    format!("{} s{} · {}", c.split, c.situation, r.policy)
                }
                (Some(r), _) => r.policy.clone(),
                _ => String::new(),
            }
        };
        let mut chart = ChartBuilder::on(root)
            .caption(
                format!("{}: success by policy and cell", report.task),
                ("sans-serif", 18),
            )
            .margin(12)
            .x_label_area_size(48)
            .y_label_area_size(56)
            .build_cartesian_2d((0..bars as i32).into_segmented(), 0.0f64..100.0)?;
        chart
            .configure_mesh()
            .x_labels(bars.max(1))
            .x_label_formatter(&|x| match x {
                SegmentValue::CenterOf(i) => usize::try_from(*i).map(label).unwrap_or_default(),
                _ => String::new(),
            })
            .x_desc("split · situation · policy")
            .y_desc("success (%)")
            .draw()?;
        for (i, row) in report.rows.iter().enumerate() {
            let colour = PALETTE[i % PALETTE.len()];
            let bar = |j: usize| (j * rows + i) as i32;
            chart
                .draw_series(row.cells.iter().enumerate().map(|(j, c)| {
                    Rectangle::new(
                        [
                            (SegmentValue::Exact(bar(j)), 0.0),
                            (SegmentValue::Exact(bar(j) + 1), 100.0 * c.rate),
                        ],
                        colour.mix(0.7).filled(),
                    )
                }))?
                .label(format!("{} ({} demos)", row.policy, row.demos))
                .legend(move |(x, y)| {
                    Rectangle::new([(x, y - 5), (x + 12, y + 5)], colour.filled())
                });
            chart.draw_series(row.cells.iter().enumerate().map(|(j, c)| {
                ErrorBar::new_vertical(
                    SegmentValue::CenterOf(bar(j)),
                    100.0 * c.ci95[0],
                    100.0 * c.rate,
                    100.0 * c.ci95[1],
                    BLACK.filled(),
                    8,
                )
            }))?;
        }
        chart
            .configure_series_labels()
            .border_style(BLACK)
            .background_style(WHITE.mix(0.8))
            .draw()?;
        Ok(())
    }
}

impl CompareChart<'_> {
    /// The canvas size in pixels.
    fn size(&self) -> (u32, u32) {
        let bars = self.0.rows.len() * self.0.rows.first().map_or(0, |r| r.cells.len());
        ((200 + 60 * bars as u32).max(520), 380)
    }
}
