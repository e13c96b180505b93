//! VLN metrics (Anderson et al. 2018, "On Evaluation of Embodied Navigation Agents"; REVERIE) on
//! geodesic distances over the world's free space for the Leo's footprint ([`crate::grid`]).
//!
//! - **Goal region**: for `{"object": name}` the free cells within [`SUCCESS_RADIUS`] of any object
//!   of that name, in that object's room (a cell behind the wall does not count); for
//!   `{"room": name}` the free cells inside the room.
//! - **success**: the robot stopped in the goal region (object goal: in the object's room and
//!   within 1.0 m of its centre; room goal: inside the polygon).
//! - **oracle success (OSR)**: some pose of the driven path was in the goal region.
//! - **NE**: geodesic distance from the stop pose to the goal region, m (0 on success).
//! - **TL**: length of the driven path, m.
//! - **SPL**: success × l / max(TL, l), l the geodesic distance from the start to the goal region.

use serde::{Deserialize, Serialize};

use crate::grid::{Field, Grid};
use crate::world::{P2, World};

/// Success radius around a goal object, m.
pub const SUCCESS_RADIUS: f64 = 1.0;

/// An episode's goal: `{"object": name}` or `{"room": name}`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase", deny_unknown_fields)]
pub enum Goal {
    /// Any object with this name.
    Object(String),
    /// The room with this name.
    Room(String),
}

/// Errors resolving a goal in a world.
#[derive(Debug, Clone, thiserror::Error, PartialEq)]
pub enum GoalError {
    /// No object of that name.
    #[error("goal.object: world has no object named `{0}`")]
    NoObject(String),
    /// No room of that name.
    #[error("goal.room: world has no room named `{0}`")]
    NoRoom(String),
    /// The region is empty (nowhere the robot fits).
    #[error("goal {0}: no free cell where the robot fits")]
    Empty(String),
}

/// A goal resolved in one world variant: the region and the geodesic field to it.
#[derive(Debug, Clone)]
pub struct GoalSpace {
    /// The goal.
    pub goal: Goal,
    /// Goal objects (indices into `World::objects`) or empty for a room goal.
    pub objects: Vec<usize>,
    /// Goal room for a room goal.
    pub room: Option<usize>,
    /// Free cells of the region.
    pub region: Vec<usize>,
    /// Geodesic distance to the region, m.
    pub field: Field,
}

impl GoalSpace {
    /// Resolve `goal` in `world`.
    pub fn new(world: &World, grid: &Grid, goal: &Goal) -> Result<GoalSpace, GoalError> {
        let (objects, room, region) = match goal {
            Goal::Object(name) => {
                let objs = world.objects_named(name);
                if objs.is_empty() {
                    return Err(GoalError::NoObject(name.clone()));
                }
                let mut region = Vec::new();
                for &o in &objs {
                    region.extend(grid.object_region(world, o, SUCCESS_RADIUS));
                }
                region.sort_unstable();
                region.dedup();
                (objs, None, region)
            }
            Goal::Room(name) => {
                let r = world
                    .room_named(name)
                    .ok_or_else(|| GoalError::NoRoom(name.clone()))?;
                (Vec::new(), Some(r), grid.room_region(r))
            }
        };
        if region.is_empty() {
            return Err(GoalError::Empty(format!("{goal:?}")));
        }
        let field = grid.field(&region);
        Ok(GoalSpace {
            goal: goal.clone(),
            objects,
            room,
            region,
            field,
        })
    }

    /// True when a robot at `p` is at the goal.
    pub fn reached(&self, world: &World, p: P2) -> bool {
        match self.room {
            Some(r) => world.rooms[r].contains(p),
            None => self.objects.iter().any(|&o| {
                let ob = &world.objects[o];
                world.rooms[ob.room].contains(p)
                    && (p[0] - ob.position[0]).hypot(p[1] - ob.position[1]) <= SUCCESS_RADIUS
            }),
        }
    }

    /// Geodesic distance from `p` to the goal, m (0 when reached).
    pub fn distance(&self, world: &World, grid: &Grid, p: P2) -> f64 {
        if self.reached(world, p) {
            0.0
        } else {
            grid.lookup(&self.field, p)
        }
    }
}

/// Metrics of one driven path.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PathMetrics {
    /// Stopped at the goal.
    pub success: bool,
    /// Passed through the goal.
    pub oracle_success: bool,
    /// Success weighted by path length.
    pub spl: f64,
    /// Navigation error, m.
    pub ne_m: f64,
    /// Trajectory length, m.
    pub tl_m: f64,
    /// Geodesic start-to-goal distance, m.
    pub shortest_m: f64,
}

