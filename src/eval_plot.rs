//! `eval.png`: each task's closed-loop success rate as a bar with its 95 % Wilson
//! interval, tasks in evaluation order, the pooled rate last.

use std::path::Path;

use plotters::prelude::*;

use crate::eval_report::{EvalInfo, Rate};

/// Draw the per-task rates of `info` (in `tasks` order) to a PNG at `path`.
pub fn plot_success(info: &EvalInfo, tasks: &[String], path: &Path) -> Result<(), String> {
    foresight_training::plot::font()?;
    let mut rows: Vec<(String, Rate)> = tasks
        .iter()
        .filter_map(|t| info.per_task.get(t).map(|s| (t.clone(), s.rate)))
        .collect();
    rows.push(("all tasks".to_string(), info.overall.rate));
    let n = rows.len();
    let err = |e: &dyn std::fmt::Display| e.to_string();
    let root = BitMapBackend::new(path, (900, 120 + 44 * n as u32)).into_drawing_area();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let title = format!(
        "closed-loop success, {} episodes per task (95 % Wilson intervals)",
        info.per_task.values().map(|t| t.rate.n).max().unwrap_or(0)
    );
    // One segment per row, the first row at the top.
    let row_of = |i: usize| (n - 1 - i) as i32;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(150)
        .build_cartesian_2d(0f64..100f64, (0..n as i32 - 1).into_segmented())
        .map_err(|e| err(&e))?;
    let labels: Vec<String> = rows.iter().map(|(t, _)| t.clone()).collect();
    chart
        .configure_mesh()
        .x_desc("success %")
        .light_line_style(WHITE)
        .y_labels(n)
        .y_label_formatter(&|y| match y {
            SegmentValue::CenterOf(k) if (0..n as i32).contains(k) => {
                labels[n - 1 - *k as usize].clone()
            }
            _ => String::new(),
        })
        .disable_y_mesh()
        .draw()
        .map_err(|e| err(&e))?;
    for (i, (_, r)) in rows.iter().enumerate() {
        let k = row_of(i);
        let color = if i + 1 == n {
            RGBColor(90, 90, 90).to_rgba()
        } else {
            Palette99::pick(i).to_rgba()
        };
        let (bottom, top) = (SegmentValue::Exact(k), SegmentValue::Exact(k + 1));
        chart
            .draw_series([Rectangle::new(
                [(0.0, bottom), (r.pc_success, top)],
                color.mix(0.8).filled(),
            )])
            .map_err(|e| err(&e))?;
        chart
            .draw_series([PathElement::new(
                vec![
                    (r.ci_low, SegmentValue::CenterOf(k)),
                    (r.ci_high, SegmentValue::CenterOf(k)),
                ],
                BLACK.stroke_width(2),
            )])
            .map_err(|e| err(&e))?;
        chart
            .draw_series([Text::new(
                format!("{}/{}", r.successes, r.n),
                ((r.ci_high + 1.5).min(92.0), SegmentValue::CenterOf(k)),
                ("sans-serif", 15),
            )])
            .map_err(|e| err(&e))?;
    }
    root.present().map_err(|e| err(&e))
}
