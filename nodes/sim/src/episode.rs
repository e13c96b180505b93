//! Episodes (`.jsonl`, one JSON object a line) and their generator.
//!
//! `{"id": "office_val_unseen_0007", "world": "office", "seed": 1007, "start": [x, y, yaw],
//!   "instruction": "I am thirsty, find the water for me", "goal": {"object": "water dispenser"}}`
//!
//! `seed` selects the world variant ([`World::variant`]; 0 = the file as written) and the sensor
//! noise. Instructions are coarse and REVERIE-style (a need or a place, never a route). Each goal
//! has two disjoint sets of wordings: the `train` split draws from one, `val_unseen` from the
//! other, so a held-out instruction never appears in training.

use std::io::BufRead;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::grid::Grid;
use crate::metrics::{Goal, GoalSpace};
use crate::rng::Rng;
use crate::world::World;

/// One episode.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Episode {
    /// Unique id.
    pub id: String,
    /// World name (or file) it was made for.
    pub world: String,
    /// World variant and noise seed.
    pub seed: u64,
    /// Start pose in the map frame: x m, y m, yaw rad.
    pub start: [f64; 3],
    /// The person's instruction.
    pub instruction: String,
    /// The goal.
    pub goal: Goal,
}

/// Errors reading episodes.
#[derive(Debug, thiserror::Error)]
pub enum EpisodeError {
    /// I/O.
    #[error("{path}: {source}")]
    Io {
        /// File.
        path: String,
        /// Cause.
        #[source]
        source: std::io::Error,
    },
    /// A line is not an episode.
    #[error("{path}:{line}: {message}")]
    Parse {
        /// File.
        path: String,
        /// 1-based line.
        line: usize,
        /// Why.
        message: String,
    },
}

/// Read a `.jsonl` episode file (blank lines and `#` comments skipped); every episode is checked
/// against `world` (goal names, finite start).
pub fn read_jsonl(path: &Path, world: &World) -> Result<Vec<Episode>, EpisodeError> {
    let p = path.display().to_string();
    let f = std::fs::File::open(path).map_err(|source| EpisodeError::Io {
        path: p.clone(),
        source,
    })?;
    let mut out = Vec::new();
    for (i, line) in std::io::BufReader::new(f).lines().enumerate() {
        let line = line.map_err(|source| EpisodeError::Io {
            path: p.clone(),
            source,
        })?;
        let t = line.trim();
        if t.is_empty() || t.starts_with('#') {
            continue;
        }
        let err = |message: String| EpisodeError::Parse {
            path: p.clone(),
            line: i + 1,
            message,
        };
        let e: Episode = serde_json::from_str(t).map_err(|e| err(e.to_string()))?;
        if !e.start.iter().all(|v| v.is_finite()) {
            return Err(err(format!("{}: start {:?} is not finite", e.id, e.start)));
        }
        match &e.goal {
            Goal::Object(n) if world.objects_named(n).is_empty() => {
                return Err(err(format!("{}: goal.object: no object named `{n}`", e.id)));
            }
            Goal::Room(n) if world.room_named(n).is_none() => {
                return Err(err(format!("{}: goal.room: no room named `{n}`", e.id)));
            }
            _ => {}
        }
        out.push(e);
    }
    Ok(out)
}

/// Write episodes as `.jsonl`.
pub fn write_jsonl(path: &Path, episodes: &[Episode]) -> std::io::Result<()> {
    let mut s = String::new();
    for e in episodes {
        s.push_str(&serde_json::to_string(e).map_err(std::io::Error::other)?);
        s.push('\n');
    }
    std::fs::write(path, s)
}

/// A split of the instruction wordings.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Split {
    /// Training wordings.
    Train,
    /// Held-out wordings.
    ValUnseen,
}

impl Split {
    /// `train` or `val_unseen`.
    pub fn as_str(self) -> &'static str {
        match self {
            Split::Train => "train",
            Split::ValUnseen => "val_unseen",
        }
    }
}

/// (goal, train wordings, held-out wordings).
type Wording = (Goal, &'static [&'static str], &'static [&'static str]);

