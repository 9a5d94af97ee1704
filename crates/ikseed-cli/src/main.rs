//! `ikseed`: the command line of the ikseed workspace.

use clap::{Parser, Subcommand};

mod cmd;
mod io;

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
}

fn main() {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Fk(args) => cmd::fk::run(args),
    };
    if let Err(e) = result {
        eprintln!("error: {e:#}");
        std::process::exit(1);
    }
}
