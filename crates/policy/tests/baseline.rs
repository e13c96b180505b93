//! The knowledge-guided baseline (tail-node rule) against a brute-force reference, and end to end on a
//! KG's real coarse-to-fine retrieval.

use proptest::prelude::*;
use ste_kg::{CoarseParams, Kg, Search, WriteOptions, coarse, fine, synth, write_kg};
use ste_policy::baseline::{STOP_BONUS, cosine};
use ste_policy::{
    Action, BaselineParams, Candidate, Knowledge, KnowledgeBaseline, Panorama, Policy, Step,
    TokenEmbeddings, goal_nodes, goal_room, goal_seeds,
};

/// Reference cosine in f64 (0 for a zero vector).
fn cos64(a: &[f32], b: &[f32]) -> f64 {
    let dot: f64 = a
        .iter()
        .zip(b)
        .map(|(&x, &y)| f64::from(x) * f64::from(y))
        .sum();
    let na: f64 = a.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>().sqrt();
    let nb: f64 = b.iter().map(|&x| f64::from(x).powi(2)).sum::<f64>().sqrt();
    if na == 0.0 || nb == 0.0 {
        0.0
    } else {
        dot / (na * nb)
    }
}

/// Wrapped angular distance through atan2 (another formula than the code's rem_euclid).
fn gap64(a: f32, b: f32) -> f64 {
    let d = f64::from(a) - f64::from(b);
    d.sin().atan2(d.cos()).abs()
}

/// The best cosine of `view` to `rows` (None for no rows).
fn best64(view: &[f32], rows: &[Vec<f32>]) -> Option<f64> {
    rows.iter().map(|t| cos64(view, t)).reduce(f64::max)
}

/// Every acceptable score of candidate `c` (views within 1e-4 rad of the nearest count as ties):
/// goal cosine + w * next cosine, a missing set counting 0.
fn reference_candidate(
    p: &Panorama,
    next: &[Vec<f32>],
    goal: &[Vec<f32>],
    w: f32,
    c: &Candidate,
) -> Vec<f64> {
    let gaps: Vec<f64> = p.headings.iter().map(|&h| gap64(h, c.heading)).collect();
    let best = gaps.iter().cloned().fold(f64::INFINITY, f64::min);
    (0..p.views())
        .filter(|&v| gaps[v] <= best + 1e-4)
        .map(|v| {
            let view = &p.features[v * p.dim..(v + 1) * p.dim];
            best64(view, goal).unwrap_or(0.0) + f64::from(w) * best64(view, next).unwrap_or(0.0)
        })
        .collect()
}

/// The acceptable STOP scores over `views`: a view shows the goal when its goal cosine reaches
/// the threshold and every other retrieved or predicted event's; NaN = on a boundary (f32 vs f64).
fn reference_stop(
    p: &Panorama,
    views: &[usize],
    others: &[Vec<f32>],
    goal: &[Vec<f32>],
    threshold: f32,
) -> f64 {
    if goal.is_empty() || views.is_empty() {
        return -1.0 - f64::from(STOP_BONUS);
    }
    let t = f64::from(threshold);
    let mut shown = f64::NEG_INFINITY;
    let mut best = f64::NEG_INFINITY;
    for &v in views {
        let view = &p.features[v * p.dim..(v + 1) * p.dim];
        let g = best64(view, goal).unwrap_or(f64::NEG_INFINITY);
        let o = best64(view, others).unwrap_or(f64::NEG_INFINITY);
        if (g - t).abs() < 1e-5 || (g - o).abs() < 1e-5 {
            return f64::NAN;
        }
        if g >= t && g >= o {
            shown = shown.max(g);
        }
        best = best.max(g);
    }
    if shown.is_finite() {
        f64::from(STOP_BONUS) + shown
    } else {
        best - f64::from(STOP_BONUS)
    }
}

