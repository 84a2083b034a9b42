//! The guard's collision scene: every link's solids, the table, the obstacles, and which link pairs
//! are checked against each other; answers "is any pair closer than the margin?" for one set of
//! link poses.
//!
//! Per query, bodies are first compared by AABBs loosened by the margin and only overlapping ones
//! go to parry3d's exact distance, which keeps a full check of a 7-DoF arm against ten obstacles at
//! a few microseconds per pose.

use nalgebra::Isometry3;
use parry3d::bounding_volume::{Aabb, BoundingVolume};
use parry3d::math::Pose;
use parry3d::query;
use parry3d::shape::{HalfSpace, SharedShape};

use skil_kinematics::RobotModel;
use skil_kinematics::convert_glam::isometry_to_pose;

use super::config::Obstacle;

/// One solid of a link, ready for parry.
#[derive(Clone)]
struct Solid {
    shape: SharedShape,
    /// Link frame → parry shape frame (URDF origin, then parry's axis convention).
    local: Isometry3<f64>,
}

/// The solids of one link.
#[derive(Clone)]
struct Body {
    link: usize,
    solids: Vec<Solid>,
    /// Checked against the table (false for links that touch it in the zero pose, e.g. the base).
    vs_table: bool,
}

/// One obstacle, placed.
#[derive(Clone)]
struct Placed {
    shape: SharedShape,
    pose: Pose,
    aabb: Aabb,
    label: String,
}

/// One checked pair of the scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PairKey {
    /// A link (body index) and the table.
    Table(usize),
    /// A link (body index) and an obstacle (index into the config's list).
    Obstacle(usize, usize),
    /// Two links (body indices).
    Links(usize, usize),
}

/// What came closer than the margin.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    /// e.g. ``link `panda_hand` and obstacle #2 (box)``.
    pub what: String,
    /// Their distance, metres (0 when they overlap).
    pub distance: f64,
}

/// The robot's solids and the static scene.
#[derive(Clone)]
pub struct CollisionWorld {
    bodies: Vec<Body>,
    obstacles: Vec<Placed>,
    table: Option<f32>,
    /// Body index pairs checked against each other.
    self_pairs: Vec<(usize, usize)>,
    margin: f32,
    link_names: Vec<String>,
    /// Scratch: world pose and AABB of every solid, per body; and each body's AABB.
    solid_poses: Vec<Vec<(Pose, Aabb)>>,
    body_aabbs: Vec<Aabb>,
}

impl std::fmt::Debug for CollisionWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("CollisionWorld")
            .field("bodies", &self.bodies.len())
            .field("obstacles", &self.obstacles.len())
            .field("table", &self.table)
            .field("self_pairs", &self.self_pairs.len())
            .field("margin", &self.margin)
            .finish()
    }
}

/// Links joined by fixed joints move as one rigid group; returns the group of each link.
fn rigid_groups(model: &RobotModel) -> Vec<usize> {
    let tree = model.tree();
    // Parents come before children only in well-ordered URDFs, so resolve each link by walking up.
    (0..tree.links.len())
        .map(|link| {
            let mut top = link;
            while let Some(j) = tree.links[top].parent_joint {
                if tree.joints[j].kind.is_movable() {
                    break;
                }
                top = tree.joints[j].parent;
            }
            top
        })
        .collect()
}

/// The group directly above `group` across one movable joint.
fn parent_group(model: &RobotModel, groups: &[usize], group: usize) -> Option<usize> {
    let tree = model.tree();
    tree.links[group]
        .parent_joint
        .map(|j| groups[tree.joints[j].parent])
}

impl CollisionWorld {
    /// Builds the scene for `model`. Pairs of links that are adjacent (one movable joint apart,
    /// counting links on fixed joints as one body) or that are within `margin` of each other in
    /// the zero configuration (clamped into the limits) are never checked; nor are the base and
    /// the links next to it when they are within `margin` of the table there.
    pub fn new(
        model: &RobotModel,
        obstacles: &[Obstacle],
        table_height: Option<f64>,
        margin: f64,
    ) -> Self {
        Self::of_links(model, obstacles, table_height, margin, |_| true)
    }

