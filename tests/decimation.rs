//! Decimated output (`--every K`, `[output] every = K`): the written state rows are every K-th
//! row of the full run (and the last) bit for bit, the energy rows keep the accumulated
//! ledger, and their residual column is the largest |R_n| of the skipped steps.

mod common;

use common::*;
use servodyn::study::run_scenario;

fn files(every: usize) -> Vec<(String, Vec<u8>)> {
    let s = shipped("three_bar.toml", &[&format!("output.every={every}")]);
    run_scenario(s).unwrap().files(None).unwrap()
}

fn rows(files: &[(String, Vec<u8>)], name: &str) -> Vec<Vec<String>> {
    let bytes = &files.iter().find(|f| f.0 == name).unwrap().1;
    let mut r = csv::Reader::from_reader(bytes.as_slice());
    let mut out = vec![r.headers().unwrap().iter().map(String::from).collect()];
    out.extend(
        r.records()
            .map(|x| x.unwrap().iter().map(String::from).collect()),
    );
    out
}

#[test]
fn every_tenth_row_bit_for_bit_with_the_residual_of_the_skipped_steps() {
    let (full, tenth) = (files(1), files(10));
    let (s1, s10) = (rows(&full, "states.csv"), rows(&tenth, "states.csv"));
    let count = s1.len() - 1;
    let picked: Vec<usize> = (0..count)
        .filter(|n| n % 10 == 0 || n + 1 == count)
        .collect();
    assert_eq!(s10.len() - 1, picked.len());
    assert_eq!(s10[0], s1[0]);
    for (k, &n) in picked.iter().enumerate() {
        assert_eq!(s10[k + 1], s1[n + 1], "state row {n}");
    }
    let (e1, e10) = (rows(&full, "energy.csv"), rows(&tenth, "energy.csv"));
    let residual = e1[0].iter().position(|h| h == "residual").unwrap();
    let mut previous = 0;
    for (k, &n) in picked.iter().enumerate() {
        let (a, b) = (&e1[n + 1], &e10[k + 1]);
        // Energies, dissipation and input work as at that state.
        assert_eq!(a[..residual], b[..residual], "energy row {n}");
        let skipped = if n == 0 {
            0.0
        } else {
            (previous + 1..=n)
                .map(|m| e1[m + 1][residual].parse::<f64>().unwrap().abs())
                .fold(0.0, f64::max)
        };
        assert_eq!(
            b[residual].parse::<f64>().unwrap(),
            skipped,
            "residual of row {n}"
        );
        previous = n;
    }
    // torques.csv keeps every step.
    assert_eq!(rows(&full, "torques.csv"), rows(&tenth, "torques.csv"));
}

#[test]
fn every_zero_is_refused() {
    let e = servodyn::scenario::load(
        &manifest_path("trajectories/three_bar.toml"),
        &["output.every=0".into()],
    )
    .err()
    .unwrap()
    .to_string();
    assert!(
        e.contains("output.every") && e.contains("at least 1"),
        "{e}"
    );
}
