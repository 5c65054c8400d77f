//! scratch: all policies on the shared scenarios
use swarmsteer_core::sim::*;
use swarmsteer_core::steer::PolicySpec;
use swarmsteer_core::*;
fn main() {
    let noise: f64 = std::env::var("NOISE").map_or(0.0, |v| v.parse().unwrap());
    let only = std::env::var("ONLY").ok();
    for name in ["channel", "branch", "obstacles"] {
        let v: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(format!("tests/data/{name}.json")).unwrap(),
        )
        .unwrap();
        let map = swarmsteer_io::load_map(
            std::path::Path::new(&format!("tests/data/{name}.png")),
            &Default::default(),
        )
        .unwrap();
        let grid = Grid2::new([map.width, map.height], &map.free).unwrap();
        let t = [
            v["target"][0].as_f64().unwrap(),
            v["target"][1].as_f64().unwrap(),
        ];
        let r = v["target_radius"].as_f64().unwrap();
        let field = FieldSolver::new(grid, FieldParams::default())
            .unwrap()
            .solve(&Target {
                position: t,
                radius: r,
            })
            .unwrap();
        let regions: Vec<[f64; 4]> = v["spawn"]["regions"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| {
                let a: Vec<f64> = r
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect();
                [a[0], a[1], a[2], a[3]]
            })
            .collect();
        let pos = spawn_in_regions(
            &field,
            &regions,
            v["spawn"]["count"].as_u64().unwrap() as usize,
            v["spawn"]["seed"].as_u64().unwrap(),
        )
        .unwrap();
        let params = SimParams {
            max_steps: v["max_steps"].as_u64().unwrap() as usize,
            noise,
            ..Default::default()
        };
        for pol in PolicySpec::NAMES {
            if only.as_deref().is_some_and(|o| o != pol) {
                continue;
            }
            let spec: PolicySpec = match (pol, std::env::var("SPEC")) {
                ("lookahead", Ok(j)) => serde_json::from_str(&j).unwrap(),
                _ => PolicySpec::from_name(pol).unwrap(),
            };
            let mut p = spec.build::<2>().unwrap();
            let mut swarm = Swarm::new(&field, pos.clone()).unwrap();
            let out = simulate(
                &field,
                &mut swarm,
                Driver::Policy(p.as_mut()),
                &params,
                |_, _, _| {},
            )
            .unwrap();
            if std::env::var("DEBUG").is_ok() {
                for (i, p) in swarm.positions.iter().enumerate() {
                    if swarm.states[i] == RobotState::Active {
                        println!("  left {i} at {:?} δ {:?}", p, field.distance_at_point(*p));
                    }
                }
            }
            println!(
                "{name:10} {pol:11} reached {:4}/{:4} steps {:5} s50 {:?} s90 {:?} s100 {:?} {:.2}s",
                out.reached,
                out.agents,
                out.steps.len(),
                out.steps_to(0.5),
                out.steps_to(0.9),
                out.steps_to(1.0),
                out.wall_time_s
            );
        }
    }
}