    /// [`Self::new`] with only the links for which `keep(link index)` holds (e.g. the hand of an
    /// arm whose other links are not known: [`super::SafetyConfig::joints_fitted`]).
    pub fn of_links(
        model: &RobotModel,
        obstacles: &[Obstacle],
        table_height: Option<f64>,
        margin: f64,
        keep: impl Fn(usize) -> bool,
    ) -> Self {
        let bodies: Vec<Body> = model
            .links()
            .iter()
            .enumerate()
            .filter(|(i, l)| !l.collisions.is_empty() && keep(*i))
            .map(|(i, l)| Body {
                link: i,
                solids: l
                    .collisions
                    .iter()
                    .map(|c| Solid {
                        shape: c.primitive.to_parry(),
                        local: c.origin * c.primitive.parry_offset(),
                    })
                    .collect(),
                vs_table: true,
            })
            .collect();
        let placed = obstacles
            .iter()
            .enumerate()
            .map(|(i, o)| {
                let (solid, pose) = super::config::obstacle_solid(o);
                let shape = solid.to_parry();
                let pose = isometry_to_pose(&(pose * solid.parry_offset()));
                let aabb = shape.compute_aabb(&pose);
                Placed {
                    shape,
                    pose,
                    aabb,
                    label: format!("obstacle #{} ({})", i + 1, o.kind()),
                }
            })
            .collect();
        let solid_poses = bodies
            .iter()
            .map(|b| vec![(Pose::IDENTITY, Aabb::new_invalid()); b.solids.len()])
            .collect();
        let n = bodies.len();
        let mut world = Self {
            bodies,
            obstacles: placed,
            table: table_height.map(|t| t as f32),
            self_pairs: Vec::new(),
            margin: margin as f32,
            link_names: model.links().iter().map(|l| l.name.clone()).collect(),
            solid_poses,
            body_aabbs: vec![Aabb::new_invalid(); n],
        };
        world.exclude_resting_contacts(model);
        world
    }

    fn exclude_resting_contacts(&mut self, model: &RobotModel) {
        let groups = rigid_groups(model);
        let zero = model.zero_configuration();
        let Ok(poses) = model.link_poses(&zero) else {
            return;
        };
        self.place(&poses);
        // The table is a body attached to the base: like any adjacent pair, links next to it (the
        // base's rigid group and the links one joint above it) are excluded when they touch it in
        // the zero pose. Links further out are always checked, even if the zero pose puts them on
        // the table (an arm whose zero pose folds down into it).
        let root_group = groups[model.tree().root];
        for b in 0..self.bodies.len() {
            let g = groups[self.bodies[b].link];
            let next_to_base =
                g == root_group || parent_group(model, &groups, g) == Some(root_group);
            let touching = self.table_distance(b).is_some_and(|d| d <= self.margin);
            self.bodies[b].vs_table = !(next_to_base && touching);
        }
        let n = self.bodies.len();
        for a in 0..n {
            for b in a + 1..n {
                let (ga, gb) = (groups[self.bodies[a].link], groups[self.bodies[b].link]);
                let adjacent = ga == gb
                    || parent_group(model, &groups, ga) == Some(gb)
                    || parent_group(model, &groups, gb) == Some(ga);
                if adjacent {
                    continue;
                }
                if self.body_distance(a, b).is_none_or(|d| d > self.margin) {
                    self.self_pairs.push((a, b));
                }
            }
        }
    }

    /// The same scene and checked pairs with another distance threshold (pairs excluded for
    /// touching in the zero pose stay excluded).
    pub fn with_margin(&self, margin: f64) -> Self {
        Self {
            margin: margin as f32,
            ..self.clone()
        }
    }

    /// Stops checking links `a` and `b` (link indices) against each other.
    pub fn allow_contact(&mut self, a: usize, b: usize) {
        let bodies = &self.bodies;
        self.self_pairs.retain(|&(x, y)| {
            let (lx, ly) = (bodies[x].link, bodies[y].link);
            !((lx == a && ly == b) || (lx == b && ly == a))
        });
    }

    /// Link-name pairs that are checked against each other.
    pub fn checked_pairs(&self) -> Vec<(String, String)> {
        self.self_pairs
            .iter()
            .map(|&(a, b)| {
                (
                    self.link_names[self.bodies[a].link].clone(),
                    self.link_names[self.bodies[b].link].clone(),
                )
            })
            .collect()
    }

    /// Links checked against the table.
    pub fn table_links(&self) -> Vec<String> {
        self.bodies
            .iter()
            .filter(|b| b.vs_table)
            .map(|b| self.link_names[b.link].clone())
            .collect()
    }

    /// Places every solid for link poses `poses` (indexed by link).
    fn place(&mut self, poses: &[Isometry3<f64>]) {
        for (b, body) in self.bodies.iter().enumerate() {
            let mut aabb = Aabb::new_invalid();
            for (s, solid) in body.solids.iter().enumerate() {
                let pose = isometry_to_pose(&(poses[body.link] * solid.local));
                let a = solid.shape.compute_aabb(&pose);
                aabb.merge(&a);
                self.solid_poses[b][s] = (pose, a);
            }
            self.body_aabbs[b] = aabb;
        }
    }

