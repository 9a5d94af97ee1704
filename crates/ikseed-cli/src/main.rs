#![doc = include_str!("../README.md")]

use clap::{Parser, Subcommand};

mod cmd;
mod io;
mod out;

/// ikseed: good initial guesses for numerical inverse kinematics of dual-arm mobile robots.
///
/// Joint values are in radians (prismatic joints in metres) and are named by their URDF joint
/// names; poses are `x,y,z,qx,qy,qz,qw` (metres, unit quaternion).
#[derive(Debug, Parser)]
#[command(name = "ikseed", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Forward kinematics: poses of links for rows of joint values.
    Fk(cmd::fk::FkArgs),
    /// Collision checks of joint-value rows, and the automatic allowed-collision matrix.
    Collide(cmd::collide::CollideArgs),
    /// Numerical IK: solve batches of target poses from given or generated seeds.
    Ik(cmd::ik::IkArgs),
    /// Generate IK seeds for a scenario (the paper's IK seed generator).
    Seed(cmd::seed::SeedArgs),
    /// Reachability maps: build one for an arm, describe a map file, list candidates for a pose.
    Map(cmd::map::MapArgs),
    /// Inspect a URDF: its chains, arms and spherical wrists, and a draft arms file.
    Robot(cmd::robot::RobotArgs),
    /// Evaluate seeds under perturbed targets: IK success per step, with confidence intervals.
    Eval(cmd::eval::EvalArgs),
    /// Draw seeds: the robot in each seeded state from the front, the side and above (SVG), and
    /// as binary glTF.
    View(cmd::view::ViewArgs),
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Fk(args) => cmd::fk::run(args),
        Command::Collide(args) => cmd::collide::run(args),
        Command::Ik(args) => cmd::ik::run(args),
        Command::Seed(args) => cmd::seed::run(args),
        Command::Eval(args) => cmd::eval::run(args),
        Command::Map(args) => cmd::map::run(args),
        Command::Robot(args) => cmd::robot::run(args),
        Command::View(args) => cmd::view::run(args),
    };
    if let Err(e) = result {
        if e.downcast_ref::<out::BrokenPipe>().is_some() {
            std::process::exit(out::BROKEN_PIPE_STATUS);
        }
        out::note!("error: {e:#}");
        let status = if e.downcast_ref::<out::NoFeasibleSeed>().is_some() { out::NO_FEASIBLE_SEED_STATUS } else { 1 };
        std::process::exit(status);
    }
}
