//! Plans and coil files: the CSV a rig plays.
//!
//! # The plan file
//! `plan.csv` has the header `step,angle_rad,ux,uy` and one row per step: the step
//! number (0, 1, 2, … in order), the angle `atan2(uy, ux)` in radians (x right, y
//! down) and the unit direction `(ux, uy)`. A row `(0, 0)` with angle 0 means no field
//! at that step. [`parse_plan`] checks every column: the steps must count up from 0
//! without gaps or repeats, the numbers must be finite, the direction a unit vector
//! (within 10⁻⁶) or exactly zero, and the angle must agree with it (within 10⁻⁶ rad,
//! modulo 2π), so a file cut off in the middle of a number or edited by hand in one
//! column only is caught.
//!
//! # The coil file
//! CSV with the header [`COILS_HEADER`] and one row per sample in time order, six
//! decimals: the time stamp in seconds, the field per coil axis (mT) and the currents
//! that produce it (A). See [`write_coils`].

use std::path::Path;

use crate::IoError;

/// The header of the plan file.
pub const PLAN_HEADER: &str = "step,angle_rad,ux,uy";

/// The header of the coil file.
pub const COILS_HEADER: &str = "t_s,bx_mT,by_mT,bz_mT,ix_A,iy_A,iz_A";

/// How far a direction's length may be from 1, and its angle from `atan2(uy, ux)`.
const TOLERANCE: f64 = 1e-6;

/// One row of the coil file: time stamp (s), field per coil axis (mT), currents (A).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CoilRow {
    /// Time stamp, seconds from the start of the plan.
    pub t_s: f64,
    /// Field per coil axis, mT.
    pub b_mt: [f64; 3],
    /// Current per coil axis, A.
    pub i_a: [f64; 3],
}

/// Write `plan` (one unit direction, or zero for no field, per step) as a plan file;
/// the file is written whole or not at all.
///
/// # Errors
/// [`IoError::Write`] naming the file.
pub fn write_plan(path: &Path, plan: &[[f64; 2]]) -> Result<(), IoError> {
    crate::write_atomic(path, |w| w.write_all(format_plan(plan).as_bytes()))
}

/// The text of the plan file of `plan` (as [`write_plan`] writes it), for callers
/// that send it elsewhere than to a file (a download from the live viewer).
///
/// # Example
/// ```
/// let text = swarmsteer_io::plan::format_plan(&[[1.0, 0.0], [0.0, 0.0]]);
/// assert_eq!(text, "step,angle_rad,ux,uy\n0,0,1,0\n1,0,0,0\n");
/// let back = swarmsteer_io::parse_plan(&text, std::path::Path::new("plan.csv")).unwrap();
/// assert_eq!(back, [[1.0, 0.0], [0.0, 0.0]]);
/// ```
pub fn format_plan(plan: &[[f64; 2]]) -> String {
    use std::fmt::Write as _;
    let mut out = String::with_capacity(24 + 48 * plan.len());
    out.push_str(PLAN_HEADER);
    out.push('\n');
    for (i, [ux, uy]) in plan.iter().enumerate() {
        // (Writing to a String cannot fail.)
        let _ = writeln!(out, "{i},{},{ux},{uy}", uy.atan2(*ux));
    }
    out
}

/// Read a plan file (see the [module docs](self)).
///
/// # Errors
/// [`IoError::Read`] / [`IoError::IsFolder`] when the file cannot be read,
/// [`IoError::Plan`] naming the line and the column at fault.
pub fn read_plan(path: &Path) -> Result<Vec<[f64; 2]>, IoError> {
    if path.is_dir() {
        return Err(IoError::IsFolder {
            what: "plan",
            path: path.to_path_buf(),
        });
    }
    let bytes = std::fs::read(path).map_err(|source| IoError::Read {
        what: "plan",
        path: path.to_path_buf(),
        source,
    })?;
    let text = String::from_utf8(bytes).map_err(|e| IoError::Plan {
        path: path.to_path_buf(),
        line: None,
        reason: format!("not UTF-8 text (byte {})", e.utf8_error().valid_up_to()),
    })?;
    parse_plan(&text, path)
}

