//! RRT-Connect (Kuffner & LaValle, 2000), generic over the space it plans in: two trees, one
//! from the start and one from the goal, each in turn extended towards a random sample while the
//! other tries to connect to the new node. Deterministic: the RNG is handed in and the budget is
//! counted in iterations, not seconds. Trees outlive a call, so they can be grown again from a
//! new view (HPIRC grows the same trees from each pose of the search arm). Nearest neighbours
//! come from a k-d tree (`kiddo`) once a tree outgrows a linear scan. Pure: no Bevy.

use kiddo::{KdTree, SquaredEuclidean};
use rand::Rng;

/// Below this many nodes a tree finds nearest neighbours by a linear scan.
const LINEAR_SCAN_BELOW: usize = 64;

/// What the planner needs to know of a space whose states are points of R^D.
pub trait Space<const D: usize> {
    type State: Clone;
    /// The state's coordinates: `distance` is the Euclidean distance between them.
    fn point(&self, s: &Self::State) -> [f64; D];
    /// A random state (HPIRC: uniform in its volume H).
    fn sample(&self, rng: &mut impl Rng) -> Self::State;
    fn distance(&self, a: &Self::State, b: &Self::State) -> f64;
    /// The state `epsilon` from `from` towards `to`, or `to` itself when it is nearer.
    fn steer(&self, from: &Self::State, to: &Self::State, epsilon: f64) -> Self::State;
    fn state_free(&self, s: &Self::State) -> bool;
    /// Whether the straight motion between two free states is free.
    fn motion_free(&self, a: &Self::State, b: &Self::State) -> bool;
}

/// A tree of states, each but the root with its parent, with a k-d tree of their points.
pub struct Tree<S, const D: usize> {
    states: Vec<S>,
    parents: Vec<Option<usize>>,
    index: KdTree<f64, D>,
}

impl<S: Clone, const D: usize> Tree<S, D> {
    pub fn new<P: Space<D, State = S>>(space: &P, root: S) -> Self {
        let mut index = KdTree::new();
        index.add(&space.point(&root), 0);
        Tree { states: vec![root], parents: vec![None], index }
    }

    pub fn len(&self) -> usize {
        self.states.len()
    }

    pub fn is_empty(&self) -> bool {
        self.states.is_empty()
    }

    pub fn states(&self) -> &[S] {
        &self.states
    }

    /// Each node's parent (`None` for the root): the tree's edges, to draw or to re-check.
    pub fn parents(&self) -> &[Option<usize>] {
        &self.parents
    }

    /// Another root: a tree with several roots is a forest, grown as one (HPIRC roots τa at
    /// every node of C). Returns its index.
    pub fn add_root<P: Space<D, State = S>>(&mut self, space: &P, root: S) -> usize {
        self.push(space, root, None)
    }

    fn add<P: Space<D, State = S>>(&mut self, space: &P, state: S, parent: usize) -> usize {
        self.push(space, state, Some(parent))
    }

    fn push<P: Space<D, State = S>>(&mut self, space: &P, state: S, parent: Option<usize>) -> usize {
        self.index.add(&space.point(&state), self.states.len() as u64);
        self.states.push(state);
        self.parents.push(parent);
        self.states.len() - 1
    }

    /// The node nearest `q` (by a linear scan, ties to the older node, while the tree is small).
    fn nearest<P: Space<D, State = S>>(&self, space: &P, q: &S) -> usize {
        if self.states.len() >= LINEAR_SCAN_BELOW {
            return self.index.nearest_one::<SquaredEuclidean>(&space.point(q)).item as usize;
        }
        let mut best = (0, f64::INFINITY);
        for (i, s) in self.states.iter().enumerate() {
            let d = space.distance(s, q);
            if d < best.1 {
                best = (i, d);
            }
        }
        best.0
    }

    /// The indices of the nodes from `i` up to its root.
    pub fn to_root(&self, mut i: usize) -> Vec<usize> {
        let mut path = vec![i];
        while let Some(p) = self.parents[i] {
            path.push(p);
            i = p;
        }
        path
    }
}

/// The outcome of one EXTEND.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Extend {
    Trapped,
    Advanced(usize),
    Reached(usize),
}

