//! `ikseed fk`: poses of links for rows of joint values, at full precision.

use std::fmt::Write as _;
use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use ikseed::kinematics::math::pose_to_xyz_quat;
use ikseed::kinematics::{Chain, Model};

use crate::io::{Table, VirtualBaseArg, load_robot, num, write_atomic};

/// Forward kinematics of links for rows of joint values.
///
/// The joints CSV has a header naming variables (URDF joint names) and one row per
/// configuration; variables it does not name are 0. For each row the output has
/// `x,y,z,qx,qy,qz,qw` of every link, in the order given, in the root frame of the model
/// (`world` for the bundled Seednoid), printed so that every number reads back to the same bits.
#[derive(Debug, Args)]
pub struct FkArgs {
    /// The robot's URDF.
    #[arg(long, value_name = "URDF")]
    pub robot: PathBuf,
    /// Links whose poses to print, comma-separated.
    #[arg(long, value_name = "L1,L2,...", value_delimiter = ',', required_unless_present = "link")]
    pub links: Vec<String>,
    /// One more link, its name taken as it is (for a name that holds a comma); may be repeated.
    /// Its poses follow those of `--links`.
    #[arg(long, value_name = "LINK")]
    pub link: Vec<String>,
    /// CSV of joint values: a header of variable names, one configuration per row.
    #[arg(long, value_name = "CSV")]
    pub joints: PathBuf,
    /// Add a virtual mobile base in front of the URDF's root link.
    #[arg(long, value_enum, default_value_t = VirtualBaseArg::None)]
    pub virtual_base: VirtualBaseArg,
    /// Write the CSV to this file (atomically) instead of standard output.
    #[arg(long, value_name = "CSV")]
    pub out: Option<PathBuf>,
}

/// Runs `ikseed fk`.
pub fn run(args: FkArgs) -> Result<()> {
    let model = load_robot(&args.robot, args.virtual_base)?;
    let table = Table::read(&args.joints)?;
    let links: Vec<String> = args.links.iter().chain(&args.link).cloned().collect();
    let text = fk_csv(&model, &links, &table)?;
    match &args.out {
        Some(p) => write_atomic(p, text.as_bytes()),
        None => crate::out::print(&text),
    }
}

/// The output CSV of `ikseed fk` for a table of joint values.
pub fn fk_csv(model: &Model, links: &[String], table: &Table) -> Result<String> {
    if let Some(l) = crate::cmd::first_repeat(links) {
        bail!("--links: '{l}' is given twice");
    }
    let chains = links
        .iter()
        .map(|l| {
            let id =
                model.link_id(l).with_context(|| format!("--links: the robot '{}' has no link '{l}'", model.name()))?;
            Ok(Chain::from_root(model, id)?)
        })
        .collect::<Result<Vec<_>>>()?;
    let vars = table.variables(model)?;
    let mut out = String::new();
    let cols: Vec<String> =
        links.iter().flat_map(|l| ["x", "y", "z", "qx", "qy", "qz", "qw"].map(|c| format!("{l}_{c}"))).collect();
    out.push_str(&cols.join(","));
    out.push('\n');
    let mut q = model.zero_configuration();
    for (row, &line) in table.rows.iter().zip(&table.lines) {
        for (v, &x) in vars.iter().zip(row) {
            if !x.is_finite() {
                bail!(
                    "{}: line {line}: variable '{}' is {x} (every value must be finite)",
                    table.path.display(),
                    model.variable(*v).name
                );
            }
            q[v.index()] = x;
        }
        let mut cells: Vec<String> = Vec::with_capacity(7 * chains.len());
        for (c, l) in chains.iter().zip(links) {
            let pose = pose_to_xyz_quat(&c.fk(&q));
            // Finite origins and values can still overflow (1e300 m offsets): a pose that is not
            // finite is an error, never printed as `inf` with success.
            if pose.iter().any(|x| !x.is_finite()) {
                bail!(
                    "{}: line {line}: the pose of link '{l}' is not finite (the robot's offsets or these joint values overflow)",
                    table.path.display()
                );
            }
            cells.extend(pose.into_iter().map(num));
        }
        writeln!(out, "{}", cells.join(",")).expect("writing to a String");
    }
    Ok(out)
}