fn rows(flat: &[f32], dim: usize) -> Vec<Vec<f32>> {
    flat.chunks(dim).map(<[f32]>::to_vec).collect()
}

fn arb_rows(dim: usize, max: usize) -> impl Strategy<Value = Vec<f32>> {
    (0..=max).prop_flat_map(move |n| proptest::collection::vec(-1f32..1.0, n * dim))
}

const DIM: usize = 6;

proptest! {
    #[test]
    fn baseline_matches_brute_force(
        views in proptest::collection::vec((-3.1f32..3.1, proptest::collection::vec(-1f32..1.0, DIM)), 1..9),
        retrieved in arb_rows(DIM, 4),
        next in arb_rows(DIM, 5),
        goal in arb_rows(DIM, 4),
        cands in proptest::collection::vec((-6.0f32..6.0, 0f32..4.0), 0..7),
        threshold in -0.5f32..0.99,
        next_weight in 0f32..2.0,
    ) {
        let pano = Panorama {
            features: views.iter().flat_map(|(_, f)| f.clone()).collect(),
            headings: views.iter().map(|(h, _)| *h).collect(),
            dim: DIM,
        };
        let k = Knowledge { dim: DIM, retrieved: retrieved.clone(), next: next.clone(), goal: goal.clone() };
        let candidates: Vec<Candidate> = cands.iter().map(|&(heading, distance)| Candidate { heading, distance }).collect();
        let params = |stop_any_view| BaselineParams {
            view_encoder: "test".into(), view_dim: DIM, stop_threshold: threshold, stop_any_view, next_weight,
        };
        let instr = TokenEmbeddings::new(vec![0.1; 384], 1, 384).unwrap();
        let step = Step { instruction: &instr, panorama: &pano, knowledge: &k, candidates: &candidates };
        let s = KnowledgeBaseline::new(params(false)).unwrap().step(&step).unwrap();

        // candidates: the view nearest in heading; goal cosine + w * cosine to the successors (or
        // to the hits without any)
        let targets = if next.is_empty() { rows(&retrieved, DIM) } else { rows(&next, DIM) };
        let goal_rows = rows(&goal, DIM);
        prop_assert_eq!(s.candidates.len(), candidates.len());
        for (i, c) in candidates.iter().enumerate() {
            let ok = reference_candidate(&pano, &targets, &goal_rows, next_weight, c);
            prop_assert!(ok.iter().any(|&w| (f64::from(s.candidates[i]) - w).abs() < 1e-4),
                "candidate {}: {} not in {:?}", i, s.candidates[i], ok);
        }
        // STOP: the forward view (heading nearest 0; ties: any of them), or any view
        let mut others = rows(&retrieved, DIM);
        others.extend(rows(&next, DIM));
        let gaps: Vec<f64> = pano.headings.iter().map(|&h| gap64(h, 0.0)).collect();
        let best = gaps.iter().cloned().fold(f64::INFINITY, f64::min);
        let fwd: Vec<usize> = (0..pano.views()).filter(|&v| gaps[v] <= best + 1e-4).collect();
        let want: Vec<f64> = fwd.iter().map(|&v| reference_stop(&pano, &[v], &others, &goal_rows, threshold)).collect();
        prop_assert!(want.iter().any(|&w| w.is_nan() || (f64::from(s.stop) - w).abs() < 1e-5),
            "stop {} not in {:?}", s.stop, want);
        let any_view = KnowledgeBaseline::new(params(true)).unwrap().step(&step).unwrap();
        let all: Vec<usize> = (0..pano.views()).collect();
        let want_any = reference_stop(&pano, &all, &others, &goal_rows, threshold);
        prop_assert!(want_any.is_nan() || (f64::from(any_view.stop) - want_any).abs() < 1e-5,
            "any-view stop {} != {}", any_view.stop, want_any);
    }
}

