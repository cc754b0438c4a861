//! `servodyn replay` and `servodyn check`.

use std::path::Path;

use servodyn::analysis::summary::Summary;
use servodyn::output::tables::{energy_table, states_table};
use servodyn::scenario;
use servodyn::study::replay::{read_torques, replay_scenario};
use servodyn::study::text::{check_lines, model_lines};
use servodyn::study::{Failure, render};

use crate::out::{OutputOptions, publish, stage, write};

/// `servodyn replay`: the scenario's mechanism driven by a torque table, without servo
/// constraints; reports how far the servo points stray from their paths.
pub fn replay(
    path: &Path,
    torques: &Path,
    out: &Path,
    set: &[String],
    output: OutputOptions,
) -> Result<(), Failure> {
    let mut scn = scenario::load(path, set).map_err(|e| Failure::Input(e.to_string()))?;
    if scn.mechanism.system.actuators.is_empty() {
        return Err(Failure::Input(format!(
            "{}: the scenario has no actuators to replay",
            scn.file
        )));
    }
    let table = read_torques(torques, &scn.mechanism, &scn.grid)?;
    let staged = stage(out, output)?;
    let r = replay_scenario(&mut scn, table)?;
    let m = &scn.mechanism;
    let files = render(vec![
        (
            "states.csv",
            states_table(m, &r.servos, &r.trajectory, None),
        ),
        ("energy.csv", energy_table(&r.trajectory)),
    ])?;
    write(staged.dir(), &files)?;
    // For `servodyn animate`: the replay writes no torques.csv, so its picture has no bars.
    let mut geometry = servodyn::output::geometry::Geometry::of(m);
    geometry.actuators.clear();
    let name = servodyn::study::GEOMETRY.to_string();
    write(staged.dir(), &[(name, geometry.to_toml().into_bytes())])?;
    publish(staged)?;
    let summary = Summary::of(m, &r.servos, &r.trajectory, scn.grid.dt);
    if output.quiet {
        return Ok(());
    }
    for line in model_lines(&scn).into_iter().chain(summary.lines()) {
        println!("{line}");
    }
    if let Some(e) = summary.max_servo_error {
        println!(
            "replay     with the torques of {}, the servo point strays at most {e:.3e} m from its path",
            torques.display()
        );
    }
    println!("wrote      states.csv, energy.csv in {}", out.display());
    Ok(())
}

/// `servodyn check`; with `fastest`, the shortest path duration within the limits.
pub fn check(path: &Path, set: &[String], limits: &[String], fastest: bool) -> Result<(), Failure> {
    let scn = crate::out::load(path, set, limits)?;
    if !fastest {
        for line in check_lines(&scn)? {
            println!("{line}");
        }
        return Ok(());
    }
    let f = servodyn::study::fastest::fastest(&scn)?;
    println!(
        "fastest    the path takes {:.4} s as given; within every torque limit it can take {:.4} s ({:.1} % of it), found in {} runs",
        f.given,
        f.duration,
        100.0 * f.duration / f.given,
        f.runs
    );
    println!(
        "limiting   at {:.4} s (1 % shorter or less): {}",
        f.infeasible, f.limiting
    );
    Ok(())
}