/// Parse the text of a plan file; `path` only names the file in errors.
///
/// # Errors
/// [`IoError::Plan`] naming the line and the column at fault.
///
/// # Example
/// ```
/// use std::path::Path;
/// let plan = swarmsteer_io::parse_plan("step,angle_rad,ux,uy\n0,0,1,0\n1,1.5707963267948966,0,1\n", Path::new("p.csv"))?;
/// assert_eq!(plan, [[1.0, 0.0], [0.0, 1.0]]);
/// let e = swarmsteer_io::parse_plan("step,angle_rad,ux,uy\n0,3.1,1,0\n", Path::new("p.csv")).unwrap_err();
/// assert!(e.to_string().starts_with("plan 'p.csv' line 2: angle_rad 3.1 disagrees"), "{e}");
/// # Ok::<(), swarmsteer_io::IoError>(())
/// ```
pub fn parse_plan(text: &str, path: &Path) -> Result<Vec<[f64; 2]>, IoError> {
    let fail = |line: Option<usize>, reason: String| IoError::Plan {
        path: path.to_path_buf(),
        line,
        reason,
    };
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty());
    match lines.next() {
        Some((_, h)) if h == PLAN_HEADER => {}
        _ => {
            return Err(fail(
                None,
                format!("the first line must be the header '{PLAN_HEADER}'"),
            ));
        }
    }
    let mut plan = Vec::new();
    for (n, line) in lines {
        let cols: Vec<&str> = line.split(',').map(str::trim).collect();
        if cols.len() != 4 {
            return Err(fail(
                Some(n),
                format!("expected 4 columns, found {}", cols.len()),
            ));
        }
        let step: u64 = cols[0].parse().map_err(|_| {
            fail(
                Some(n),
                format!("step '{}' is not a whole number ≥ 0", cols[0]),
            )
        })?;
        if step != plan.len() as u64 {
            return Err(fail(
                Some(n),
                format!(
                    "step {step} out of order: expected step {} (steps count up from 0, one row each)",
                    plan.len()
                ),
            ));
        }
        let num = |i: usize, what: &str| -> Result<f64, IoError> {
            cols[i]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    fail(
                        Some(n),
                        format!("{what} '{}' is not a finite number", cols[i]),
                    )
                })
        };
        let (angle, ux, uy) = (num(1, "angle_rad")?, num(2, "ux")?, num(3, "uy")?);
        if let Some(reason) = direction_problem(ux, uy) {
            return Err(fail(Some(n), reason));
        }
        if ux == 0.0 && uy == 0.0 {
            if angle != 0.0 {
                return Err(fail(
                    Some(n),
                    format!("a zero direction (no field) must have angle_rad 0, found {angle}"),
                ));
            }
        } else {
            let diff = (angle - uy.atan2(ux)).rem_euclid(std::f64::consts::TAU);
            if diff.min(std::f64::consts::TAU - diff) > TOLERANCE {
                return Err(fail(
                    Some(n),
                    format!(
                        "angle_rad {angle} disagrees with the direction ({ux}, {uy}), whose angle is {}",
                        uy.atan2(ux)
                    ),
                ));
            }
        }
        plan.push([ux, uy]);
    }
    if plan.is_empty() {
        return Err(fail(None, "no steps".to_string()));
    }
    Ok(plan)
}

/// What is wrong with the plan direction `(ux, uy)`, if anything: it must be finite
/// and a unit vector (within 10⁻⁶) or exactly zero (no field).
fn direction_problem(ux: f64, uy: f64) -> Option<String> {
    if !(ux.is_finite() && uy.is_finite()) {
        return Some(format!("direction ({ux}, {uy}) is not finite"));
    }
    let norm = ux.hypot(uy);
    (norm != 0.0 && (norm - 1.0).abs() > TOLERANCE).then(|| {
        format!(
            "direction ({ux}, {uy}) has length {norm}, not 1 (a unit vector, or 0,0 for no field)"
        )
    })
}

/// Check a plan given as directions (not read from a file): at least one step, and
/// every direction finite and a unit vector (within 10⁻⁶) or exactly zero; `source`
/// names the plan in errors, which name the step.
///
/// # Errors
/// [`IoError::Plan`] for the first bad step.
///
/// ```
/// use std::path::Path;
/// swarmsteer_io::check_plan(&[[1.0, 0.0], [0.0, 0.0]], Path::new("<array>"))?;
/// let e = swarmsteer_io::check_plan(&[[1.0, 0.0], [0.5, 0.5]], Path::new("<array>")).unwrap_err();
/// assert!(e.to_string().starts_with("plan '<array>': step 1: direction (0.5, 0.5) has length"), "{e}");
/// # Ok::<(), swarmsteer_io::IoError>(())
/// ```
pub fn check_plan(plan: &[[f64; 2]], source: &Path) -> Result<(), IoError> {
    let fail = |reason: String| IoError::Plan {
        path: source.to_path_buf(),
        line: None,
        reason,
    };
    if plan.is_empty() {
        return Err(fail("no steps".to_string()));
    }
    for (k, &[ux, uy]) in plan.iter().enumerate() {
        if let Some(reason) = direction_problem(ux, uy) {
            return Err(fail(format!("step {k}: {reason}")));
        }
    }
    Ok(())
}

