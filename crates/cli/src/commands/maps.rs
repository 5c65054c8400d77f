//! `swarmsteer maps`: seeded vessel trees and mazes as PNG maps, with scenarios.

use std::path::{Component, Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use serde_json::json;
use swarmsteer_core::maps::{GeneratedMap, maze, vessel};
use swarmsteer_io::{MapImage, save_map_png};

use crate::cli::{MapKind, MapOutput, MapsArgs, RobotsArg};

/// Generate the map, write it and, if asked, its scenario.
pub fn run(args: &MapsArgs) -> Result<()> {
    let (common, default_robots) = match &args.kind {
        MapKind::Vessel(a) => (&a.common, RobotsArg::Tips),
        MapKind::Maze(a) => (&a.common, RobotsArg::Uniform),
    };
    let robots = common.robots.unwrap_or(default_robots);
    check_outputs(common)?;
    if common.scenario.is_some() && common.count == 0 {
        bail!("--count must be at least 1 (the scenario needs robots)");
    }
    if !(common.target_radius.is_finite() && common.target_radius >= 0.0) {
        bail!(
            "--target-radius must be a finite number ≥ 0, found {}",
            common.target_radius
        );
    }

    let t0 = Instant::now();
    let map = match &args.kind {
        MapKind::Vessel(_) => vessel(common.size, common.seed),
        MapKind::Maze(a) => maze(common.size, common.seed, a.corridor, a.loops),
    }
    .context("cannot generate the map")?;
    let generate_s = t0.elapsed().as_secs_f64();

    let image = MapImage {
        width: map.canvas.width,
        height: map.canvas.height,
        free: map.canvas.free.clone(),
    };
    if let Some(dir) = common.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir)
            .with_context(|| format!("cannot create the folder '{}'", dir.display()))?;
    }
    save_map_png(&common.out, &image)?;
    let free = map.canvas.free_count();
    if !common.json {
        outln!(
            "wrote {} ({}, {}×{}, {} free pixels, {} tips, target ({}, {}); generated in {:.3} s)",
            common.out.display(),
            map.name,
            map.canvas.width,
            map.canvas.height,
            free,
            map.tips.len(),
            map.target[0],
            map.target[1],
            generate_s
        );
    }
    if let Some(path) = &common.scenario {
        write_scenario(path, &map, common, robots)?;
        if !common.json {
            let place = match robots {
                RobotsArg::Tips => "at the tips",
                RobotsArg::Uniform => "uniform over the free pixels",
            };
            outln!("wrote {} ({} robots {place})", path.display(), common.count);
        }
    }
    if common.json {
        let summary = json!({
            "name": map.name,
            "width": map.canvas.width,
            "height": map.canvas.height,
            "free_pixels": free,
            "tips": map.tips.len(),
            "target": map.target,
            "target_radius": common.target_radius,
            "map": common.out,
            "scenario": common.scenario,
            "generate_s": generate_s,
        });
        outln!("{summary}");
    }
    Ok(())
}

/// Refuse to overwrite the PNG or the scenario without `--force`, before any work.
fn check_outputs(common: &MapOutput) -> Result<()> {
    if common.scenario.as_ref() == Some(&common.out) {
        bail!(
            "--out and --scenario name the same file '{}'",
            common.out.display()
        );
    }
    if common.force {
        return Ok(());
    }
    let existing: Vec<String> = std::iter::once(&common.out)
        .chain(&common.scenario)
        .filter(|p| p.exists())
        .map(|p| p.display().to_string())
        .collect();
    if !existing.is_empty() {
        bail!(
            "refusing to overwrite existing output: {} (pass --force to overwrite)",
            existing.join(", ")
        );
    }
    Ok(())
}

/// Write the scenario for `map` (already saved at `common.out`) to `path`.
fn write_scenario(
    path: &Path,
    map: &GeneratedMap,
    common: &MapOutput,
    robots: RobotsArg,
) -> Result<()> {
    let points = match robots {
        RobotsArg::Tips => map.robots_at_tips(common.count, common.seed),
        RobotsArg::Uniform => map.robots_uniform(common.count, common.seed, common.target_radius),
    };
    if points.is_empty() {
        bail!(
            "map '{}' has no place for robots {} (try --robots uniform or a smaller --target-radius)",
            map.name,
            match robots {
                RobotsArg::Tips => "at its tips: it has none",
                RobotsArg::Uniform => "outside the target radius",
            }
        );
    }
    let dir = path
        .parent()
        .filter(|d| !d.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir)
        .with_context(|| format!("cannot create the folder '{}'", dir.display()))?;
    let map_path = relative_path(&common.out, dir);
    let name = path
        .file_stem()
        .map_or_else(|| map.name.clone(), |s| s.to_string_lossy().into_owned());
    let int = |p: [f64; 2]| p.map(|v| v as i64);
    let scenario = json!({
        "name": name,
        "map": map_path.to_string_lossy().replace('\\', "/"),
        "target": int(map.target),
        "target_radius": common.target_radius,
        "spawn": { "points": points.iter().map(|&p| int(p)).collect::<Vec<_>>() },
        "speed": 1.0,
        "max_steps": common.max_steps,
        "noise": 0.0,
        "dt": 1.0,
        "seed": common.seed,
    });
    let text = serde_json::to_string_pretty(&scenario)? + "\n";
    swarmsteer_io::write_atomic(path, |w| w.write_all(text.as_bytes()))
        .with_context(|| format!("cannot write the scenario '{}'", path.display()))
}

/// `file` relative to the folder `dir` (both resolved against the current folder);
/// the absolute path when they share no root.
fn relative_path(file: &Path, dir: &Path) -> PathBuf {
    let absolute = |p: &Path| {
        std::path::absolute(p)
            .ok()
            .and_then(|a| a.canonicalize().ok().or(Some(a)))
    };
    let (Some(file), Some(dir)) = (absolute(file), absolute(dir)) else {
        return file.to_path_buf();
    };
    let (f, d): (Vec<Component>, Vec<Component>) =
        (file.components().collect(), dir.components().collect());
    let common = f.iter().zip(&d).take_while(|(a, b)| a == b).count();
    if common == 0 {
        return file;
    }
    let mut rel = PathBuf::new();
    for _ in common..d.len() {
        rel.push("..");
    }
    for c in &f[common..] {
        rel.push(c);
    }
    rel
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn relative_paths() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().canonicalize().unwrap();
        std::fs::create_dir_all(base.join("a/b")).unwrap();
        std::fs::create_dir_all(base.join("c")).unwrap();
        std::fs::write(base.join("a/b/m.png"), b"").unwrap();
        assert_eq!(
            relative_path(&base.join("a/b/m.png"), &base.join("a/b")),
            Path::new("m.png")
        );
        assert_eq!(
            relative_path(&base.join("a/b/m.png"), &base.join("c")),
            Path::new("../a/b/m.png")
        );
    }
}