/// Metrics of `path` (true positions in the map frame, start first, stop last).
pub fn evaluate(world: &World, grid: &Grid, goal: &GoalSpace, path: &[P2]) -> PathMetrics {
    let Some((&first, _)) = path.split_first() else {
        return PathMetrics {
            success: false,
            oracle_success: false,
            spl: 0.0,
            ne_m: f64::INFINITY,
            tl_m: 0.0,
            shortest_m: f64::INFINITY,
        };
    };
    let last = path[path.len() - 1];
    let tl: f64 = path
        .windows(2)
        .map(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]))
        .sum();
    let success = goal.reached(world, last);
    let oracle = path.iter().any(|&p| goal.reached(world, p));
    let l = goal.distance(world, grid, first);
    let spl = if success {
        if l <= 0.0 { 1.0 } else { l / tl.max(l) }
    } else {
        0.0
    };
    PathMetrics {
        success,
        oracle_success: oracle,
        spl,
        ne_m: goal.distance(world, grid, last),
        tl_m: tl,
        shortest_m: l,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A 10 × 6 m room with one object, a 0.4 m box centred at (8, 3).
    fn world() -> World {
        World::parse(
            "name: t\nrooms:\n  - name: a\n    polygon: [[0,0],[10,0],[10,6],[0,6]]\nwalls:\n  - {from: [0,0], to: [10,0]}\n  - {from: [10,0], to: [10,6]}\n  - {from: [10,6], to: [0,6]}\n  - {from: [0,6], to: [0,0]}\nobjects:\n  - {name: box, room: a, position: [8, 3], size: [0.4, 0.4]}\n",
            "t.yaml",
        )
        .expect("world")
    }

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn hand_made_paths() {
        let w = world();
        let g = Grid::new(&w);
        let goal = GoalSpace::new(&w, &g, &Goal::Object("box".into())).expect("goal");
        // Shortest path from (2, 3): straight to the 1 m circle at (7, 3): l = 5.0.
        let straight = [[2.0, 3.0], [7.2, 3.0]];
        let m = evaluate(&w, &g, &goal, &straight);
        assert!(m.success && m.oracle_success);
        assert!(close(m.shortest_m, 5.0, 0.06), "{m:?}");
        assert!(close(m.tl_m, 5.2, 1e-12));
        assert!(close(m.spl, 5.0 / 5.2, 0.012), "{m:?}");
        assert_eq!(m.ne_m, 0.0);
        // A detour: 2 + 5.2 + 2 = 9.2 m, SPL = 5 / 9.2.
        let detour = [[2.0, 3.0], [2.0, 5.0], [7.2, 5.0], [7.2, 3.0]];
        let m = evaluate(&w, &g, &goal, &detour);
        assert!(m.success);
        assert!(close(m.tl_m, 9.2, 1e-12));
        assert!(close(m.spl, 5.0 / 9.2, 0.007), "{m:?}");
        // Stopping short: 2 m driven, NE = 3 m, SPL 0.
        let short = [[2.0, 3.0], [4.0, 3.0]];
        let m = evaluate(&w, &g, &goal, &short);
        assert!(!m.success && !m.oracle_success);
        assert!(close(m.ne_m, 3.0, 0.06), "{m:?}");
        assert_eq!(m.spl, 0.0);
        // Passing the goal and leaving it: oracle success only, NE = 2 m.
        let past = [[2.0, 3.0], [7.2, 3.0], [5.0, 3.0]];
        let m = evaluate(&w, &g, &goal, &past);
        assert!(!m.success && m.oracle_success);
        assert!(close(m.ne_m, 2.0, 0.06), "{m:?}");
        assert!(close(m.tl_m, 7.4, 1e-12));
        // Starting in the goal: l = 0, SPL 1 when it stays.
        let m = evaluate(&w, &g, &goal, &[[7.2, 3.0], [7.3, 3.0]]);
        assert!(m.success && m.spl == 1.0 && m.shortest_m == 0.0);
        // A stop just outside 1.0 m fails, just inside succeeds.
        assert!(!goal.reached(&w, [6.99, 3.0]));
        assert!(goal.reached(&w, [7.01, 3.0]));
    }

    #[test]
    fn room_goal_and_unknown_names() {
        let w = World::office();
        let g = Grid::new(&w);
        let goal = GoalSpace::new(&w, &g, &Goal::Room("pantry".into())).expect("goal");
        assert!(goal.reached(&w, [16.0, 2.0]));
        assert!(!goal.reached(&w, [16.0, 6.0]));
        // From the corridor straight above the pantry door (16.5, 5) at (16.5, 6): 1.0 m to the
        // room's edge (y = 5, the wall's centre line).
        let d = goal.distance(&w, &g, [16.5, 6.0]);
        assert!(d > 0.9 && d < 1.1, "{d}");
        assert_eq!(
            GoalSpace::new(&w, &g, &Goal::Room("attic".into())).expect_err("no room"),
            GoalError::NoRoom("attic".into())
        );
        assert!(GoalSpace::new(&w, &g, &Goal::Object("unicorn".into())).is_err());
        // Both sinks count.
        let s = GoalSpace::new(&w, &g, &Goal::Object("sink".into())).expect("sink");
        assert_eq!(s.objects.len(), 2);
    }

    #[test]
    fn goal_json() {
        let g: Goal = serde_json::from_str(r#"{"object": "water dispenser"}"#).expect("json");
        assert_eq!(g, Goal::Object("water dispenser".into()));
        let g: Goal = serde_json::from_str(r#"{"room": "pantry"}"#).expect("json");
        assert_eq!(g, Goal::Room("pantry".into()));
        assert!(serde_json::from_str::<Goal>(r#"{"place": "x"}"#).is_err());
    }
}
