//! A slide is never shown as an angle: a spatial block pushed along a rail (a prismatic
//! joint with an actuator, viscous friction and a servo on the slide), run and compared
//! through the command line; the summary, the comparison table and summary.csv give the slide
//! in metres, its force in N and its friction in N s/m.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

const RAIL: &str = r#"
description = "A block pushed along a rail"
gravity = [0.0, 0.0, -9.81]
[time]
dt = 0.01
end = 1.2
[[spatial_bodies]]
name = "block"
mass = 2.0
euler = [0.01, 0.02, 0.03]
position = [0.0, 0.0, 0.0]
[[spatial_joints]]
name = "rail"
type = "prismatic"
parent = "ground"
child = "block"
parent_axis = [1.0, 0.0, 0.2]
friction = { d = 5.0 }
[[actuators]]
name = "push"
joint = "rail"
[[servos]]
name = "stroke"
joint = "rail"
path = { to = [0.5], t1 = 0.0, t2 = 1.0 }
"#;

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("servodyn-slides-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn servodyn(args: &[&str], file: &Path, out: &Path) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_servodyn"))
        .arg(args[0])
        .arg(file)
        .args(&args[1..])
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    );
    assert!(o.status.success(), "{args:?}: {stderr}");
    stdout
}

#[test]
fn a_slide_is_reported_in_metres_and_its_loads_in_newtons() {
    let dir = scratch("rail");
    let file = dir.join("rail.toml");
    std::fs::write(&file, RAIL).unwrap();

    let run = servodyn(&["run"], &file, &dir.join("run"));
    assert!(run.contains("rail: viscous d = 5 N s/m"), "{run}");
    let slides = run
        .lines()
        .find(|l| l.starts_with("slides"))
        .unwrap_or_else(|| panic!("{run}"));
    assert!(
        slides.contains("rail = 0.5") && slides.ends_with(" m"),
        "{slides}"
    );
    let torque = run.lines().find(|l| l.starts_with("torque")).unwrap();
    assert!(
        torque.contains(" N ") && !torque.contains("N m"),
        "{torque}"
    );
    for line in run.lines().filter(|l| l.contains("rail")) {
        assert!(!line.contains("rad") && !line.contains('°'), "{line}");
    }

    let compare = servodyn(
        &["compare", "--damping", "0,5"],
        &file,
        &dir.join("compare"),
    );
    assert!(compare.contains("final rail [m]"), "{compare}");
    assert!(compare.contains("push peak [N]"), "{compare}");
    assert!(
        !compare.contains("[deg]") && !compare.contains("[N m]"),
        "{compare}"
    );
    let csv = std::fs::read_to_string(dir.join("compare/summary.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    assert!(
        header.contains("final rail [m]") && header.contains("push RMS [N]"),
        "{header}"
    );
    assert!(
        !header.contains("deg") && !header.contains("N m"),
        "{header}"
    );
    // The final slide in the table is the path's end in metres, for both settings.
    let mut rows = csv::Reader::from_reader(csv.as_bytes());
    let names: Vec<String> = rows.headers().unwrap().iter().map(String::from).collect();
    let column = names.iter().position(|h| h == "final rail [m]").unwrap();
    for record in rows.records() {
        let value: f64 = record.unwrap()[column].parse().unwrap();
        assert!((value - 0.5).abs() < 1e-9, "final slide {value}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}