    /// Smallest distance of body `b` to the table when it is within the margin of it.
    fn table_distance(&self, b: usize) -> Option<f32> {
        let table = self.table?;
        if self.body_aabbs[b].mins.z - table > self.margin {
            return None;
        }
        let plane = HalfSpace::new(parry3d::math::Vector::Z);
        let plane_pose = Pose::translation(0.0, 0.0, table);
        let mut best: Option<f32> = None;
        for (s, solid) in self.bodies[b].solids.iter().enumerate() {
            let (pose, aabb) = &self.solid_poses[b][s];
            if aabb.mins.z - table > self.margin {
                continue;
            }
            // A query parry does not support counts as contact, so an unknown answer is unsafe.
            let d = query::distance(pose, &*solid.shape, &plane_pose, &plane)
                .map_or(0.0, |r| r.distance);
            best = Some(best.map_or(d, |x: f32| x.min(d)));
        }
        best
    }

    /// Smallest distance between bodies `a` and `b` when their AABBs come within the margin.
    fn body_distance(&self, a: usize, b: usize) -> Option<f32> {
        let m = self.margin;
        if !self.body_aabbs[a]
            .loosened(m)
            .intersects(&self.body_aabbs[b])
        {
            return None;
        }
        let mut best: Option<f32> = None;
        for (sa, solid_a) in self.bodies[a].solids.iter().enumerate() {
            let (pa, aa) = &self.solid_poses[a][sa];
            let aa = aa.loosened(m);
            for (sb, solid_b) in self.bodies[b].solids.iter().enumerate() {
                let (pb, ab) = &self.solid_poses[b][sb];
                if !aa.intersects(ab) {
                    continue;
                }
                let d = query::distance(pa, &*solid_a.shape, pb, &*solid_b.shape)
                    .map_or(0.0, |r| r.distance);
                best = Some(best.map_or(d, |x: f32| x.min(d)));
            }
        }
        best
    }

    /// Smallest distance between body `b` and obstacle `o` when within the margin.
    fn obstacle_distance(&self, b: usize, o: usize) -> Option<f32> {
        let m = self.margin;
        let obstacle = &self.obstacles[o];
        if !self.body_aabbs[b].loosened(m).intersects(&obstacle.aabb) {
            return None;
        }
        let mut best: Option<f32> = None;
        for (s, solid) in self.bodies[b].solids.iter().enumerate() {
            let (pose, aabb) = &self.solid_poses[b][s];
            if !aabb.loosened(m).intersects(&obstacle.aabb) {
                continue;
            }
            let d = query::distance(pose, &*solid.shape, &obstacle.pose, &*obstacle.shape)
                .map_or(0.0, |r| r.distance);
            best = Some(best.map_or(d, |x: f32| x.min(d)));
        }
        best
    }

    /// The distance of pair `key` when it is within the margin (after [`Self::place`]).
    fn pair_distance(&self, key: PairKey) -> Option<f32> {
        match key {
            PairKey::Table(b) => self.table_distance(b),
            PairKey::Obstacle(b, o) => self.obstacle_distance(b, o),
            PairKey::Links(a, b) => self.body_distance(a, b),
        }
    }