fn obj(n: &str) -> Goal {
    Goal::Object(n.into())
}
fn room(n: &str) -> Goal {
    Goal::Room(n.into())
}

/// The office's goals and their wordings (coarse, REVERIE-style).
pub fn office_wordings() -> Vec<Wording> {
    vec![
        (
            obj("water dispenser"),
            &[
                "I am thirsty, find the water for me",
                "Go and find the water dispenser",
                "Take me to where the drinking water is",
            ],
            &[
                "I need a drink of water",
                "Where can I fill up my water bottle?",
            ],
        ),
        (
            obj("coffee machine"),
            &["I need a coffee", "Find the coffee machine"],
            &[
                "I'm sleepy, get me an espresso",
                "Where can I make a cup of coffee?",
            ],
        ),
        (
            obj("fridge"),
            &["Find the fridge", "I want something cold from the fridge"],
            &["Where do we keep the milk cold?", "Go to the refrigerator"],
        ),
        (
            obj("microwave"),
            &["Heat up my lunch", "Find the microwave"],
            &[
                "My food is cold, warm it up for me",
                "Go to the microwave oven",
            ],
        ),
        (
            obj("sink"),
            &["Find a sink", "I need to rinse my cup"],
            &["Where can I wash my hands?", "Go to the nearest basin"],
        ),
        (
            obj("whiteboard"),
            &[
                "Find the whiteboard",
                "I need to draw a diagram for the team",
            ],
            &[
                "Where can I write on the wall?",
                "Take me to the marker board",
            ],
        ),
        (
            obj("projector screen"),
            &[
                "Find the projector screen",
                "Where will the slides be shown?",
            ],
            &[
                "Go to the screen for the presentation",
                "I want to see the projection",
            ],
        ),
        (
            obj("desk"),
            &["Find a desk", "I need somewhere to work"],
            &[
                "Go to a workstation",
                "Take me to a place where I can put my laptop",
            ],
        ),
        (
            obj("printer"),
            &["Find the printer", "I need to print my report"],
            &[
                "Pick up my printout",
                "Where do the printed pages come out?",
            ],
        ),
        (
            obj("sofa"),
            &["Find the sofa", "I want to sit down and rest"],
            &[
                "Where is the couch?",
                "I'm tired, find me a comfortable seat",
            ],
        ),
        (
            obj("plant"),
            &["Find the plant", "The plant needs watering"],
            &["Go to the potted greenery", "Where is the flower pot?"],
        ),
        (
            obj("hand dryer"),
            &["Find the hand dryer", "My hands are wet"],
            &[
                "I need to dry my hands",
                "Where is the air dryer for hands?",
            ],
        ),
        (
            room("pantry"),
            &["Go to the pantry", "Take me to the kitchen area"],
            &[
                "Head to the kitchenette",
                "I'm hungry, go where the snacks are",
            ],
        ),
        (
            room("meeting room"),
            &["Go to the meeting room", "I have a meeting, take me there"],
            &[
                "Take me to the conference room",
                "Where do we hold our meetings?",
            ],
        ),
        (
            room("open office"),
            &["Go to the open office", "Take me to the team's desks"],
            &[
                "Head to where everyone works",
                "Go to the open-plan workspace",
            ],
        ),
        (
            room("reception"),
            &["Go to the reception", "Take me to the entrance hall"],
            &["Where do visitors wait?", "Head to the front desk area"],
        ),
        (
            room("restroom"),
            &["I need the restroom", "Go to the bathroom"],
            &["Where is the toilet?", "Take me to the washroom"],
        ),
    ]
}

