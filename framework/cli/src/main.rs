//! `skil`: the command-line front end of the SKIL framework (see the `skil_cli` library).

use std::process::ExitCode;

fn main() -> ExitCode {
    skil_cli::main_with(|_, _| Ok(()))
}