/// EXTEND: one step of at most `epsilon` from the node nearest `q` towards it, if that motion is free.
fn extend<const D: usize, P: Space<D>>(space: &P, tree: &mut Tree<P::State, D>, q: &P::State, epsilon: f64) -> Extend {
    let near = tree.nearest(space, q);
    let new = space.steer(&tree.states[near], q, epsilon);
    if !space.state_free(&new) || !space.motion_free(&tree.states[near], &new) {
        return Extend::Trapped;
    }
    let reached = space.distance(&new, q) <= 1e-12;
    let i = tree.add(space, new, near);
    if reached { Extend::Reached(i) } else { Extend::Advanced(i) }
}

/// CONNECT: EXTEND towards `q` until it is reached or the way is blocked.
fn connect<const D: usize, P: Space<D>>(space: &P, tree: &mut Tree<P::State, D>, q: &P::State, epsilon: f64) -> Extend {
    loop {
        match extend(space, tree, q, epsilon) {
            Extend::Advanced(_) => continue,
            other => return other,
        }
    }
}

/// RRT-Connect's parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Step length ε.
    pub epsilon: f64,
    /// Iterations (one sample each) before giving up: HPIRC's K per pose.
    pub max_iterations: usize,
}

/// Why no path was found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Failure {
    StartNotFree,
    GoalNotFree,
    /// The budget ran out with the trees apart.
    BudgetExhausted { iterations: usize },
}

/// A path from the start tree's root to the goal tree's root, every step a free motion, and the
/// iterations it took.
#[derive(Clone, Debug, PartialEq)]
pub struct Solution<S> {
    pub path: Vec<S>,
    pub iterations: usize,
}

/// Grows `start` (rooted at the start) and `goal` (rooted at the goal) towards each other until
/// they connect or `params.max_iterations` samples are spent. The trees keep what they grew
/// either way, so a later call goes on from there.
pub fn rrt_connect<const D: usize, P: Space<D>>(space: &P, start: &mut Tree<P::State, D>, goal: &mut Tree<P::State, D>, params: Params, rng: &mut impl Rng) -> Result<Solution<P::State>, Failure> {
    if !space.state_free(&start.states[0]) {
        return Err(Failure::StartNotFree);
    }
    if !space.state_free(&goal.states[0]) {
        return Err(Failure::GoalNotFree);
    }
    match grow(space, start, goal, params, rng) {
        Some(meeting) => Ok(Solution { path: meeting.path(start, goal), iterations: meeting.iterations }),
        None => Err(Failure::BudgetExhausted { iterations: params.max_iterations }),
    }
}

/// Where two trees met: node `start_node` of the start tree coincides with node `goal_node` of
/// the goal tree, after `iterations` samples.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Meeting {
    pub start_node: usize,
    pub goal_node: usize,
    pub iterations: usize,
}

impl Meeting {
    /// The node indices from a root of `start` to the meeting point, then on to a root of `goal`
    /// (the meeting point once, as a node of `start`).
    pub fn nodes<S: Clone, const D: usize>(&self, start: &Tree<S, D>, goal: &Tree<S, D>) -> (Vec<usize>, Vec<usize>) {
        let mut from_start = start.to_root(self.start_node);
        from_start.reverse();
        (from_start, goal.to_root(self.goal_node).into_iter().skip(1).collect())
    }

    /// The states from a root of `start` through the meeting point to a root of `goal`.
    pub fn path<S: Clone, const D: usize>(&self, start: &Tree<S, D>, goal: &Tree<S, D>) -> Vec<S> {
        let (a, b) = self.nodes(start, goal);
        a.iter().map(|&i| start.states[i].clone()).chain(b.iter().map(|&j| goal.states[j].clone())).collect()
    }
}

