//! The uniform query grid used at inference.

/// Pixel positions of a grid with `step_px` spacing, `margin_px` away from the border.
/// Integer coordinates are pixel centres.
pub fn grid_points(width: u32, height: u32, step_px: u32, margin_px: u32) -> Vec<(f32, f32)> {
    let step = step_px.max(1) as usize;
    let mut points = Vec::new();
    let (w, h) = (
        width.saturating_sub(margin_px),
        height.saturating_sub(margin_px),
    );
    for v in (margin_px..h).step_by(step) {
        for u in (margin_px..w).step_by(step) {
            points.push((u as f32, v as f32));
        }
    }
    points
}

#[cfg(test)]
mod tests {
    #[test]
    fn grid_covers_the_image_inside_the_margin() {
        let g = super::grid_points(32, 17, 8, 4);
        assert_eq!(
            g,
            vec![
                (4.0, 4.0),
                (12.0, 4.0),
                (20.0, 4.0),
                (4.0, 12.0),
                (12.0, 12.0),
                (20.0, 12.0)
            ]
        );
    }
}
