//! The scene a task spec describes, built per episode: the table, the task objects (an instance
//! of the episode's split, at a pose drawn from the spec's ranges), and the situation's
//! distractors and colour changes. Every draw comes from the task seed and the episode seed,
//! from separate streams for poses and for the situation, so situation k of episode s shows the
//! same objects at the same poses as situation 0 of episode s.

use std::collections::BTreeMap;
use std::sync::Arc;

use bevy_ecs::prelude::*;
use nalgebra::{Isometry3, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use skil_core::plugin::{EpisodeSetup, Split};
use skil_core::spec::TaskSpec;

use crate::spec::{ColourSpec, PositionRange, SimSpec, SituationSpec};
use toml::Table;

use crate::colour::Rgb;
use crate::error::{SimError, SimResult};
use crate::objects::{Category, category, mix, name_hash};
use crate::physics::friction::FrictionJoints;
use crate::physics::{
    ObjectJoint, Physics, PhysicsSettings, SceneObject, SimBody, spawn_object, spawn_table,
};
use crate::segment::{SegmentKind, SegmentTable};

/// Table size and placement used when a spec's `[scene]` has no `table`.
pub const DEFAULT_TABLE: ([f64; 3], [f64; 3]) = ([1.2, 1.0, 0.04], [0.5, 0.0, 0.0]);
/// Colours used when the spec gives none.
pub const DEFAULT_TABLE_COLOUR: Rgb = Rgb([0.55, 0.45, 0.35]);
/// Background colour used when the spec gives none.
pub const DEFAULT_BACKGROUND: Rgb = Rgb([0.9, 0.9, 0.9]);
/// Clearance kept between distractors and other objects, metres.
const CLEARANCE: f64 = 0.02;

/// One `[[scene.objects]]` entry, with its category's ranges read.
#[derive(Debug)]
pub struct ObjectConfig {
    /// Name.
    pub name: String,
    /// The category, ready to generate instances.
    pub category: Box<dyn Category>,
    /// Training instance seeds.
    pub train: Vec<u64>,
    /// Test instance seeds (empty: the training ones).
    pub test: Vec<u64>,
    /// Position ranges.
    pub position: Option<PositionRange>,
    /// Yaw range, degrees.
    pub yaw_deg: Option<[f64; 2]>,
}

impl ObjectConfig {
    /// The instance seeds of `split`.
    pub fn instances(&self, split: Split) -> &[u64] {
        crate::spec::split_instances(&self.train, &self.test, split)
    }
}

/// What the scene of every episode is built from (read from the spec once).
#[derive(Debug)]
pub struct SceneConfig {
    /// Table `size` (x, y, thickness) and top centre.
    pub table: ([f64; 3], [f64; 3]),
    /// Table colour.
    pub table_colour: Option<ColourSpec>,
    /// Background colour.
    pub background: Option<ColourSpec>,
    /// The physics step.
    pub physics: PhysicsSettings,
    /// The task objects.
    pub objects: Vec<ObjectConfig>,
    /// Distractor categories.
    pub distractors: Vec<Box<dyn Category>>,
    /// Situations by number.
    pub situations: BTreeMap<u8, SituationSpec>,
    /// The task seed.
    pub seed: u64,
}

/// What an episode's scene came to.
#[derive(Debug, Clone, PartialEq)]
pub struct BuiltScene {
    /// Every (object, part) with its id and colour.
    pub segments: SegmentTable,
    /// The background colour.
    pub background: Rgb,
    /// The instance seed each task object was built from.
    pub instances: Vec<(String, u64)>,
    /// Height of the table top, metres.
    pub table_top: f64,
}

/// The scene of the current episode, as a resource.
#[derive(Resource, Debug, Clone, PartialEq)]
pub struct CurrentScene(pub BuiltScene);

impl SceneConfig {
    /// Reads `[scene]` of `spec` (and the control rate for the default physics step). Errors
    /// name the key: an unknown category or parameter, or a spec without a scene.
    pub fn from_spec(spec: &TaskSpec, sim: &SimSpec) -> SimResult<Self> {
        let scene = sim
            .scene
            .as_ref()
            .ok_or_else(|| SimError::spec("scene", "the simulator needs a [scene] section"))?;
        let table = scene
            .table
            .map(|t| (t.size, t.position.unwrap_or(DEFAULT_TABLE.1)))
            .unwrap_or(DEFAULT_TABLE);
        let control_dt = 1.0 / spec.task.control_hz;
        let physics = match scene.physics {
            Some(p) => PhysicsSettings {
                dt: p.dt,
                substeps: p.substeps,
            },
            // About 2 ms steps covering one control period.
            None => {
                let n = (control_dt / 0.002).round().max(1.0);
                PhysicsSettings {
                    dt: control_dt / n,
                    substeps: n as u32,
                }
            }
        };
        let mut objects = Vec::new();
        for (i, o) in scene.objects.iter().enumerate() {
            let key = format!("scene.objects[{i}].params");
            objects.push(ObjectConfig {
                name: o.name.clone(),
                category: category(&o.category, &o.params, &key)?,
                train: o.train_instances.clone(),
                test: o.test_instances.clone(),
                position: o.position,
                yaw_deg: o.yaw_deg,
            });
        }
        let names: Vec<&str> = if scene.distractor_categories.is_empty() {
            vec!["box", "cylinder", "sphere"]
        } else {
            scene
                .distractor_categories
                .iter()
                .map(String::as_str)
                .collect()
        };
        let mut distractors = Vec::new();
        for (i, n) in names.iter().enumerate() {
            let key = format!("scene.distractor_categories[{i}]");
            let c = category(n, &Table::new(), &format!("{key}.params")).map_err(|e| match e {
                SimError::Spec { message, .. } => SimError::spec(key.clone(), message),
                other => other,
            })?;
            distractors.push(c);
        }
        let mut situations = BTreeMap::new();
        for (k, s) in &scene.situations {
            let n: u8 = k.parse().map_err(|_| {
                SimError::spec(
                    format!("scene.situations.{k}"),
                    "situations are numbered 0–3",
                )
            })?;
            situations.insert(n, *s);
        }
        Ok(Self {
            table,
            table_colour: scene.table.and_then(|t| t.colour),
            background: scene.background,
            physics,
            objects,
            distractors,
            situations,
            seed: spec.task.seed,
        })
    }

    /// Builds the scene of `setup` into `world`, replacing whatever was there: a fresh
    /// [`Physics`], the [`PhysicsSettings`], the bodies as entities and the [`CurrentScene`].
    pub fn build(&self, world: &mut World, setup: &EpisodeSetup) -> SimResult<BuiltScene> {
        despawn_scene(world);
        world.insert_resource(Physics::default());
        world.insert_resource(FrictionJoints::default());
        world.insert_resource(self.physics);
        let episode = mix(self.seed, setup.seed);
        let mut poses = ChaCha8Rng::seed_from_u64(mix(episode, name_hash("poses")));
        let mut situ = ChaCha8Rng::seed_from_u64(mix(episode, name_hash("situation")));
        let situation = self
            .situations
            .get(&setup.situation)
            .copied()
            .unwrap_or_default();
        if setup.situation > 3 {
            return Err(SimError::spec(
                "scene.situations",
                format!(
                    "situation {} does not exist (the paper's are 0–3)",
                    setup.situation
                ),
            ));
        }
        let pick = |c: &Option<ColourSpec>, rng: &mut ChaCha8Rng| {
            c.map(|c| match c {
                ColourSpec::Rgb(v) => Rgb::from_f64(v),
                ColourSpec::Random => Rgb::random(rng),
            })
        };
        let table_colour = pick(&situation.table_colour, &mut situ)
            .or_else(|| pick(&self.table_colour, &mut situ))
            .unwrap_or(DEFAULT_TABLE_COLOUR);
        let background = pick(&situation.background, &mut situ)
            .or_else(|| pick(&self.background, &mut situ))
            .unwrap_or(DEFAULT_BACKGROUND);

        let mut segments = SegmentTable::new();
        let (size, top) = self.table;
        spawn_table(world, size, top, table_colour, &mut segments)?;

        // Task objects: footprint circles, kept for placing distractors clear of them.
        let mut placed: Vec<([f64; 2], f64)> = Vec::new();
        let mut instances = Vec::new();
        for o in &self.objects {
            let list = o.instances(setup.split);
            // Drawn even when the setup names the instance, so the poses depend on the seed alone.
            let drawn = poses.random_range(0..list.len());
            let instance = setup
                .instance
                .map_or(list[drawn], |i| crate::spec::instance_at(list, i));
            let bp = Arc::new(o.category.generate(instance)?);
            let (x, y) = match &o.position {
                Some(p) => (draw(&mut poses, p.x), draw(&mut poses, p.y)),
                None => (top[0], top[1]),
            };
            let z = match o.position.and_then(|p| p.z) {
                Some(z) => draw(&mut poses, z),
                None => top[2],
            };
            let yaw = o.yaw_deg.map_or(0.0, |r| draw(&mut poses, r)).to_radians();
            // A tenth of a millimetre above the table, so no contact starts in penetration.
            let pose = Isometry3::new(Vector3::new(x, y, z + 1e-4), Vector3::z() * yaw);
            placed.push(([x, y], footprint_radius(bp.footprint)));
            spawn_object(world, &o.name, SegmentKind::Object, bp, pose, &mut segments)?;
            instances.push((o.name.clone(), instance));
        }

        // Distractors, on the table and clear of everything placed so far.
        let inset = 0.05;
        let (hx, hy) = (0.5 * size[0] - inset, 0.5 * size[1] - inset);
        for i in 0..situation.distractors {
            if self.distractors.is_empty() {
                break;
            }
            let c = &self.distractors[situ.random_range(0..self.distractors.len())];
            let bp = Arc::new(c.generate(situ.random())?);
            let r = footprint_radius(bp.footprint);
            let spot = (0..200).find_map(|_| {
                let p = [
                    top[0] + situ.random_range(-hx..hx),
                    top[1] + situ.random_range(-hy..hy),
                ];
                let clear = placed
                    .iter()
                    .all(|(q, rq)| (p[0] - q[0]).hypot(p[1] - q[1]) > r + rq + CLEARANCE);
                clear.then_some(p)
            });
            let Some(p) = spot else {
                tracing::warn!(
                    distractor = i,
                    "no free spot on the table; distractor left out"
                );
                continue;
            };
            let yaw: f64 = situ.random_range(-std::f64::consts::PI..std::f64::consts::PI);
            let pose = Isometry3::new(Vector3::new(p[0], p[1], top[2] + 1e-4), Vector3::z() * yaw);
            placed.push((p, r));
            spawn_object(
                world,
                &format!("distractor_{i}"),
                SegmentKind::Distractor,
                bp,
                pose,
                &mut segments,
            )?;
        }
        let built = BuiltScene {
            segments,
            background,
            instances,
            table_top: top[2],
        };
        world.insert_resource(CurrentScene(built.clone()));
        Ok(built)
    }
}

/// Despawns the entities of the previous episode's scene (only those: resources are entities
/// too in bevy 0.20, and a host's own entities must survive).
fn despawn_scene(world: &mut World) {
    let mut doomed: Vec<Entity> = Vec::new();
    doomed.extend(world.query_filtered::<Entity, With<SimBody>>().iter(world));
    doomed.extend(
        world
            .query_filtered::<Entity, With<SceneObject>>()
            .iter(world),
    );
    doomed.extend(
        world
            .query_filtered::<Entity, With<ObjectJoint>>()
            .iter(world),
    );
    for e in doomed {
        world.despawn(e);
    }
}

fn draw(rng: &mut ChaCha8Rng, r: [f64; 2]) -> f64 {
    if r[1] > r[0] {
        rng.random_range(r[0]..=r[1])
    } else {
        r[0]
    }
}

fn footprint_radius(f: [f64; 2]) -> f64 {
    f[0].hypot(f[1])
}
