//! Fuzzing the readers of user files: task specs with the simulator's sections, URDFs, dataset
//! folders and policy checkpoints.
//!
//! [`readers`] feeds bytes to the real public entry points (an error is a correct answer; a
//! panic is a bug), [`mutate`] is a seeded mutator for the smoke test, and [`seeds`] builds the
//! tiny dataset and checkpoint the mutations start from.

pub mod mutate;
pub mod readers;
pub mod seeds;
