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
    /// Refuse what the ecosystem's loaders tolerate (a <mimic> on a fixed joint, an SRDF for
    /// another robot name) instead of warning.
    #[arg(long)]
    pub strict: bool,
    /// Write the CSV to this file (atomically) instead of standard output.
    #[arg(long, value_name = "CSV")]
    pub out: Option<PathBuf>,
}

/// Runs `ikseed fk`.
pub fn run(args: FkArgs) -> Result<()> {
    let model = load_robot(&args.robot, args.virtual_base, args.strict)?;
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn strict_refuses_a_mimic_on_a_fixed_joint_that_the_default_loads() {
        let dir = tempfile::tempdir().unwrap();
        let urdf = dir.path().join("talos_like.urdf");
        std::fs::write(
            &urdf,
            r#"<robot name="t"><link name="a"/><link name="b"/><link name="c"/>
  <joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
  <joint name="finger_joint" type="fixed"><parent link="b"/><child link="c"/><origin xyz="0.5 0 0"/>
    <mimic joint="j"/></joint>
</robot>"#,
        )
        .unwrap();
        let joints = dir.path().join("j.csv");
        std::fs::write(&joints, "j\n0\n").unwrap();
        let out = dir.path().join("out.csv");
        let args = |strict| FkArgs {
            robot: urdf.clone(),
            links: vec!["c".into()],
            link: vec![],
            joints: joints.clone(),
            virtual_base: VirtualBaseArg::None,
            strict,
            out: Some(out.clone()),
        };
        run(args(false)).unwrap();
        let text = std::fs::read_to_string(&out).unwrap();
        assert!(text.lines().nth(1).is_some_and(|row| row.starts_with("0.5,0.0,0.0,")), "{text}");
        let e = format!("{:#}", run(args(true)).unwrap_err());
        assert!(e.contains("talos_like.urdf") && e.contains("'finger_joint'"), "{e}");
    }
}