    /// Every checked pair, table first, then obstacles, then link pairs.
    fn pairs(&self) -> impl Iterator<Item = PairKey> + '_ {
        let n_obstacles = self.obstacles.len();
        let table = (0..self.bodies.len())
            .filter(|&b| self.table.is_some() && self.bodies[b].vs_table)
            .map(PairKey::Table);
        let obstacles = (0..self.bodies.len())
            .flat_map(move |b| (0..n_obstacles).map(move |o| PairKey::Obstacle(b, o)));
        let links = self.self_pairs.iter().map(|&(a, b)| PairKey::Links(a, b));
        table.chain(obstacles).chain(links)
    }

    /// What pair `key` is, for messages.
    pub fn describe(&self, key: PairKey) -> String {
        let link = |b: usize| &self.link_names[self.bodies[b].link];
        match key {
            PairKey::Table(b) => format!("link `{}` and the table", link(b)),
            PairKey::Obstacle(b, o) => {
                format!("link `{}` and {}", link(b), self.obstacles[o].label)
            }
            PairKey::Links(a, b) => format!("links `{}` and `{}`", link(a), link(b)),
        }
    }

    /// Every pair closer than the margin for `poses`, with its distance.
    pub fn within_margin(&mut self, poses: &[Isometry3<f64>]) -> Vec<(PairKey, f32)> {
        self.place(poses);
        let m = self.margin;
        self.pairs()
            .filter_map(|k| self.pair_distance(k).filter(|d| *d <= m).map(|d| (k, d)))
            .collect()
    }

    /// The first pair closer than the margin for link poses `poses`, if any.
    pub fn first_violation(&mut self, poses: &[Isometry3<f64>]) -> Option<Violation> {
        self.first_violation_except(poses, &[])
    }

    /// [`Self::first_violation`], except that a pair listed in `tolerated` (already within the
    /// margin where a motion starts, with its distance there) may stay within the margin as long
    /// as it comes no closer than that: so a robot resting near the table can move away.
    pub fn first_violation_except(
        &mut self,
        poses: &[Isometry3<f64>],
        tolerated: &[(PairKey, f32)],
    ) -> Option<Violation> {
        self.place(poses);
        let m = self.margin;
        // f32 rounding of poses moves distances by a few micrometres between two evaluations of
        // the same configuration; do not count that as approaching.
        const NOISE: f32 = 1e-5;
        self.pairs().find_map(|k| {
            let d = self.pair_distance(k)?;
            if d > m {
                return None;
            }
            let allowed = tolerated
                .iter()
                .any(|(t, d0)| *t == k && d > 0.0 && d >= d0 - NOISE);
            (!allowed).then(|| Violation {
                what: self.describe(k),
                distance: f64::from(d),
            })
        })
    }

    /// Whether any checked pair overlaps (distance 0, no margin) for `poses`: the independent test
    /// of the property tests, which sample densely and ask only for contact.
    pub fn any_contact(&mut self, poses: &[Isometry3<f64>]) -> bool {
        self.place(poses);
        let contact =
            |solid: &SharedShape, p: &Pose, other: &dyn parry3d::shape::Shape, q: &Pose| {
                query::intersection_test(p, &**solid, q, other).map_or(true, |r| r.intersecting)
            };
        let plane = HalfSpace::new(parry3d::math::Vector::Z);
        for (b, body) in self.bodies.iter().enumerate() {
            for (s, solid) in body.solids.iter().enumerate() {
                let (pose, aabb) = &self.solid_poses[b][s];
                if let Some(t) = self.table
                    && body.vs_table
                    && aabb.mins.z <= t
                    && contact(&solid.shape, pose, &plane, &Pose::translation(0.0, 0.0, t))
                {
                    return true;
                }
                for o in &self.obstacles {
                    if aabb.intersects(&o.aabb) && contact(&solid.shape, pose, &*o.shape, &o.pose) {
                        return true;
                    }
                }
            }
        }
        for &(a, b) in &self.self_pairs {
            for (sa, solid_a) in self.bodies[a].solids.iter().enumerate() {
                let (pa, aa) = &self.solid_poses[a][sa];
                for (sb, solid_b) in self.bodies[b].solids.iter().enumerate() {
                    let (pb, ab) = &self.solid_poses[b][sb];
                    if aa.intersects(ab) && contact(&solid_a.shape, pa, &*solid_b.shape, pb) {
                        return true;
                    }
                }
            }
        }
        false
    }

    /// The smallest distance over every checked pair (table, obstacles, link pairs) for `poses`,
    /// computed exactly for all of them (slow; for tests and reports).
    pub fn min_distance(&mut self, poses: &[Isometry3<f64>]) -> f64 {
        self.place(poses);
        let mut best = f32::INFINITY;
        let plane = HalfSpace::new(parry3d::math::Vector::Z);
        for (b, body) in self.bodies.iter().enumerate() {
            for (s, solid) in body.solids.iter().enumerate() {
                let (pose, _) = &self.solid_poses[b][s];
                if let Some(t) = self.table
                    && body.vs_table
                {
                    let pp = Pose::translation(0.0, 0.0, t);
                    let d = query::distance(pose, &*solid.shape, &pp, &plane)
                        .map_or(0.0, |r| r.distance);
                    best = best.min(d);
                }
                for o in &self.obstacles {
                    let d = query::distance(pose, &*solid.shape, &o.pose, &*o.shape)
                        .map_or(0.0, |r| r.distance);
                    best = best.min(d);
                }
            }
        }
        for &(a, b) in &self.self_pairs {
            for (sa, solid_a) in self.bodies[a].solids.iter().enumerate() {
                for (sb, solid_b) in self.bodies[b].solids.iter().enumerate() {
                    let d = query::distance(
                        &self.solid_poses[a][sa].0,
                        &*solid_a.shape,
                        &self.solid_poses[b][sb].0,
                        &*solid_b.shape,
                    )
                    .map_or(0.0, |r| r.distance);
                    best = best.min(d);
                }
            }
        }
        f64::from(best)
    }

    /// The links with solids (for the guard's motion bound).
    pub fn body_links(&self) -> Vec<usize> {
        self.bodies.iter().map(|b| b.link).collect()
    }
}
