//! Seeded, continuous placements in `sim-metaworld`: one seed gives one placement
//! every time, two seeds give two, and the streams (collect, validation, eval) are
//! disjoint.

mod common;

use serde_json::Value;

/// (seed, object xyz, goal xyz) of `episodes` resets of the node's `Sim`.
fn placements(task: &str, stream: &str, seed: u64, episodes: usize) -> Vec<(i64, Vec<f64>)> {
    let (seed, episodes) = (seed.to_string(), episodes.to_string());
    let out = common::venv_python(
        "nodes/sim-metaworld",
        "placement_check.py",
        &[task, stream, &seed, &episodes],
    );
    let rows: Vec<Value> = serde_json::from_slice(&out).unwrap();
    rows.iter()
        .map(|r| {
            let xyz = |k: &str| -> Vec<f64> {
                r[k].as_array()
                    .unwrap()
                    .iter()
                    .map(|v| v.as_f64().unwrap())
                    .collect()
            };
            let mut p = xyz("object_init_m");
            p.extend(xyz("goal_m"));
            (r["seed"].as_i64().unwrap(), p)
        })
        .collect()
}

fn distance(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).powi(2))
        .sum::<f64>()
        .sqrt()
}

#[test]
fn one_seed_gives_one_placement_and_two_seeds_two() {
    for task in ["pick-place-v3", "drawer-open-v3"] {
        let first = placements(task, "collect", 0, 3);
        let again = placements(task, "collect", 0, 3);
        assert_eq!(
            first, again,
            "{task}: the same seeds placed the objects differently"
        );
        assert_eq!(first.iter().map(|(s, _)| *s).collect::<Vec<_>>(), [0, 1, 2]);
        for i in 0..3 {
            for j in i + 1..3 {
                let d = distance(&first[i].1, &first[j].1);
                assert!(
                    d > 1e-3,
                    "{task}: seeds {i} and {j} gave one placement ({d} m apart)"
                );
            }
        }
        // A later SEED continues the stream: its first episode is seed 1's.
        assert_eq!(placements(task, "collect", 1, 1)[0], first[1], "{task}");
        // The evaluation stream never meets the collection stream.
        let eval = placements(task, "eval", 0, 2);
        assert_eq!(eval[0].0, 2_000_000);
        assert!(
            eval.iter()
                .all(|(_, p)| first.iter().all(|(_, q)| distance(p, q) > 1e-6))
        );
    }
}
