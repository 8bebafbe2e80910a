//! The random-shift augmentation: image content moves by whole pixels with the
//! border replicated (DrQ's pad-and-crop). One shift applies to every frame,
//! view, depth map, future target and track of a sample, so the sample stays
//! consistent; the frozen encoder's tokens are cached once per shift.

/// Content moves right by `dx` and down by `dy` pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shift {
    /// Pixels right.
    pub dx: i32,
    /// Pixels down.
    pub dy: i32,
}

/// No shift, and the four shifts of `px` along each axis.
pub fn shifts(px: i32) -> Vec<Shift> {
    let none = Shift { dx: 0, dy: 0 };
    if px == 0 {
        return vec![none];
    }
    vec![
        none,
        Shift { dx: px, dy: 0 },
        Shift { dx: -px, dy: 0 },
        Shift { dx: 0, dy: px },
        Shift { dx: 0, dy: -px },
    ]
}

fn shifted<T: Copy>(src: &[T], size: usize, channels: usize, s: Shift) -> Vec<T> {
    if s.dx == 0 && s.dy == 0 {
        return src.to_vec();
    }
    let clamp = |v: i64| v.clamp(0, size as i64 - 1) as usize;
    let mut out = Vec::with_capacity(src.len());
    for y in 0..size {
        let sy = clamp(y as i64 - s.dy as i64);
        for x in 0..size {
            let sx = clamp(x as i64 - s.dx as i64);
            let i = (sy * size + sx) * channels;
            out.extend_from_slice(&src[i..i + channels]);
        }
    }
    out
}

/// Shift a square RGB8 image of side `size`.
pub fn shift_rgb8(rgb: &[u8], size: usize, s: Shift) -> Vec<u8> {
    shifted(rgb, size, 3, s)
}

/// Shift a square depth map of side `size`.
pub fn shift_depth(depth: &[f32], size: usize, s: Shift) -> Vec<f32> {
    shifted(depth, size, 1, s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shift_moves_content_and_replicates_the_border() {
        // 3×3 single-channel ramp, as depth.
        let d: Vec<f32> = (0..9).map(|v| v as f32).collect();
        let right = shift_depth(&d, 3, Shift { dx: 1, dy: 0 });
        assert_eq!(right, vec![0., 0., 1., 3., 3., 4., 6., 6., 7.]);
        let up = shift_depth(&d, 3, Shift { dx: 0, dy: -1 });
        assert_eq!(up, vec![3., 4., 5., 6., 7., 8., 6., 7., 8.]);
        let rgb: Vec<u8> = (0..27).collect();
        let s = shift_rgb8(&rgb, 3, Shift { dx: 0, dy: 1 });
        assert_eq!(&s[9..12], &rgb[0..3]);
        assert_eq!(shifts(0).len(), 1);
        assert_eq!(shifts(4).len(), 5);
    }
}
