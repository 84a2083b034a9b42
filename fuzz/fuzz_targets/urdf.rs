//! Fuzzes URDF text through the robot loader with each in-tree robot's layout, then the
//! description and forward kinematics `skil robot` prints. Seeds: `../robots/*/urdf/`.
#![no_main]

use std::sync::LazyLock;

use libfuzzer_sys::fuzz_target;
use skil_kinematics::ModelLayout;
use skil_tests::fuzz::{readers, seeds};

static LAYOUTS: LazyLock<Vec<ModelLayout>> =
    LazyLock::new(|| seeds::urdfs().into_iter().map(|(_, _, l)| l).collect());

fuzz_target!(|data: &[u8]| {
    for layout in LAYOUTS.iter() {
        readers::urdf(data, layout);
    }
});
