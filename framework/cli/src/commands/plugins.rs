//! `skil plugins`

use std::path::PathBuf;
use std::process::ExitCode;

use skil_core::plugin::{PluginKind, Registry};

/// Arguments of `skil plugins`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Also load these plugin libraries (shared objects built against skil-abi) and list theirs.
    #[arg(long = "load", value_name = "LIB")]
    libraries: Vec<PathBuf>,
}

/// Prints every registered plugin by kind.
pub fn run(args: &Args, registry: &Registry) -> anyhow::Result<ExitCode> {
    for lib in &args.libraries {
        registry.load_library(lib)?;
    }
    let plugins = registry.plugins();
    for kind in PluginKind::ALL {
        println!("{kind}:");
        let of_kind: Vec<_> = plugins.iter().filter(|p| p.kind == kind).collect();
        if of_kind.is_empty() {
            println!("  (none)");
        }
        for p in of_kind {
            println!("  {}  [{}]", p.name, p.origin);
            println!("      {}", p.description);
            for param in &p.params {
                println!(
                    "      {} ({}, default {}): {}",
                    param.name, param.ty, param.default, param.doc
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}