/// RRT-Connect's loop without the checks of the roots: grows two kept trees (or forests) towards
/// each other for at most `params.max_iterations` samples, in whatever space they are grown in
/// now. HPIRC calls it once per view, each view a new space, on the same trees.
pub fn grow<const D: usize, P: Space<D>>(space: &P, start: &mut Tree<P::State, D>, goal: &mut Tree<P::State, D>, params: Params, rng: &mut impl Rng) -> Option<Meeting> {
    // Trees already touching (a previous call's, or start and goal in sight of each other).
    let s0 = start.states[start.len() - 1].clone();
    if let Extend::Reached(j) = connect(space, goal, &s0, params.epsilon) {
        return Some(Meeting { start_node: start.len() - 1, goal_node: j, iterations: 0 });
    }
    for k in 1..=params.max_iterations {
        // Alternate which tree extends, as the algorithm swaps them each iteration.
        let from_start = k % 2 == 1;
        let (a, b) = if from_start { (&mut *start, &mut *goal) } else { (&mut *goal, &mut *start) };
        let q = space.sample(rng);
        let new = match extend(space, a, &q, params.epsilon) {
            Extend::Trapped => continue,
            Extend::Advanced(i) | Extend::Reached(i) => i,
        };
        let q_new = a.states[new].clone();
        if let Extend::Reached(j) = connect(space, b, &q_new, params.epsilon) {
            let (start_node, goal_node) = if from_start { (new, j) } else { (j, new) };
            return Some(Meeting { start_node, goal_node, iterations: k });
        }
    }
    None
}

/// Shortcutting: `attempts` times, picks two states of the path at random and, where the
/// straight motion between them is free, drops those between.
pub fn shortcut<const D: usize, P: Space<D>>(space: &P, path: &mut Vec<P::State>, attempts: usize, rng: &mut impl Rng) {
    for _ in 0..attempts {
        if path.len() < 3 {
            return;
        }
        let i = rng.random_range(0..path.len() - 2);
        let j = rng.random_range(i + 2..path.len());
        if space.motion_free(&path[i], &path[j]) {
            path.drain(i + 1..j);
        }
    }
}

/// Analytic worlds for testing and benchmarking planners: points in the unit cube among balls
/// and boxes, with an exact segment test to check what a planner returns.
pub mod analytic {
    use super::Space;
    use glam::DVec3;
    use rand::Rng;

    /// Balls (centre, radius) and boxes (min, max) in the unit cube. A motion is free when its
    /// points `check_step` apart are; with `check_step` 0 only its end is checked (as the `rrt`
    /// crate does).
    pub struct BallsAndBoxes {
        pub balls: Vec<(DVec3, f64)>,
        pub boxes: Vec<(DVec3, DVec3)>,
        pub check_step: f64,
    }

    impl BallsAndBoxes {
        fn inside(&self, p: DVec3) -> bool {
            self.balls.iter().any(|(c, r)| p.distance(*c) < *r) || self.boxes.iter().any(|(lo, hi)| p.cmpgt(*lo).all() && p.cmplt(*hi).all())
        }

        /// A wall across the cube at x = 0.5 with a square window of side `window` (centred at
        /// y = z = 0.675), and a ball in front of it.
        pub fn wall_with_window(window: f64, check_step: f64) -> Self {
            let (t, lo, hi) = (0.02, 0.675 - window / 2.0, 0.675 + window / 2.0);
            BallsAndBoxes {
                balls: vec![(DVec3::new(0.3, 0.5, 0.5), 0.15)],
                boxes: vec![
                    (DVec3::new(0.5 - t, 0.0, 0.0), DVec3::new(0.5 + t, 1.0, lo)),
                    (DVec3::new(0.5 - t, 0.0, hi), DVec3::new(0.5 + t, 1.0, 1.0)),
                    (DVec3::new(0.5 - t, 0.0, lo), DVec3::new(0.5 + t, lo, hi)),
                    (DVec3::new(0.5 - t, hi, lo), DVec3::new(0.5 + t, 1.0, hi)),
                ],
                check_step,
            }
        }

        /// The exact test: the segment misses every ball (by its closest point) and every box
        /// (slab clipping), to within `tolerance` (how deep a sampled check may cut a corner).
        pub fn segment_clear(&self, a: DVec3, b: DVec3, tolerance: f64) -> bool {
            let balls = self.balls.iter().all(|(c, r)| {
                let ab = b - a;
                let t = ((*c - a).dot(ab) / ab.length_squared().max(1e-18)).clamp(0.0, 1.0);
                (a + ab * t).distance(*c) >= r - tolerance
            });
            let boxes = self.boxes.iter().all(|(lo, hi)| {
                let (lo, hi) = (*lo + DVec3::splat(tolerance), *hi - DVec3::splat(tolerance));
                let d = b - a;
                let (mut t0, mut t1) = (0.0f64, 1.0f64);
                for k in 0..3 {
                    if d[k].abs() < 1e-15 {
                        if a[k] <= lo[k] || a[k] >= hi[k] {
                            return true;
                        }
                    } else {
                        let (mut u, mut v) = ((lo[k] - a[k]) / d[k], (hi[k] - a[k]) / d[k]);
                        if u > v {
                            std::mem::swap(&mut u, &mut v);
                        }
                        t0 = t0.max(u);
                        t1 = t1.min(v);
                    }
                }
                t0 >= t1
            });
            balls && boxes
        }
    }

