//! Temporary probe (not committed).
use rand::{Rng, SeedableRng};
use std::time::Instant;
use swarmsteer_core::motion::{Motion, cells::CellWorld};
use swarmsteer_core::sim::{Arrival, Driver, SimParams, Swarm, simulate};
use swarmsteer_core::steer::{PolicySpec, evenly_spaced};
use swarmsteer_core::{FieldParams, FieldSolver, Grid2, Pde, Target};

fn maze(cells: usize, corridor: usize, seed: u64, loops: f64) -> (usize, Vec<bool>) {
    let pitch = corridor + 1;
    let size = cells * pitch + 1;
    let mut free = vec![false; size * size];
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed);
    let mut seen = vec![false; cells * cells];
    let mut stack = vec![(0usize, 0usize)];
    seen[0] = true;
    let carve = |free: &mut Vec<bool>, x0: usize, y0: usize, w: usize, h: usize| {
        for y in y0..y0 + h {
            for x in x0..x0 + w {
                free[y * size + x] = true;
            }
        }
    };
    carve(&mut free, 1, 1, corridor, corridor);
    while let Some(&(cx, cy)) = stack.last() {
        let mut nb = vec![];
        for (dx, dy) in [(1i32, 0i32), (-1, 0), (0, 1), (0, -1)] {
            let (nx, ny) = (cx as i32 + dx, cy as i32 + dy);
            if nx >= 0
                && ny >= 0
                && (nx as usize) < cells
                && (ny as usize) < cells
                && !seen[ny as usize * cells + nx as usize]
            {
                nb.push((nx as usize, ny as usize));
            }
        }
        if nb.is_empty() {
            stack.pop();
            continue;
        }
        let (nx, ny) = nb[rng.random_range(0..nb.len())];
        seen[ny * cells + nx] = true;
        let (x0, y0) = (cx.min(nx) * pitch + 1, cy.min(ny) * pitch + 1);
        if nx != cx {
            carve(&mut free, x0, y0, pitch + corridor, corridor);
        } else {
            carve(&mut free, x0, y0, corridor, pitch + corridor);
        }
        stack.push((nx, ny));
    }
    for _ in 0..((cells * cells) as f64 * loops) as usize {
        let (cx, cy) = (
            rng.random_range(0..cells - 1),
            rng.random_range(0..cells - 1),
        );
        let (x0, y0) = (cx * pitch + 1, cy * pitch + 1);
        if rng.random_bool(0.5) {
            carve(&mut free, x0, y0, pitch + corridor, corridor);
        } else {
            carve(&mut free, x0, y0, corridor, pitch + corridor);
        }
    }
    (size, free)
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let cells: usize = args.get(1).map_or(20, |s| s.parse().unwrap());
    let corridor: usize = args.get(2).map_or(4, |s| s.parse().unwrap());
    let seed: u64 = args.get(3).map_or(1, |s| s.parse().unwrap());
    let policies: Vec<String> = args.get(4).map_or(vec!["gather".into()], |s| {
        s.split(',').map(String::from).collect()
    });
    let loops: f64 = args.get(5).map_or(0.05, |s| s.parse().unwrap());
    let (size, free) = maze(cells, corridor, seed, loops);
    let grid = Grid2::new([size, size], &free).unwrap();
    let solver = FieldSolver::new(
        grid,
        FieldParams {
            pde: Pde::Harmonic,
            ..Default::default()
        },
    )
    .unwrap();
    let field = solver
        .solve(&Target {
            position: [
                (size - 2 - corridor / 2) as f64,
                (size - 2 - corridor / 2) as f64,
            ],
            radius: 10.0,
        })
        .unwrap();
    let world = CellWorld::new(&field, &evenly_spaced(8));
    let mut rng = rand_pcg::Pcg64Mcg::seed_from_u64(seed + 100);
    let freec: Vec<[f64; 2]> = (0..world.cells() as u32)
        .map(|c| world.coords(c).map(|x| x as f64))
        .collect();
    let start: Vec<[f64; 2]> = (0..256)
        .map(|_| freec[rng.random_range(0..freec.len())])
        .collect();
    let lb = world.lower_bound(&world.occupied(start.iter().copied()));
    println!("map {size}² cells {} lb {lb}", world.cells());
    for name in policies {
        let spec = PolicySpec::from_name(&name).unwrap();
        let mut pol = spec.build::<2>().unwrap();
        let mut swarm = Swarm::new(&field, start.clone()).unwrap();
        let params = SimParams {
            motion: Motion::Grid,
            arrival: Arrival::Continue,
            max_steps: 20 * lb as usize + 500,
            ..Default::default()
        };
        let t = Instant::now();
        let out = simulate(
            &field,
            &mut swarm,
            Driver::Policy(pol.as_mut()),
            &params,
            |_, _, _| {},
        )
        .unwrap();
        let n = out.steps.len();
        let all = out.steps_to(1.0);
        println!(
            "{name:>10}: all-in {:?} ratio {:.2} steps {n} reached {} time {:.2}s ({:.2} ms/step)",
            all,
            all.map_or(f64::NAN, |a| a as f64 / lb as f64),
            out.reached,
            t.elapsed().as_secs_f64(),
            1000.0 * t.elapsed().as_secs_f64() / n as f64
        );
    }
}