#[test]
fn next_weight_must_be_a_finite_weight() {
    for w in [f32::NAN, -0.1, f32::INFINITY] {
        let r = KnowledgeBaseline::new(BaselineParams {
            view_encoder: "x".into(),
            view_dim: 4,
            stop_threshold: 0.5,
            stop_any_view: false,
            next_weight: w,
        });
        assert!(r.is_err(), "next_weight {w} accepted");
    }
}

#[test]
fn cosine_of_zero_vector_is_zero() {
    assert_eq!(cosine(&[0.0, 0.0], &[1.0, 2.0]), 0.0);
    assert!((cosine(&[1.0, 0.0], &[2.0, 0.0]) - 1.0).abs() < 1e-6);
}

#[test]
fn bad_parameters_and_inputs_are_refused() {
    assert!(
        KnowledgeBaseline::new(BaselineParams {
            view_encoder: "x".into(),
            view_dim: 4,
            stop_threshold: f32::NAN,
            stop_any_view: false,
            next_weight: 1.0,
        })
        .is_err()
    );
    assert!(
        KnowledgeBaseline::new(BaselineParams {
            view_encoder: "x".into(),
            view_dim: 0,
            stop_threshold: 0.5,
            stop_any_view: false,
            next_weight: 1.0,
        })
        .is_err()
    );
    let p = KnowledgeBaseline::new(BaselineParams {
        view_encoder: "x".into(),
        view_dim: 4,
        stop_threshold: 0.5,
        stop_any_view: false,
        next_weight: 1.0,
    })
    .unwrap();
    let instr = TokenEmbeddings::new(vec![0.0; 384], 1, 384).unwrap();
    let pano = Panorama {
        features: vec![1.0; 8],
        headings: vec![0.0, 1.0],
        dim: 4,
    };
    let mut k = Knowledge::off(4);
    k.next = vec![1.0; 7]; // not a multiple of 4
    let r = p.step(&Step {
        instruction: &instr,
        panorama: &pano,
        knowledge: &k,
        candidates: &[],
    });
    assert!(
        matches!(
            r,
            Err(ste_policy::PolicyError::Input {
                field: "knowledge",
                ..
            })
        ),
        "{r:?}"
    );
    let empty = Panorama {
        features: vec![],
        headings: vec![],
        dim: 4,
    };
    let r = p.step(&Step {
        instruction: &instr,
        panorama: &empty,
        knowledge: &Knowledge::off(4),
        candidates: &[],
    });
    assert!(
        matches!(
            r,
            Err(ste_policy::PolicyError::Input {
                field: "panorama",
                ..
            })
        ),
        "{r:?}"
    );
}

