//! burn's CPU backend keeps one process-wide generator, which its initialisers draw from.
//! Seeding it and initialising a network while holding [`init_lock`] keeps concurrent
//! initialisations in one process (tests, `skil compare`'s policies) reproducible.

use std::sync::{Mutex, MutexGuard};

static DEVICE_RNG: Mutex<()> = Mutex::new(());

/// Holds the process-wide initialisation lock until dropped (a panic of an earlier holder does
/// not poison it: the guarded state is burn's generator, reseeded by every holder).
pub fn init_lock() -> MutexGuard<'static, ()> {
    DEVICE_RNG.lock().unwrap_or_else(|e| e.into_inner())
}