/// Generate `n` episodes of `split` in `world` from `seed`: goals round-robin over the goals
/// the world has, a randomised world variant per episode, a start pose in free space (clearance
/// ≥ 0.6 m) at least 3 m (geodesic) from the goal, a random heading.
pub fn generate(world: &World, n: usize, seed: u64, split: Split) -> Vec<Episode> {
    let goals: Vec<Wording> = office_wordings()
        .into_iter()
        .filter(|(g, _, _)| match g {
            Goal::Object(o) => !world.objects_named(o).is_empty(),
            Goal::Room(r) => world.room_named(r).is_some(),
        })
        .collect();
    let mut rng = Rng::stream(seed, split.as_str());
    let mut out = Vec::with_capacity(n);
    if goals.is_empty() {
        return out;
    }
    let split_base = match split {
        Split::Train => 1_000_000,
        Split::ValUnseen => 2_000_000,
    };
    let mut k = 0u64;
    while out.len() < n && k < 20 * n as u64 + 20 {
        let i = out.len();
        k += 1;
        let (goal, train, held) = &goals[(i + rng.index(goals.len())) % goals.len()];
        let wordings = match split {
            Split::Train => train,
            Split::ValUnseen => held,
        };
        let instruction = wordings[rng.index(wordings.len())].to_string();
        let vseed = split_base + seed.wrapping_mul(100_000) + k;
        let v = world.variant(vseed);
        let grid = Grid::new(&v);
        let Ok(space) = GoalSpace::new(&v, &grid, goal) else {
            continue;
        };
        let candidates: Vec<usize> = (0..grid.width * grid.height)
            .filter(|&c| {
                f64::from(grid.clearance[c]) >= 0.6
                    && space.field[c].is_finite()
                    && space.field[c] >= 3.0
                    && grid.room[c] != u16::MAX
            })
            .collect();
        if candidates.is_empty() {
            continue;
        }
        let c = candidates[rng.index(candidates.len())];
        let p = grid.center(c);
        let yaw = rng.range(-std::f64::consts::PI, std::f64::consts::PI);
        out.push(Episode {
            id: format!("{}_{}_{:04}", world.name, split.as_str(), i),
            world: world.name.clone(),
            seed: vseed,
            start: [round3(p[0]), round3(p[1]), round3(yaw)],
            instruction,
            goal: goal.clone(),
        });
    }
    out
}

fn round3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn splits_have_disjoint_wordings_and_valid_starts() {
        let w = World::office();
        let train = generate(&w, 6, 1, Split::Train);
        let val = generate(&w, 6, 1, Split::ValUnseen);
        assert_eq!(train.len(), 6);
        assert_eq!(val.len(), 6);
        for e in &val {
            assert!(
                !train.iter().any(|t| t.instruction == e.instruction),
                "{}",
                e.instruction
            );
            assert!(
                !office_wordings()
                    .iter()
                    .any(|(_, tr, _)| tr.contains(&e.instruction.as_str())),
                "held-out wording {} is a train wording",
                e.instruction
            );
        }
        for (_, tr, held) in office_wordings() {
            assert!(tr.iter().all(|t| !held.contains(t)));
        }
        // deterministic
        assert_eq!(generate(&w, 2, 1, Split::Train), train[..2].to_vec());
        // starts are free and ≥ 3 m from the goal in their own variant
        for e in train.iter().take(2) {
            let v = w.variant(e.seed);
            let g = Grid::new(&v);
            let c = g.cell([e.start[0], e.start[1]]).expect("on grid");
            assert!(g.free(c));
            let s = GoalSpace::new(&v, &g, &e.goal).expect("goal");
            assert!(g.lookup(&s.field, [e.start[0], e.start[1]]) >= 2.9);
        }
    }

    #[test]
    fn jsonl_round_trip_and_errors() {
        let w = World::office();
        let eps = generate(&w, 3, 2, Split::Train);
        let dir = tempfile::tempdir().expect("tmp");
        let p = dir.path().join("e.jsonl");
        write_jsonl(&p, &eps).expect("write");
        assert_eq!(read_jsonl(&p, &w).expect("read"), eps);
        std::fs::write(
            &p,
            "{\"id\":\"a\",\"world\":\"office\",\"seed\":1,\"start\":[1,6,0],\"instruction\":\"x\",\"goal\":{\"object\":\"water dispenser\"}}\n\n{\"id\":\"b\",\"world\":\"office\",\"seed\":1,\"start\":[1,6,0],\"instruction\":\"x\",\"goal\":{\"object\":\"unicorn\"}}\n",
        )
        .expect("write");
        let e = read_jsonl(&p, &w).expect_err("unknown object");
        assert!(e.to_string().contains(":3: b: goal.object"), "{e}");
    }
}