    impl Space<3> for BallsAndBoxes {
        type State = DVec3;
        fn point(&self, s: &DVec3) -> [f64; 3] {
            s.to_array()
        }
        fn sample(&self, rng: &mut impl Rng) -> DVec3 {
            DVec3::new(rng.random(), rng.random(), rng.random())
        }
        fn distance(&self, a: &DVec3, b: &DVec3) -> f64 {
            a.distance(*b)
        }
        fn steer(&self, from: &DVec3, to: &DVec3, epsilon: f64) -> DVec3 {
            let d = *to - *from;
            if d.length() <= epsilon { *to } else { *from + d.normalize() * epsilon }
        }
        fn state_free(&self, s: &DVec3) -> bool {
            s.cmpge(DVec3::ZERO).all() && s.cmple(DVec3::ONE).all() && !self.inside(*s)
        }
        fn motion_free(&self, a: &DVec3, b: &DVec3) -> bool {
            if self.check_step <= 0.0 {
                return self.state_free(b);
            }
            let n = (a.distance(*b) / self.check_step).ceil().max(1.0) as usize;
            (0..=n).all(|i| self.state_free(&a.lerp(*b, i as f64 / n as f64)))
        }
    }
}

#[cfg(test)]
mod tests {
    use super::analytic::BallsAndBoxes;
    use super::*;
    use glam::DVec3;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    /// Motions are checked at points 2 mm apart; the exact check allows what that can miss.
    const CHECK_STEP: f64 = 0.002;
    const TOLERANCE: f64 = 1e-4;

    fn wall_with_window() -> BallsAndBoxes {
        BallsAndBoxes::wall_with_window(0.15, CHECK_STEP)
    }

    fn segment_clear(w: &BallsAndBoxes, a: DVec3, b: DVec3) -> bool {
        w.segment_clear(a, b, TOLERANCE)
    }

    const START: DVec3 = DVec3::new(0.1, 0.1, 0.1);
    const GOAL: DVec3 = DVec3::new(0.9, 0.9, 0.9);
    const PARAMS: Params = Params { epsilon: 0.05, max_iterations: 5000 };

    fn solve(w: &BallsAndBoxes, seed: u64, params: Params) -> (Result<Solution<DVec3>, Failure>, Tree<DVec3, 3>, Tree<DVec3, 3>) {
        let (mut a, mut b) = (Tree::new(w, START), Tree::new(w, GOAL));
        let result = rrt_connect(w, &mut a, &mut b, params, &mut ChaCha8Rng::seed_from_u64(seed));
        (result, a, b)
    }

    #[test]
    fn a_path_is_found_through_the_window_and_every_edge_is_clear() {
        let w = wall_with_window();
        assert!(!segment_clear(&w, START, GOAL), "the wall stands between start and goal");
        for seed in 0..10 {
            let (result, a, b) = solve(&w, seed, PARAMS);
            let mut path = result.unwrap_or_else(|e| panic!("seed {seed}: {e:?}")).path;
            assert_eq!(path.first(), Some(&START));
            assert_eq!(path.last(), Some(&GOAL));
            for edge in path.windows(2) {
                assert!(segment_clear(&w, edge[0], edge[1]), "seed {seed}: {edge:?} cuts an obstacle");
                assert!(edge[0].distance(edge[1]) <= PARAMS.epsilon + 1e-12);
            }
            // Every edge of both trees is clear too.
            for tree in [&a, &b] {
                for (i, p) in tree.parents().iter().enumerate() {
                    if let Some(p) = p {
                        assert!(segment_clear(&w, tree.states()[i], tree.states()[*p]));
                    }
                }
            }
            // Shortcutting keeps the ends and clear edges, and does not lengthen the path.
            let length = |p: &[DVec3]| p.windows(2).map(|e| e[0].distance(e[1])).sum::<f64>();
            let before = length(&path);
            shortcut(&w, &mut path, 200, &mut ChaCha8Rng::seed_from_u64(seed));
            assert!(length(&path) <= before + 1e-12);
            assert_eq!((path.first(), path.last()), (Some(&START), Some(&GOAL)));
            assert!(path.windows(2).all(|e| segment_clear(&w, e[0], e[1])));
        }
    }

