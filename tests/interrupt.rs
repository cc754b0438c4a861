//! A run stopped by a real SIGTERM or SIGINT writes what it computed: complete rows up to the
//! last step, published as the output directory, with PARTIAL.txt saying it was interrupted.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

fn interrupted_by(signal: &str) {
    let out = std::env::temp_dir().join(format!(
        "servodyn-interrupt-{signal}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&out);
    // A long forward run (no servo: no internal-dynamics series to compute afterwards).
    let scenario = concat!(env!("CARGO_MANIFEST_DIR"), "/trajectories/pendulum.toml");
    let mut child = Command::new(env!("CARGO_BIN_EXE_servodyn"))
        .args([
            "run",
            scenario,
            "--quiet",
            "--set",
            "time.end=10000.0",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(700));
    let sent = Command::new("kill")
        .args([&format!("-{signal}"), &child.id().to_string()])
        .status()
        .unwrap();
    assert!(sent.success());
    let started = Instant::now();
    let status = child.wait().unwrap();
    assert!(
        started.elapsed() < Duration::from_secs(30),
        "it stops promptly"
    );
    assert!(!status.success(), "an interrupted run exits with a failure");
    let partial = std::fs::read_to_string(out.join("PARTIAL.txt")).expect("PARTIAL.txt is written");
    assert!(partial.contains("interrupted"), "{partial}");
    for name in ["states.csv", "energy.csv"] {
        let text = std::fs::read_to_string(out.join(name)).unwrap();
        let mut lines = text.lines();
        let columns = lines.next().unwrap().split(',').count();
        let rows: Vec<&str> = lines.collect();
        assert!(
            rows.len() > 10 && rows.len() < 1_000_000,
            "{name}: {} rows",
            rows.len()
        );
        // Every row is complete: as many numbers as the header has columns.
        for row in &rows {
            assert_eq!(row.split(',').count(), columns, "{name}: {row}");
            assert!(
                row.split(',').all(|x| x.parse::<f64>().is_ok()),
                "{name}: {row}"
            );
        }
    }
    eprintln!("{signal}: {}", partial.trim());
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn sigterm_and_sigint_leave_complete_rows_and_a_partial_note() {
    interrupted_by("TERM");
    interrupted_by("INT");
}
