fn main() {
    for set in [
        vec![],
        vec![
            "joints.joint1.friction.d=0".to_string(),
            "joints.joint2.friction.d=0".into(),
            "joints.joint3.friction.d=0".into(),
        ],
    ] {
        for x2 in [-4.25, -2.0, 0.0, 1.0, 1.25, 1.5, 1.75, 2.0, 3.0] {
            let mut s = set.clone();
            s.push(format!("servos.com3.point=[0.0, {x2}]"));
            let scn = match servodyn::scenario::load(
                std::path::Path::new("trajectories/three_bar.toml"),
                &s,
            ) {
                Ok(x) => x,
                Err(e) => {
                    println!("{x2}: {e}");
                    continue;
                }
            };
            let m = &scn.mechanism;
            let r = servodyn::analysis::internal_dynamics(
                &m.system,
                &m.q0,
                &m.v0,
                scn.grid.start,
                scn.grid.dt,
                scn.newton,
            );
            match r {
                Ok(r) => println!(
                    "fric {} X2 {x2}: dim {} growth {:.4} coupling {:.3e} {:?} mult {:?}",
                    set.is_empty(),
                    r.dimension,
                    r.growth_rate,
                    r.coupling,
                    r.verdict,
                    r.multipliers
                ),
                Err(e) => println!("{x2}: err {e}"),
            }
        }
    }
}
