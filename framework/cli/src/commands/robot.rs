//! `skil robot NAME [--fk q…] [--ik x y z qw qx qy qz]`

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use skil_core::plugin::{Registry, kind};
use skil_kinematics::{
    ModelLayout, RobotModel, describe, fk_report, ik_report, pose_from_xyz_wxyz,
};

/// Arguments of `skil robot`.
#[derive(clap::Args, Debug)]
pub struct Args {
    /// A robot plugin name (`franka`, `sawyer-sim`, `allegro-sim`) or a path to a URDF file.
    #[arg(value_name = "NAME")]
    robot: String,
    /// Print the pose of every link for these joint values (arm joints, or every movable joint).
    #[arg(long, num_args = 1.., allow_negative_numbers = true, value_name = "Q", conflicts_with = "ik")]
    fk: Option<Vec<f64>>,
    /// Solve IK for a TCP pose `x y z qw qx qy qz` (metres, unit quaternion) in the base frame.
    #[arg(long, num_args = 7, allow_negative_numbers = true, value_name = "X")]
    ik: Option<Vec<f64>>,
    /// Seed joint values for `--ik` (default: zero clamped into the limits).
    #[arg(long, num_args = 1.., allow_negative_numbers = true, value_name = "Q", requires = "ik")]
    seed: Option<Vec<f64>>,
}

fn load_model(name: &str, registry: &Registry) -> anyhow::Result<(RobotModel, Option<String>)> {
    if name.ends_with(".urdf") {
        let model = RobotModel::from_urdf_file(Path::new(name), &ModelLayout::default())
            .with_context(|| format!("loading {name}"))?;
        return Ok((model, None));
    }
    let robot = registry.create::<kind::RobotKind>(name, &toml::Table::new())?;
    let info = robot.info();
    let dims = format!(
        "plugin `{}`: state dimension {}, action dimension {}",
        info.name, info.state_dim, info.action_dim
    );
    let model = RobotModel::from_description(&robot.description())
        .with_context(|| format!("the URDF of robot plugin `{name}`"))?;
    Ok((model, Some(dims)))
}

/// Prints the model, an FK report or an IK report.
pub fn run(args: &Args, registry: &Registry) -> anyhow::Result<ExitCode> {
    let (model, dims) = load_model(&args.robot, registry)?;
    if let Some(q) = &args.fk {
        print!("{}", fk_report(&model, q)?);
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(x) = &args.ik {
        let target = pose_from_xyz_wxyz(x)?;
        let report = ik_report(&model, &target, args.seed.as_deref())?;
        print!("{}", report.text);
        return Ok(if report.solved {
            ExitCode::SUCCESS
        } else {
            ExitCode::FAILURE
        });
    }
    print!("{}", describe(&model));
    if let Some(d) = dims {
        println!("{d}");
    }
    Ok(ExitCode::SUCCESS)
}