/// Write coil rows as the coil file (see the [module docs](self)); the file is written
/// whole or not at all.
///
/// # Errors
/// [`IoError::Write`] naming the file.
pub fn write_coils(path: &Path, rows: impl IntoIterator<Item = CoilRow>) -> Result<(), IoError> {
    crate::write_atomic(path, |w| {
        writeln!(w, "{COILS_HEADER}")?;
        for r in rows {
            let [bx, by, bz] = r.b_mt;
            let [ix, iy, iz] = r.i_a;
            writeln!(
                w,
                "{:.6},{bx:.6},{by:.6},{bz:.6},{ix:.6},{iy:.6},{iz:.6}",
                r.t_s
            )?;
        }
        Ok(())
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(body: &str) -> Result<Vec<[f64; 2]>, IoError> {
        parse_plan(&format!("{PLAN_HEADER}\n{body}"), Path::new("p.csv"))
    }

    fn err(body: &str) -> String {
        parse(body).unwrap_err().to_string()
    }

    #[test]
    fn written_plans_read_back_exactly() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("plan.csv");
        let plan: Vec<[f64; 2]> = (0..50)
            .map(|k| {
                let a = k as f64 * 0.37 - 3.0;
                [a.cos(), a.sin()]
            })
            .chain([[0.0, 0.0], [-1.0, 0.0]])
            .collect();
        write_plan(&p, &plan).unwrap();
        assert_eq!(read_plan(&p).unwrap(), plan);
    }

    #[test]
    fn every_column_is_checked() {
        assert!(err("abc,0,1,0\n").contains("step 'abc'"));
        assert!(err("-1,0,1,0\n").contains("step '-1'"));
        assert!(err("0,0,1,0\n0,0,1,0\n").contains("line 3: step 0 out of order"));
        assert!(err("0,0,1,0\n2,0,1,0\n").contains("expected step 1"));
        assert!(err("0,NaN,1,0\n").contains("angle_rad 'NaN'"));
        assert!(err("0,0,NaN,0\n").contains("ux 'NaN'"));
        assert!(err("0,0,1,abc\n").contains("uy 'abc'"));
        assert!(err("0,1.0,1,0\n").contains("disagrees"));
        assert!(err("0,0,0.5,0\n").contains("length 0.5"));
        assert!(err("0,0,2,0\n").contains("length 2"));
        assert!(err("0,1,0,0\n").contains("zero direction"));
        // A row cut off in the middle of a number.
        assert!(err("0,0.7853981633974483,0.7071067811865476,0.70\n").contains("length"));
        assert!(err("0,0.785398,0.7071\n").contains("4 columns"));
        assert!(parse("").unwrap_err().to_string().contains("no steps"));
        assert!(
            parse_plan("0,0,1,0\n", Path::new("p.csv"))
                .unwrap_err()
                .to_string()
                .contains("header")
        );
    }

    #[test]
    fn angles_agree_modulo_a_full_turn_and_a_bom_is_accepted() {
        let pi = std::f64::consts::PI;
        assert_eq!(
            parse(&format!("0,{pi},-1,0\n1,{},-1,0\n", -pi))
                .unwrap()
                .len(),
            2
        );
        let text = format!("\u{feff}{PLAN_HEADER}\n0,0,1,0\n");
        assert_eq!(parse_plan(&text, Path::new("p.csv")).unwrap(), [[1.0, 0.0]]);
        assert_eq!(parse("0,0,0,0\n").unwrap(), [[0.0, 0.0]]);
    }

    #[test]
    fn coil_rows_have_six_decimals_under_the_header() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("coils.csv");
        let row = CoilRow {
            t_s: 0.5,
            b_mt: [3.0, -0.1, 0.0],
            i_a: [1.5, -0.05, 0.0],
        };
        write_coils(&p, [row]).unwrap();
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            format!(
                "{COILS_HEADER}\n0.500000,3.000000,-0.100000,0.000000,1.500000,-0.050000,0.000000\n"
            )
        );
    }
}
