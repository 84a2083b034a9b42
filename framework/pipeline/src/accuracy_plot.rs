//! The keypoint-accuracy chart: over the tenths of the episodes, the median and 90th-percentile
//! 3D error of the visible keypoints and the share of keypoints that are occluded. SVG, drawn
//! with `plotters`.

use std::path::Path;

use plotters::prelude::*;

use crate::accuracy::{AccuracyReport, PHASES};

/// Writes the chart of `report` to `path` (SVG).
pub fn write(report: &AccuracyReport, path: &Path) -> anyhow::Result<()> {
    let fail = |e: &dyn std::fmt::Display| anyhow::anyhow!("accuracy plot {}: {e}", path.display());
    let root = SVGBackend::new(path, (640, 380)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| fail(&e))?;
    let top = report
        .by_phase
        .iter()
        .map(|p| p.visible.mm_p90)
        .fold(50.0f64, f64::max)
        * 1.1;
    let mut chart = ChartBuilder::on(&root)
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
        .build_cartesian_2d(0.0f64..100.0, 0.0f64..top)
        .map_err(|e| fail(&e))?
        .set_secondary_coord(0.0f64..100.0, 0.0f64..100.0);
    chart
        .configure_mesh()
        .x_desc("episode progress (%)")
        .y_desc("3D error of visible keypoints (mm)")
        .draw()
        .map_err(|e| fail(&e))?;
    chart
        .configure_secondary_axes()
        .y_desc("occluded (%)")
        .draw()
        .map_err(|e| fail(&e))?;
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
        ))
        .map_err(|e| fail(&e))?
        .label("median")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], blue.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(
            series(&|k| report.by_phase[k].visible.mm_p90),
            orange.stroke_width(2),
        ))
        .map_err(|e| fail(&e))?
        .label("90th percentile")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], orange.stroke_width(2)));
    chart
        .draw_secondary_series(LineSeries::new(
            series(&|k| 100.0 * report.by_phase[k].occluded),
            grey.stroke_width(1),
        ))
        .map_err(|e| fail(&e))?
        .label("occluded (right axis)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], grey.stroke_width(1)));
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::UpperLeft)
        .border_style(BLACK)
        .background_style(WHITE.mix(0.8))
        .draw()
        .map_err(|e| fail(&e))?;
    root.present().map_err(|e| fail(&e))?;
    Ok(())
}
