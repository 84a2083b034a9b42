//! `skil validate SPEC…`

use std::path::PathBuf;
use std::process::ExitCode;

use skil_core::plugin::Registry;
use skil_core::spec::TaskSpec;

/// Arguments of `skil validate`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// Task spec files (TOML).
    #[arg(required = true, value_name = "SPEC")]
    specs: Vec<PathBuf>,
    /// Print nothing for valid specs.
    #[arg(short, long)]
    quiet: bool,
}

/// Validates every spec, printing each error; fails if any spec is invalid.
pub fn run(args: &Args, registry: &Registry) -> anyhow::Result<ExitCode> {
    let mut invalid = 0usize;
    for path in &args.specs {
        match TaskSpec::validate(path, registry) {
            Ok(spec) => {
                if !args.quiet {
                    println!("ok      {} ({})", path.display(), spec.task.name);
                }
            }
            Err(errors) => {
                invalid += 1;
                println!("invalid {}", path.display());
                for e in &errors.0 {
                    println!("  {e}");
                }
            }
        }
    }
    if invalid > 0 {
        println!(
            "{invalid} of {} spec{} invalid",
            args.specs.len(),
            if args.specs.len() == 1 {
                " is"
            } else {
                "s are"
            }
        );
        Ok(ExitCode::FAILURE)
    } else {
        Ok(ExitCode::SUCCESS)
    }
}
