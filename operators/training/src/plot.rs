//! Loss curves: `losses.csv` read back, and a PNG of every term on a log axis
//! (plotters' bitmap backend, text in DejaVu Sans from the system fonts).

use std::path::Path;
use std::sync::OnceLock;

use plotters::prelude::*;
use plotters::style::{FontStyle, register_font};

use crate::TrainError;
use crate::trainer::COLUMNS;

const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
];

/// Register DejaVu Sans as plotters' `sans-serif` (once per process).
pub fn font() -> Result<(), String> {
    static DONE: OnceLock<Result<(), String>> = OnceLock::new();
    DONE.get_or_init(|| {
        let bytes = FONT_PATHS
            .iter()
            .find_map(|p| std::fs::read(p).ok())
            .ok_or(
                "no DejaVu Sans font; install Debian's fonts-dejavu-core (scripts/setup.sh does)",
            )?;
        register_font(
            "sans-serif",
            FontStyle::Normal,
            Box::leak(bytes.into_boxed_slice()),
        )
        .map_err(|_| "DejaVu Sans does not parse".to_string())
    })
    .clone()
}

/// Rows of `losses.csv` (header skipped; NaN where a term is absent).
pub fn read_csv(path: &Path) -> Result<Vec<Vec<f64>>, TrainError> {
    let text = std::fs::read_to_string(path).map_err(|e| TrainError::io(path, e))?;
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .enumerate()
        .map(|(i, l)| {
            let row: Result<Vec<f64>, _> = l.split(',').map(str::parse::<f64>).collect();
            row.ok()
                .filter(|r| r.len() == COLUMNS.len())
                .ok_or_else(|| {
                    TrainError::Data(format!(
                        "{}: line {} is not a loss row",
                        path.display(),
                        i + 2
                    ))
                })
        })
        .collect()
}

/// Plot every loss term against the step.
pub fn plot_losses(rows: &[Vec<f64>], path: &Path) -> Result<(), String> {
    font()?;
    let terms = [
        (2, "total"),
        (3, "arm"),
        (4, "gripper"),
        (5, "kl"),
        (6, "depth"),
        (7, "future"),
        (8, "flow"),
    ];
    let positive = |v: f64| v.is_finite() && v > 0.0;
    let values: Vec<f64> = rows
        .iter()
        .flat_map(|r| terms.iter().map(|(i, _)| r[*i]))
        .filter(|v| positive(*v))
        .collect();
    if values.is_empty() {
        return Err("no finite positive loss yet".into());
    }
    let lo = values.iter().cloned().fold(f64::INFINITY, f64::min);
    let hi = values.iter().cloned().fold(0.0, f64::max);
    let last_step = rows.last().map_or(1.0, |r| r[0]).max(1.0);
    let root = BitMapBackend::new(path, (900, 560)).into_drawing_area();
    let err = |e: &dyn std::fmt::Display| e.to_string();
    root.fill(&WHITE).map_err(|e| err(&e))?;
    let mut chart = ChartBuilder::on(&root)
        .caption("3D Foresight training losses", ("sans-serif", 22))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(0f64..last_step, (lo * 0.8..hi * 1.25).log_scale())
        .map_err(|e| err(&e))?;
    chart
        .configure_mesh()
        .x_desc("step")
        .y_desc("loss (log)")
        .draw()
        .map_err(|e| err(&e))?;
    for (k, (col, name)) in terms.iter().enumerate() {
        let pts: Vec<(f64, f64)> = rows
            .iter()
            .map(|r| (r[0], r[*col]))
            .filter(|p| positive(p.1))
            .collect();
        if pts.is_empty() {
            continue;
        }
        let color = Palette99::pick(k).to_rgba();
        chart
            .draw_series(LineSeries::new(pts, color.stroke_width(2)))
            .map_err(|e| err(&e))?
            .label(*name)
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()
        .map_err(|e| err(&e))?;
    root.present().map_err(|e| err(&e))
}