/// End to end on ste-kg's coarse-to-fine retrieval: the candidate facing what comes next wins, and STOP
/// wins once the forward view shows the goal room.
#[test]
fn follows_the_successors_and_stops_in_the_goal_room() {
    let sp = synth::SynthParams {
        nodes: 300,
        videos: 10,
        text_dim: 16,
        video_dim: 12,
        ..Default::default()
    };
    let data = synth::generate(&sp, &mut |_, _| {}).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("g.kg");
    write_kg(&path, &data, &WriteOptions::default()).unwrap();
    let kg = Kg::open(&path).unwrap();
    let q = kg.text_embeddings().unwrap().row(7);
    let sub = coarse(
        &kg,
        &q,
        &CoarseParams {
            search: Search::Exact,
            ..Default::default()
        },
    )
    .unwrap();
    let room = goal_room(&kg, &sub).unwrap().to_owned();
    let goal = goal_nodes(&kg, &sub, &room);
    assert!(!goal.is_empty());
    assert!(
        goal.iter()
            .all(|&id| sub.contains(id) && kg.target_room(id) == room)
    );

    // Standing where a subgraph node with a successor was filmed.
    let vf = kg.video_features().unwrap();
    let here = *sub
        .nodes
        .iter()
        .find(|&&id| !kg.successors(id).is_empty() && !goal.contains(&id))
        .unwrap();
    let res = fine(&kg, &sub, &vf.row(here as usize), 3).unwrap();
    assert_eq!(res.hits[0].id, here);
    assert!(!res.next.is_empty());
    let k = Knowledge::from_fine(&kg, &res, &goal).unwrap();
    assert_eq!(k.n(), res.hits.len());
    assert_eq!(k.next.len(), res.next.len() * kg.video_dim());
    assert_eq!(
        &k.next[..kg.video_dim()],
        vf.row(res.next[0] as usize).as_slice()
    );

    // Forward view: where we are; left view (+90°): the first predicted next event; right: an unrelated one.
    let unrelated = (0..kg.num_nodes() as u32)
        .min_by(|&a, &b| {
            let s = |id: u32| cosine(&vf.row(id as usize), &vf.row(res.next[0] as usize));
            s(a).total_cmp(&s(b))
        })
        .unwrap();
    let half_pi = std::f32::consts::FRAC_PI_2;
    let pano = Panorama {
        features: [
            vf.row(here as usize),
            vf.row(res.next[0] as usize),
            vf.row(unrelated as usize),
        ]
        .concat(),
        headings: vec![0.0, half_pi, -half_pi],
        dim: kg.video_dim(),
    };
    let cands = [
        Candidate {
            heading: -half_pi + 0.2,
            distance: 1.5,
        },
        Candidate {
            heading: half_pi - 0.1,
            distance: 2.0,
        },
    ];
    let base = KnowledgeBaseline::new(BaselineParams {
        view_encoder: kg.metadata()["video_encoder"].clone(),
        view_dim: kg.video_dim(),
        stop_threshold: 0.999,
        stop_any_view: false,
        next_weight: 1.0,
    })
    .unwrap();
    base.check_kg(&kg).unwrap();
    let instr = TokenEmbeddings::new(vec![0.0; 384], 1, 384).unwrap();
    let s = base
        .step(&Step {
            instruction: &instr,
            panorama: &pano,
            knowledge: &k,
            candidates: &cands,
        })
        .unwrap();
    // the left view is the first predicted event itself (cosine 1), plus its cosine to the goal
    let left_goal = goal
        .iter()
        .map(|&g| cosine(&vf.row(res.next[0] as usize), &vf.row(g as usize)))
        .fold(f32::NEG_INFINITY, f32::max);
    assert!((s.candidates[1] - (left_goal + 1.0)).abs() < 1e-4, "{s:?}");
    assert_eq!(s.action(), Action::Candidate(1), "{s:?}");

    // In the goal room: the forward view is a goal event's own feature.
    let mut at_goal = pano.clone();
    at_goal.features[..kg.video_dim()].copy_from_slice(&vf.row(goal[0] as usize));
    let s = base
        .step(&Step {
            instruction: &instr,
            panorama: &at_goal,
            knowledge: &k,
            candidates: &cands,
        })
        .unwrap();
    assert_eq!(s.action(), Action::Stop, "{s:?}");
    assert!(s.stop > STOP_BONUS);

    // The goal seeds: the seeds in the goal room, best first, a subset of the goal-room nodes.
    let seeds = goal_seeds(&kg, &sub, &room);
    assert_eq!(seeds[0], sub.seeds[0].id);
    assert!(seeds.iter().all(|id| goal.contains(id)));
    let want: Vec<u32> = sub
        .seeds
        .iter()
        .map(|h| h.id)
        .filter(|&id| kg.target_room(id) == room)
        .collect();
    assert_eq!(seeds, want);

    // The baseline does not read the instruction: no token embeddings are needed.
    assert!(!base.uses_instruction());
    let s = base
        .step(&Step {
            instruction: &TokenEmbeddings::none(),
            panorama: &at_goal,
            knowledge: &k,
            candidates: &cands,
        })
        .unwrap();
    assert_eq!(s.action(), Action::Stop, "{s:?}");
}
