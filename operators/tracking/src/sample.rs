//! The paper's training-time point sampling: a share of moving points, the rest static.

use foresight_msgs::Tracks;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand::seq::SliceRandom;

/// Largest displacement of point `p` from its start over its visible steps, px.
fn travel_px(t: &Tracks, p: usize) -> f32 {
    let [u0, v0, _] = t.at(0, p);
    (1..t.steps)
        .filter(|l| t.visible[l * t.points + p])
        .map(|l| {
            let [u, v, _] = t.at(l, p);
            (u - u0).hypot(v - v0)
        })
        .fold(0.0, f32::max)
}

/// Pick `n` points of `tracks`: `moving_fraction` of them among points that travel
/// more than `moving_threshold_px`, the rest among static ones (the paper: about
/// 1250 points, a quarter moving). When one kind runs short the other fills in;
/// fewer than `n` points in all gives them all. Deterministic for a given `seed`.
pub fn sample_points(
    tracks: &Tracks,
    n: usize,
    moving_fraction: f32,
    moving_threshold_px: f32,
    seed: u64,
) -> Tracks {
    let mut rng = StdRng::seed_from_u64(seed);
    let (mut moving, mut still): (Vec<usize>, Vec<usize>) = (0..tracks.points)
        .partition(|&p| tracks.visible[p] && travel_px(tracks, p) > moving_threshold_px);
    moving.shuffle(&mut rng);
    still.shuffle(&mut rng);
    let want_moving =
        ((n as f32 * moving_fraction.clamp(0.0, 1.0)).round() as usize).min(moving.len());
    let want_still = (n - want_moving).min(still.len());
    let want_moving = (n - want_still).min(moving.len());
    let mut chosen: Vec<usize> = moving[..want_moving]
        .iter()
        .chain(&still[..want_still])
        .copied()
        .collect();
    chosen.sort_unstable();
    let mut uvz = Vec::with_capacity(tracks.steps * chosen.len() * 3);
    let mut visible = Vec::with_capacity(tracks.steps * chosen.len());
    for l in 0..tracks.steps {
        for &p in &chosen {
            uvz.extend_from_slice(&tracks.at(l, p));
            visible.push(tracks.visible[l * tracks.points + p]);
        }
    }
    Tracks {
        header: tracks.header,
        camera: tracks.camera.clone(),
        steps: tracks.steps,
        points: chosen.len(),
        uvz,
        visible,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use foresight_msgs::Header;

    #[test]
    fn a_quarter_moving_when_both_kinds_suffice() {
        // 100 points over 2 steps; points 0..40 move 5 px, the rest stay.
        let points = 100;
        let mut uvz = vec![0.0; 2 * points * 3];
        for p in 0..40 {
            uvz[(points + p) * 3] = 5.0;
        }
        let t = Tracks {
            header: Header::default(),
            camera: "c".into(),
            steps: 2,
            points,
            uvz,
            visible: vec![true; 2 * points],
        };
        let s = sample_points(&t, 40, 0.25, 1.0, 7);
        assert_eq!(s.points, 40);
        let moving = (0..s.points).filter(|&p| travel_px(&s, p) > 1.0).count();
        assert_eq!(moving, 10);
        // Short of static points: moving ones fill in.
        let s = sample_points(&t, 90, 0.25, 1.0, 7);
        assert_eq!(s.points, 90);
        assert_eq!(
            (0..s.points).filter(|&p| travel_px(&s, p) > 1.0).count(),
            30
        );
        assert_eq!(
            sample_points(&t, 40, 0.25, 1.0, 7),
            sample_points(&t, 40, 0.25, 1.0, 7)
        );
    }
}
