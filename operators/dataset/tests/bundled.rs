//! Samples from the bundled session line up with what was recorded.

use foresight_dataset::*;
use foresight_recording::Session;

fn bundled() -> Session {
    Session::open_intact(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../recordings/pick-place-v3.mcap"
    ))
    .unwrap()
}

#[test]
fn episodes_hold_every_recorded_step_in_order() {
    let s = bundled();
    let eps = episodes(&s).unwrap();
    assert_eq!(eps.len(), s.info.episodes.len());
    for (ep, info) in eps.iter().zip(&s.info.episodes) {
        assert_eq!(
            ep.steps.len() as i64,
            info.steps.unwrap(),
            "episode {}",
            ep.index
        );
        assert_eq!(ep.success, Some(true));
        assert_eq!(ep.task, "pick-place-v3");
        assert!(ep.steps.windows(2).all(|w| w[1].step == w[0].step + 1));
        assert!(
            ep.steps
                .iter()
                .all(|st| st.frames.len() == 2 && st.action.is_some())
        );
        assert!(
            ep.steps
                .iter()
                .all(|st| st.frames.values().all(|f| f.header.step == st.step))
        );
    }
}

#[test]
fn windows_have_the_papers_shape_and_stay_in_their_episode() {
    let eps = episodes(&bundled()).unwrap();
    let spec = WindowSpec {
        history: 10,
        future_shift: 3,
        action_chunk: 5,
    };
    let w = Windows::new(&eps, spec);
    let expected: usize = eps.iter().map(|e| e.steps.len()).sum();
    assert_eq!(w.windows.len(), expected);
    for win in &w.windows {
        let n = eps[win.episode].steps.len();
        let t = *win.history.last().unwrap();
        assert_eq!(win.history.len(), 10);
        // Before step 9 the history is padded with step 0, as the node pads it.
        let want: Vec<usize> = (0..10).map(|i| (t + i + 1).saturating_sub(10)).collect();
        assert_eq!(win.history, want);
        assert_eq!(win.future, (t + 3).min(n - 1));
        assert_eq!(win.actions.len(), 5);
        assert_eq!(win.actions[0], t);
        assert!(win.actions.iter().all(|a| *a < n));
    }
    // The first window of episode 0 is step 0 repeated, its chunk steps 0..5;
    // the tenth is the first without padding.
    assert_eq!(w.windows[0].history, vec![0; 10]);
    assert_eq!(w.windows[0].actions, vec![0, 1, 2, 3, 4]);
    assert_eq!(w.windows[9].history, (0..10).collect::<Vec<_>>());
    assert_eq!(w.windows[2].history, [vec![0; 8], vec![1, 2]].concat());
}
