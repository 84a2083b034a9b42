//! `skil-knn`: the `skil` command with the `knn` policy added — `skil-knn train SPEC --dataset
//! DIR`, `skil-knn eval SPEC --checkpoint DIR/policy/knn.json`, `skil-knn run SPEC`, …

use std::process::ExitCode;

fn main() -> ExitCode {
    skil_cli::main_with(knn_policy::register)
}