    #[test]
    fn a_sealed_off_goal_fails_within_its_budget() {
        // The goal inside a closed box shell.
        let (c, outer, inner) = (GOAL - DVec3::splat(0.05), 0.12, 0.09);
        let shell = |axis: usize, side: f64| {
            let mut lo = c - DVec3::splat(outer);
            let mut hi = c + DVec3::splat(outer);
            if side < 0.0 { hi[axis] = c[axis] - inner } else { lo[axis] = c[axis] + inner }
            (lo, hi)
        };
        let w = BallsAndBoxes { balls: vec![], boxes: (0..3).flat_map(|k| [shell(k, -1.0), shell(k, 1.0)]).collect(), check_step: CHECK_STEP };
        assert!(w.state_free(&GOAL));
        let params = Params { epsilon: 0.05, max_iterations: 800 };
        let (result, a, b) = solve(&w, 3, params);
        assert_eq!(result, Err(Failure::BudgetExhausted { iterations: 800 }));
        // The goal's tree stayed inside its shell.
        assert!(b.states().iter().all(|p| (*p - c).abs().max_element() < inner));
        assert!(a.len() > 100, "the start's tree grew meanwhile: {}", a.len());
    }

    #[test]
    fn the_same_seed_gives_the_same_path() {
        let w = wall_with_window();
        assert_eq!(solve(&w, 7, PARAMS).0, solve(&w, 7, PARAMS).0);
        assert_ne!(solve(&w, 7, PARAMS).0, solve(&w, 8, PARAMS).0);
    }

    #[test]
    fn trees_kept_from_a_failed_call_grow_on_in_the_next() {
        let w = wall_with_window();
        let (mut a, mut b) = (Tree::new(&w, START), Tree::new(&w, GOAL));
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let first = rrt_connect(&w, &mut a, &mut b, Params { epsilon: 0.05, max_iterations: 10 }, &mut rng);
        assert_eq!(first, Err(Failure::BudgetExhausted { iterations: 10 }));
        let grown = (a.states().to_vec(), b.states().to_vec());
        let second = rrt_connect(&w, &mut a, &mut b, PARAMS, &mut rng).unwrap();
        // The trees the first call grew are kept as they were, and the second grows on from them.
        assert!(a.states().starts_with(&grown.0) && b.states().starts_with(&grown.1));
        assert!(a.len() + b.len() > grown.0.len() + grown.1.len());
        assert_eq!((second.path.first(), second.path.last()), (Some(&START), Some(&GOAL)));
    }

    #[test]
    fn a_large_trees_nearest_node_is_the_nearest() {
        let w = wall_with_window();
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut tree = Tree::new(&w, START);
        for i in 0..500 {
            let p = w.sample(&mut rng);
            tree.add(&w, p, i / 2);
        }
        for _ in 0..200 {
            let q = w.sample(&mut rng);
            let best = tree.states().iter().map(|s| s.distance(q)).fold(f64::INFINITY, f64::min);
            assert!((tree.states()[tree.nearest(&w, &q)].distance(q) - best).abs() < 1e-12);
        }
    }

    #[test]
    fn blocked_ends_are_refused() {
        let w = wall_with_window();
        let (mut a, mut b) = (Tree::new(&w, DVec3::new(0.3, 0.5, 0.5)), Tree::new(&w, GOAL));
        assert_eq!(rrt_connect(&w, &mut a, &mut b, PARAMS, &mut ChaCha8Rng::seed_from_u64(0)), Err(Failure::StartNotFree));
        let (mut a, mut b) = (Tree::new(&w, START), Tree::new(&w, DVec3::new(0.5, 0.1, 0.1)));
        assert_eq!(rrt_connect(&w, &mut a, &mut b, PARAMS, &mut ChaCha8Rng::seed_from_u64(0)), Err(Failure::GoalNotFree));
    }
}
