//! Procedural object categories. Each category reads its parameter ranges from the spec once
//! ([`category`]) and then generates instances from a seed ([`Category::generate`]): the same seed
//! gives the same instance on every run, and different seeds draw different sizes, proportions
//! and colours from the ranges, so a task's training and test instances differ the way the
//! paper's unseen objects do.
//!
//! An instance is an [`ObjectBlueprint`]: rigid bodies made of primitive colliders, each collider
//! belonging to a named part (what the segmentation tells apart), joints between bodies, and
//! named frames the expert and the success predicates refer to. Conventions: the object frame
//! has its origin at the bottom centre of the object (where it rests on the table) and z up; the
//! spec's yaw turns it about z.

mod blueprint;
mod button_box;
mod cup;
mod distractor;
mod laptop;
mod mouse;
mod mouse_mat;
pub mod params;
mod zone;

pub use blueprint::{
    BodyBlueprint, BodyKind, ColliderBlueprint, FrameBlueprint, JointBlueprint, JointKind,
    ObjectBlueprint, PartBlueprint, Spring,
};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use toml::Table;

use crate::error::{SimError, SimResult};

/// The names of every category, in the order [`category`] knows them.
pub const CATEGORIES: [&str; 9] = [
    "cup",
    "mouse",
    "mouse_mat",
    "button_box",
    "laptop",
    "zone",
    "box",
    "cylinder",
    "sphere",
];

/// A category with its parameter ranges read: a generator of instances.
pub trait Category: Send + Sync + std::fmt::Debug {
    /// The category name.
    fn name(&self) -> &'static str;
    /// Builds the instance drawn by `rng`.
    fn draw(&self, rng: &mut ChaCha8Rng) -> SimResult<ObjectBlueprint>;

    /// The instance with generator seed `instance`: the same on every run.
    fn generate(&self, instance: u64) -> SimResult<ObjectBlueprint> {
        let mut rng = ChaCha8Rng::seed_from_u64(mix(instance, name_hash(self.name())));
        let mut bp = self.draw(&mut rng)?;
        bp.instance = instance;
        bp.validate()?;
        Ok(bp)
    }
}

/// The category `name` with the parameter ranges of `params` (located at `key` in the spec, for
/// messages). Unknown categories and parameters are errors that list the known ones.
pub fn category(name: &str, params: &Table, key: &str) -> SimResult<Box<dyn Category>> {
    let mut p = params::ParamReader::new(params, key);
    let c: Box<dyn Category> = match name {
        "cup" => Box::new(cup::Cup::read(&mut p)?),
        "mouse" => Box::new(mouse::Mouse::read(&mut p)?),
        "mouse_mat" => Box::new(mouse_mat::MouseMat::read(&mut p)?),
        "button_box" => Box::new(button_box::ButtonBox::read(&mut p)?),
        "laptop" => Box::new(laptop::Laptop::read(&mut p)?),
        "zone" => Box::new(zone::Zone::read(&mut p)?),
        "box" | "cylinder" | "sphere" => Box::new(distractor::Distractor::read(name, &mut p)?),
        _ => {
            let parent = key.strip_suffix(".params").unwrap_or(key);
            return Err(SimError::spec(
                format!("{parent}.category"),
                format!(
                    "unknown object category `{name}` (known: {})",
                    CATEGORIES.join(", ")
                ),
            ));
        }
    };
    p.finish(name)?;
    Ok(c)
}

/// A 64-bit mix of two values (SplitMix64's finaliser of their combination): seeds of
/// independent streams.
pub fn mix(a: u64, b: u64) -> u64 {
    skil_core::rng::mix64(a ^ b.rotate_left(29) ^ skil_core::rng::GOLDEN_GAMMA)
}

/// FNV-1a of a name: a stable seed component (std's hasher is randomised per process).
pub fn name_hash(name: &str) -> u64 {
    name.bytes().fold(0xcbf2_9ce4_8422_2325, |h, b| {
        (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3)
    })
}

#[cfg(test)]
mod tests;
