//! From steering directions to coil commands (the paper's Section V rig).
//!
//! The rig is a three-axis Helmholtz coil set driven through amplifiers by a DAQ card.
//! Each step's unit direction u (image plane, x right, y down) becomes the field
//!
//! ```text
//! B = quantise( amplitude · M · (ux, uy, 0) + (0, 0, A_osc · sin 2π f t) )
//! ```
//!
//! where M maps image axes to coil axes ([`AxisMapping`]: flips, then a rotation
//! about the out-of-plane axis, or a full 3×3 matrix), the optional oscillating
//! out-of-plane component fights sticking ([`Oscillation`]), and every coil axis is
//! rounded to the DAQ's resolution. Currents follow from the calibration, B = C · I
//! ([`Calibration`], mT per ampere per axis or a 3×3 matrix). A command beyond the
//! field maximum or a current limit is an error naming the step and the axis
//! ([`CoreError::ActuatorLimit`]); nothing is clipped.
//!
//! Time stamps: step k starts at t = k · step_s, with step_s given directly or derived
//! from the robots' speed ([`Timing`]). With an oscillation, each step is written as
//! several samples so the sine is resolved.

use serde::{Deserialize, Serialize};

use crate::error::{CoreError, non_negative, positive};

/// One number for all three coil axes, or one per axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum PerAxis {
    /// The same value on x, y and z.
    Same(f64),
    /// `[x, y, z]`.
    Each([f64; 3]),
}

impl PerAxis {
    /// The three values.
    pub fn values(&self) -> [f64; 3] {
        match *self {
            PerAxis::Same(v) => [v; 3],
            PerAxis::Each(v) => v,
        }
    }
}

/// How image axes map to coil axes: `coil = M · image`. `Default`: identity (coil x
/// along image x, coil y along image y, i.e. downwards; set `flip_y` for a coil frame
/// with y up).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct AxisMapping {
    /// Negate the image x component first.
    pub flip_x: bool,
    /// Negate the image y component first.
    pub flip_y: bool,
    /// Then rotate about the out-of-plane axis by this angle, degrees (from coil x
    /// towards coil y).
    pub rotation_deg: f64,
    /// Or the whole 3×3 matrix, rows = coil axes x, y, z, columns = image x, y, z
    /// (excludes the three keys above).
    pub matrix: Option<[[f64; 3]; 3]>,
}

impl AxisMapping {
    /// The matrix M.
    ///
    /// # Errors
    /// A matrix given together with flips or a rotation, or non-finite entries.
    pub fn matrix(&self) -> Result<[[f64; 3]; 3], CoreError> {
        if let Some(m) = self.matrix {
            if self.flip_x || self.flip_y || self.rotation_deg != 0.0 {
                return Err(CoreError::Actuator(
                    "mapping: give either `matrix` or `flip_x`/`flip_y`/`rotation_deg`".into(),
                ));
            }
            if m.iter().flatten().any(|v| !v.is_finite()) {
                return Err(CoreError::Actuator(
                    "mapping.matrix: entries must be finite".into(),
                ));
            }
            return Ok(m);
        }
        if !self.rotation_deg.is_finite() {
            return Err(CoreError::InvalidParameter {
                name: "mapping.rotation_deg",
                value: self.rotation_deg,
                reason: "must be finite",
            });
        }
        let (s, c) = self.rotation_deg.to_radians().sin_cos();
        let fx = if self.flip_x { -1.0 } else { 1.0 };
        let fy = if self.flip_y { -1.0 } else { 1.0 };
        Ok([
            [c * fx, -s * fy, 0.0],
            [s * fx, c * fy, 0.0],
            [0.0, 0.0, 1.0],
        ])
    }
}

/// An oscillating out-of-plane field against sticking: `bz += amplitude · sin 2π f t`
/// (added along the coil axis that image z maps to).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Oscillation {
    /// Amplitude, mT.
    pub amplitude_mt: f64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
}

/// Coil calibration: B = C · I, mT per ampere. `Default`: 1 mT/A on every axis, 5 A
/// per axis at most.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Calibration {
    /// mT per ampere per axis (the diagonal of C).
    pub mt_per_a: PerAxis,
    /// Or the full matrix C, mT/A (rows = field axes, columns = coil currents;
    /// excludes `mt_per_a`).
    pub matrix: Option<[[f64; 3]; 3]>,
    /// Largest current magnitude per axis, A (default 5 A; `None` only from code:
    /// unlimited).
    pub current_limit_a: Option<PerAxis>,
}

impl Default for Calibration {
    fn default() -> Self {
        Self {
            mt_per_a: PerAxis::Same(1.0),
            matrix: None,
            current_limit_a: Some(PerAxis::Same(DEFAULT_CURRENT_LIMIT_A)),
        }
    }
}

/// The longest step, seconds (about 11 days): beyond it time stamps lose their
/// precision.
pub const MAX_STEP_S: f64 = 1e6;

/// The default current limit per coil axis, A.
pub const DEFAULT_CURRENT_LIMIT_A: f64 = 5.0;

/// The largest condition number accepted for the calibration matrix C: beyond it a
/// small error in C becomes a large error in the currents.
pub const MAX_CALIBRATION_CONDITION: f64 = 1e6;

/// Bytes held per coil sample while a plan is turned into coil commands.
pub const BYTES_PER_SAMPLE: u64 = std::mem::size_of::<CoilSample>() as u64;

/// How long a step lasts. Exactly one of `step_s` and `robot_speed_um_s` may be given;
/// with neither, the scenario's `dt` is used.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Timing {
    /// Seconds per step.
    pub step_s: Option<f64>,
    /// Robot speed under the transport field, µm/s: a step lasts
    /// `step_px · pixel_size_um / robot_speed_um_s`.
    pub robot_speed_um_s: Option<f64>,
    /// µm per pixel (default: the scenario's `pixel_size_um`).
    pub pixel_size_um: Option<f64>,
    /// Pixels moved per step (default: the scenario's `speed`, else 1).
    pub step_px: Option<f64>,
    /// Rows written per step (default 1; with an oscillation, enough for 16 samples
    /// per period).
    pub samples_per_step: Option<usize>,
}

/// What the scenario says about time, for the defaults of [`Timing`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TimeContext {
    /// Seconds per step.
    pub dt: f64,
    /// µm per pixel, if known.
    pub pixel_size_um: Option<f64>,
    /// Pixels per step.
    pub speed_px: f64,
}

impl Default for TimeContext {
    fn default() -> Self {
        Self {
            dt: 1.0,
            pixel_size_um: None,
            speed_px: 1.0,
        }
    }
}

impl Timing {
    /// Seconds per step.
    ///
    /// # Errors
    /// Both or neither way given inconsistently, a missing pixel size, or bad values.
    pub fn step_seconds(&self, ctx: TimeContext) -> Result<f64, CoreError> {
        let s = self.step_seconds_unchecked(ctx)?;
        if !(s.is_finite() && s > 0.0 && s <= MAX_STEP_S) {
            return Err(CoreError::Actuator(format!(
                "time: a step of {s:e} s is not a duration between 0 and {MAX_STEP_S:e} s"
            )));
        }
        Ok(s)
    }

    fn step_seconds_unchecked(&self, ctx: TimeContext) -> Result<f64, CoreError> {
        match (self.step_s, self.robot_speed_um_s) {
            (Some(_), Some(_)) => Err(CoreError::Actuator(
                "time: give either `step_s` or `robot_speed_um_s`, not both".into(),
            )),
            (Some(s), None) => positive("time.step_s", s),
            (None, Some(v)) => {
                let v = positive("time.robot_speed_um_s", v)?;
                let px = self.pixel_size_um.or(ctx.pixel_size_um).ok_or_else(|| {
                    CoreError::Actuator(
                        "time.robot_speed_um_s needs the pixel size: set time.pixel_size_um \
                         or the scenario's pixel_size_um"
                            .into(),
                    )
                })?;
                let px = positive("time.pixel_size_um", px)?;
                let step = positive("time.step_px", self.step_px.unwrap_or(ctx.speed_px))?;
                Ok(step * px / v)
            }
            (None, None) => positive("dt", ctx.dt),
        }
    }
}

/// The actuator: the `[actuator]` section of a scenario, or a `coils` config file.
/// `Default`: the paper's rig, 3 mT transport field, 10 mT maximum, 0.1 mT steps.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ActuatorParams {
    /// In-plane transport field magnitude, mT.
    pub amplitude_mt: f64,
    /// Largest field magnitude per coil axis, mT.
    pub max_mt: f64,
    /// Field resolution per coil axis, mT (0: no quantisation).
    pub resolution_mt: PerAxis,
    /// Image axes to coil axes.
    pub mapping: AxisMapping,
    /// Optional oscillating out-of-plane field.
    pub oscillation: Option<Oscillation>,
    /// Field per current, current limits.
    pub calibration: Calibration,
    /// Step duration and sampling.
    pub time: Timing,
    /// Largest angle, degrees, by which a step's quantised field may point away from
    /// the plan's direction; a step beyond it (e.g. a field rounded to zero) is an
    /// error naming it.
    pub max_angle_error_deg: f64,
}

impl Default for ActuatorParams {
    fn default() -> Self {
        Self {
            amplitude_mt: 3.0,
            max_mt: 10.0,
            resolution_mt: PerAxis::Same(0.1),
            mapping: AxisMapping::default(),
            oscillation: None,
            calibration: Calibration::default(),
            time: Timing::default(),
            max_angle_error_deg: 10.0,
        }
    }
}

/// One row of the coil file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CoilSample {
    /// Plan step this row belongs to.
    pub step: usize,
    /// Time stamp, s.
    pub t_s: f64,
    /// Field per coil axis, mT (quantised).
    pub b_mt: [f64; 3],
    /// Current per coil axis, A.
    pub i_a: [f64; 3],
}

/// A plan turned into coil commands.
#[derive(Debug, Clone, PartialEq)]
pub struct CoilPlan {
    /// The rows, in time order.
    pub samples: Vec<CoilSample>,
    /// Seconds per step.
    pub step_s: f64,
    /// Total duration, s (steps · step_s).
    pub duration_s: f64,
    /// Largest angle between a quantised transport field and the exact one, degrees.
    pub angle_error_max_deg: f64,
    /// Mean of that angle over the steps with a field, degrees.
    pub angle_error_mean_deg: f64,
}

/// A checked actuator, ready to turn plans into coil commands.
#[derive(Debug, Clone)]
pub struct Actuator {
    params: ActuatorParams,
    mapping: [[f64; 3]; 3],
    inverse_calibration: [[f64; 3]; 3],
    resolution: [f64; 3],
    current_limit: Option<[f64; 3]>,
    step_s: f64,
    samples_per_step: usize,
}

const AXES: [char; 3] = ['x', 'y', 'z'];

impl Actuator {
    /// Check `params` and fix the step duration from `time`.
    ///
    /// # Errors
    /// [`CoreError::InvalidParameter`] or [`CoreError::Actuator`] naming the key.
    pub fn new(params: &ActuatorParams, time: TimeContext) -> Result<Self, CoreError> {
        positive("amplitude_mt", params.amplitude_mt)?;
        positive("max_mt", params.max_mt)?;
        if params.amplitude_mt > params.max_mt {
            return Err(CoreError::Actuator(format!(
                "amplitude_mt {} exceeds max_mt {}",
                params.amplitude_mt, params.max_mt
            )));
        }
        let resolution = params.resolution_mt.values();
        for r in resolution {
            non_negative("resolution_mt", r)?;
        }
        let mapping = params.mapping.matrix()?;
        // The image plane must map onto a plane of coil fields: two independent
        // columns, or some plan directions would give no field at all.
        let (c0, c1) = (
            [0, 1, 2].map(|r| mapping[r][0]),
            [0, 1, 2].map(|r| mapping[r][1]),
        );
        let n0 = c0.iter().map(|v| v * v).sum::<f64>().sqrt();
        let n1 = c1.iter().map(|v| v * v).sum::<f64>().sqrt();
        let sine = if n0 > 0.0 && n1 > 0.0 {
            angle_between(c0, c1).sin()
        } else {
            0.0
        };
        if sine.abs() < 1e-6 {
            return Err(CoreError::Actuator(
                "mapping: the image x and y axes map to parallel or zero coil fields, so some \
                 directions would produce no field"
                    .into(),
            ));
        }
        let angle_limit = params.max_angle_error_deg;
        if !(angle_limit.is_finite() && angle_limit > 0.0 && angle_limit <= 180.0) {
            return Err(CoreError::InvalidParameter {
                name: "max_angle_error_deg",
                value: angle_limit,
                reason: "must be an angle in degrees, greater than 0 and at most 180",
            });
        }
        let calibration = match params.calibration.matrix {
            Some(m) => {
                if params.calibration.mt_per_a != PerAxis::Same(1.0) {
                    return Err(CoreError::Actuator(
                        "calibration: give either `matrix` or `mt_per_a`".into(),
                    ));
                }
                m
            }
            None => {
                let d = params.calibration.mt_per_a.values();
                for v in d {
                    positive("calibration.mt_per_a", v)?;
                }
                [[d[0], 0.0, 0.0], [0.0, d[1], 0.0], [0.0, 0.0, d[2]]]
            }
        };
        let inverse_calibration = invert(calibration).ok_or_else(|| {
            CoreError::Actuator("calibration.matrix is singular or not finite".into())
        })?;
        let condition = norm_inf(&calibration) * norm_inf(&inverse_calibration);
        if condition.is_nan() || condition > MAX_CALIBRATION_CONDITION {
            return Err(CoreError::Actuator(format!(
                "calibration.matrix is badly conditioned (condition number {condition:.3e}, \
                 at most {MAX_CALIBRATION_CONDITION:e}): small errors in it would give large \
                 currents"
            )));
        }
        let current_limit = match params.calibration.current_limit_a {
            None => None,
            Some(l) => {
                let l = l.values();
                for v in l {
                    positive("calibration.current_limit_a", v)?;
                }
                Some(l)
            }
        };
        let step_s = params.time.step_seconds(time)?;
        let samples_per_step = match (params.time.samples_per_step, params.oscillation) {
            (Some(0), _) => {
                return Err(CoreError::InvalidParameter {
                    name: "time.samples_per_step",
                    value: 0.0,
                    reason: "must be at least 1",
                });
            }
            (Some(m), None) => m,
            (m, Some(o)) => {
                non_negative("oscillation.amplitude_mt", o.amplitude_mt)?;
                positive("oscillation.frequency_hz", o.frequency_hz)?;
                let needed = (4.0 * o.frequency_hz * step_s).ceil().max(1.0) as usize;
                match m {
                    Some(m) if m < needed => {
                        return Err(CoreError::Actuator(format!(
                            "time.samples_per_step = {m} resolves a {} Hz oscillation with \
                             fewer than 4 samples per period at {step_s} s per step; use at \
                             least {needed}",
                            o.frequency_hz
                        )));
                    }
                    Some(m) => m,
                    None => (16.0 * o.frequency_hz * step_s).ceil().max(1.0) as usize,
                }
            }
            (None, None) => 1,
        };
        Ok(Self {
            params: *params,
            mapping,
            inverse_calibration,
            resolution,
            current_limit,
            step_s,
            samples_per_step,
        })
    }

    /// Seconds per step.
    pub fn step_s(&self) -> f64 {
        self.step_s
    }

    /// Rows written per plan step.
    pub fn samples_per_step(&self) -> usize {
        self.samples_per_step
    }

    /// Bytes [`Actuator::plan`] holds for a plan of `steps` steps (its samples), to be
    /// checked with [`check_memory`](crate::error::check_memory) before planning.
    pub fn estimated_bytes(&self, steps: usize) -> u64 {
        (steps as u64)
            .saturating_mul(self.samples_per_step as u64)
            .saturating_mul(BYTES_PER_SAMPLE)
    }

    /// The exact (unquantised) transport field for the unit image direction `u`, mT.
    pub fn transport<const D: usize>(&self, u: [f64; D]) -> [f64; 3] {
        let mut image = [0.0; 3];
        for (k, v) in u.iter().take(3).enumerate() {
            image[k] = *v;
        }
        mat_vec(&self.mapping, image).map(|b| b * self.params.amplitude_mt)
    }

    fn quantise(&self, b: [f64; 3]) -> [f64; 3] {
        let mut q = b;
        for k in 0..3 {
            let r = self.resolution[k];
            if r > 0.0 {
                q[k] = (b[k] / r).round() * r;
            }
            if q[k] == 0.0 {
                q[k] = 0.0; // no negative zero in the file
            }
        }
        q
    }

    /// Turn a plan (one unit direction, or zero for no field, per step) into coil
    /// commands.
    ///
    /// # Errors
    /// [`CoreError::ActuatorLimit`] for the first sample beyond the field maximum or
    /// a current limit.
    ///
    /// # Example
    /// ```
    /// use swarmsteer_core::actuation::{Actuator, ActuatorParams, TimeContext};
    /// let a = Actuator::new(&ActuatorParams::default(), TimeContext::default()).unwrap();
    /// let angle = 30f64.to_radians();
    /// let coils = a.plan(&[[angle.cos(), angle.sin()]]).unwrap();
    /// // 3 mT at 30°, in 0.1 mT steps: (2.6, 1.5) instead of (2.598…, 1.5).
    /// let b = coils.samples[0].b_mt;
    /// assert!((b[0] - 2.6).abs() < 1e-12 && (b[1] - 1.5).abs() < 1e-12 && b[2] == 0.0);
    /// assert!(coils.angle_error_max_deg > 0.0 && coils.angle_error_max_deg < 0.1);
    /// ```
    pub fn plan<const D: usize>(&self, plan: &[[f64; D]]) -> Result<CoilPlan, CoreError> {
        let m = self.samples_per_step;
        let mut samples = Vec::with_capacity(plan.len().saturating_mul(m).min(1 << 20));
        let (mut err_max, mut err_sum, mut err_n) = (0.0f64, 0.0, 0usize);
        let out_of_plane = [self.mapping[0][2], self.mapping[1][2], self.mapping[2][2]];
        for (step, u) in plan.iter().enumerate() {
            let exact = self.transport(*u);
            let norm = exact.iter().map(|v| v * v).sum::<f64>().sqrt();
            let asked = u.iter().map(|v| v * v).sum::<f64>().sqrt();
            if asked > 0.0 {
                let q = self.quantise(exact);
                let qn = q.iter().map(|v| v * v).sum::<f64>().sqrt();
                let e = if norm > 0.0 && qn > 0.0 {
                    angle_between(exact, q).to_degrees()
                } else {
                    180.0
                };
                if qn == 0.0 || e > self.params.max_angle_error_deg {
                    return Err(CoreError::Actuator(format!(
                        "step {step}: the field for direction ({:.4}, {:.4}) is {} \
                         (max_angle_error_deg = {}); check the mapping and resolution_mt",
                        u[0],
                        u.get(1).copied().unwrap_or(0.0),
                        if qn == 0.0 {
                            "zero after quantisation".to_string()
                        } else {
                            format!("{e:.2}° off")
                        },
                        self.params.max_angle_error_deg
                    )));
                }
                err_max = err_max.max(e);
                err_sum += e;
                err_n += 1;
            }
            for j in 0..m {
                let t = (step as f64 + j as f64 / m as f64) * self.step_s;
                let mut b = exact;
                if let Some(o) = self.params.oscillation {
                    let z = o.amplitude_mt * (std::f64::consts::TAU * o.frequency_hz * t).sin();
                    for k in 0..3 {
                        b[k] += out_of_plane[k] * z;
                    }
                }
                let b = self.quantise(b);
                for k in 0..3 {
                    if b[k].abs() > self.params.max_mt * (1.0 + 1e-12) {
                        return Err(CoreError::ActuatorLimit {
                            step,
                            t_s: t,
                            axis: AXES[k],
                            quantity: "field",
                            value: b[k],
                            limit: self.params.max_mt,
                            unit: "mT",
                        });
                    }
                }
                let i = mat_vec(&self.inverse_calibration, b);
                if let Some(limit) = self.current_limit {
                    for k in 0..3 {
                        if i[k].abs() > limit[k] * (1.0 + 1e-12) {
                            return Err(CoreError::ActuatorLimit {
                                step,
                                t_s: t,
                                axis: AXES[k],
                                quantity: "current",
                                value: i[k],
                                limit: limit[k],
                                unit: "A",
                            });
                        }
                    }
                }
                samples.push(CoilSample {
                    step,
                    t_s: t,
                    b_mt: b,
                    i_a: i,
                });
            }
        }
        Ok(CoilPlan {
            samples,
            step_s: self.step_s,
            duration_s: plan.len() as f64 * self.step_s,
            angle_error_max_deg: err_max,
            angle_error_mean_deg: if err_n > 0 {
                err_sum / err_n as f64
            } else {
                0.0
            },
        })
    }
}

fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|r| m[r][0] * v[0] + m[r][1] * v[1] + m[r][2] * v[2])
}

/// Angle between two vectors, radians (0 if either is zero).
fn angle_between(a: [f64; 3], b: [f64; 3]) -> f64 {
    let cross = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    let c = cross.iter().map(|v| v * v).sum::<f64>().sqrt();
    let d: f64 = (0..3).map(|k| a[k] * b[k]).sum();
    if c == 0.0 && d == 0.0 {
        0.0
    } else {
        c.atan2(d)
    }
}

/// The maximum absolute row sum of a 3×3 matrix.
fn norm_inf(m: &[[f64; 3]; 3]) -> f64 {
    m.iter()
        .map(|r| r.iter().map(|v| v.abs()).sum::<f64>())
        .fold(0.0, f64::max)
}

/// Inverse of a 3×3 matrix (adjugate over determinant); `None` when singular.
fn invert(m: [[f64; 3]; 3]) -> Option<[[f64; 3]; 3]> {
    let cof = |r: usize, c: usize| {
        let (r1, r2) = ((r + 1) % 3, (r + 2) % 3);
        let (c1, c2) = ((c + 1) % 3, (c + 2) % 3);
        m[r1][c1] * m[r2][c2] - m[r1][c2] * m[r2][c1]
    };
    let det = m[0][0] * cof(0, 0) + m[0][1] * cof(0, 1) + m[0][2] * cof(0, 2);
    let scale = m.iter().flatten().fold(0.0f64, |a, v| a.max(v.abs()));
    if !det.is_finite() || det.abs() <= 1e-12 * scale.powi(3) {
        return None;
    }
    let mut inv = [[0.0; 3]; 3];
    for r in 0..3 {
        for c in 0..3 {
            inv[c][r] = cof(r, c) / det;
        }
    }
    Some(inv)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn actuator(p: ActuatorParams) -> Actuator {
        Actuator::new(&p, TimeContext::default()).unwrap()
    }

    #[test]
    fn amplitude_and_quantisation() {
        let a = actuator(ActuatorParams::default());
        let dirs: Vec<[f64; 2]> = (0..360)
            .map(|d| {
                let r = (d as f64).to_radians();
                [r.cos(), r.sin()]
            })
            .collect();
        let c = a.plan(&dirs).unwrap();
        assert_eq!(c.samples.len(), 360);
        for (s, u) in c.samples.iter().zip(&dirs) {
            for k in 0..2 {
                // On the 0.1 mT lattice, within half a step of the exact value.
                let n = s.b_mt[k] / 0.1;
                assert!((n - n.round()).abs() < 1e-9, "{:?}", s.b_mt);
                assert!((s.b_mt[k] - 3.0 * u[k]).abs() <= 0.05 + 1e-12);
            }
            assert_eq!(s.b_mt[2], 0.0);
            assert_eq!(s.i_a, s.b_mt, "1 mT/A by default");
        }
        // Half a step of 0.1 mT on 3 mT: at most about atan(0.05·√2 / 3) ≈ 1.35°.
        assert!(c.angle_error_max_deg > 0.3 && c.angle_error_max_deg < 1.36);
        assert!(c.angle_error_mean_deg < c.angle_error_max_deg);
        assert_eq!(c.duration_s, 360.0);
    }

    #[test]
    fn mapping_flips_and_rotates() {
        let flip = actuator(ActuatorParams {
            mapping: AxisMapping {
                flip_y: true,
                ..AxisMapping::default()
            },
            ..ActuatorParams::default()
        });
        let b = flip.plan(&[[0.0, 1.0]]).unwrap().samples[0].b_mt;
        assert_eq!(b, [0.0, -3.0, 0.0], "image down is coil −y");
        let rot = actuator(ActuatorParams {
            mapping: AxisMapping {
                rotation_deg: 90.0,
                ..AxisMapping::default()
            },
            ..ActuatorParams::default()
        });
        let b = rot.plan(&[[1.0, 0.0]]).unwrap().samples[0].b_mt;
        assert!(b[0].abs() < 1e-12 && (b[1] - 3.0).abs() < 1e-12, "{b:?}");
        let swap = actuator(ActuatorParams {
            mapping: AxisMapping {
                matrix: Some([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
                ..AxisMapping::default()
            },
            ..ActuatorParams::default()
        });
        let b = swap.plan(&[[0.6, 0.8]]).unwrap().samples[0].b_mt;
        assert!(
            (b[0] - 2.4).abs() < 1e-12 && (b[1] - 1.8).abs() < 1e-12,
            "{b:?}"
        );
    }

    #[test]
    fn calibration_gives_currents() {
        let a = actuator(ActuatorParams {
            calibration: Calibration {
                mt_per_a: PerAxis::Each([2.0, 0.5, 1.0]),
                ..Calibration::default()
            },
            ..ActuatorParams::default()
        });
        let s = a.plan(&[[0.6, 0.8]]).unwrap().samples[0];
        assert!((s.i_a[0] - 0.9).abs() < 1e-12 && (s.i_a[1] - 4.8).abs() < 1e-12);
        let m = [[2.0, 0.1, 0.0], [0.0, 1.0, 0.2], [0.3, 0.0, 1.5]];
        let a = actuator(ActuatorParams {
            calibration: Calibration {
                matrix: Some(m),
                ..Calibration::default()
            },
            ..ActuatorParams::default()
        });
        let s = a.plan(&[[0.6, 0.8]]).unwrap().samples[0];
        let back = mat_vec(&m, s.i_a);
        for k in 0..3 {
            assert!((back[k] - s.b_mt[k]).abs() < 1e-12, "C·I = B");
        }
    }

    #[test]
    fn limits_are_errors_naming_step_and_axis() {
        let a = actuator(ActuatorParams {
            calibration: Calibration {
                mt_per_a: PerAxis::Same(1.0),
                current_limit_a: Some(PerAxis::Each([5.0, 2.0, 5.0])),
                ..Calibration::default()
            },
            ..ActuatorParams::default()
        });
        let e = a.plan(&[[1.0, 0.0], [0.0, 1.0]]).unwrap_err();
        assert!(
            matches!(
                e,
                CoreError::ActuatorLimit {
                    step: 1,
                    axis: 'y',
                    quantity: "current",
                    ..
                }
            ),
            "{e}"
        );
        assert!(e.to_string().contains("step 1") && e.to_string().contains("axis y"));
        let a = actuator(ActuatorParams {
            amplitude_mt: 3.0,
            max_mt: 3.5,
            oscillation: Some(Oscillation {
                amplitude_mt: 1.0,
                frequency_hz: 1.0,
            }),
            mapping: AxisMapping {
                matrix: Some([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 1.0, 1.0]]),
                ..AxisMapping::default()
            },
            ..ActuatorParams::default()
        });
        let e = a.plan(&[[0.0, 1.0]]).unwrap_err();
        assert!(
            matches!(e, CoreError::ActuatorLimit { axis: 'z', .. }),
            "{e}"
        );
        assert!(
            Actuator::new(
                &ActuatorParams {
                    amplitude_mt: 12.0,
                    ..ActuatorParams::default()
                },
                TimeContext::default()
            )
            .is_err()
        );
    }

    #[test]
    fn oscillation_is_resolved_in_time() {
        let a = Actuator::new(
            &ActuatorParams {
                oscillation: Some(Oscillation {
                    amplitude_mt: 1.0,
                    frequency_hz: 2.0,
                }),
                resolution_mt: PerAxis::Same(0.0),
                ..ActuatorParams::default()
            },
            TimeContext {
                dt: 0.5,
                ..TimeContext::default()
            },
        )
        .unwrap();
        let c = a.plan(&[[1.0, 0.0], [-1.0, 0.0]]).unwrap();
        assert_eq!(
            c.samples.len(),
            2 * 16,
            "16 samples per period, one period per step"
        );
        let peak = c.samples.iter().map(|s| s.b_mt[2]).fold(0.0, f64::max);
        assert!((peak - 1.0).abs() < 1e-9, "{peak}");
        assert_eq!(c.samples[16].step, 1);
        assert!((c.samples[16].t_s - 0.5).abs() < 1e-12);
        assert_eq!(c.samples[16].b_mt[0], -3.0);
    }

    #[test]
    fn the_default_current_limit_is_five_amperes() {
        let a = actuator(ActuatorParams {
            amplitude_mt: 6.0,
            max_mt: 10.0,
            ..ActuatorParams::default()
        });
        let e = a.plan(&[[1.0, 0.0]]).unwrap_err();
        assert!(
            matches!(e, CoreError::ActuatorLimit { quantity: "current", limit, .. } if limit == 5.0),
            "{e}"
        );
        assert!(e.to_string().contains("exceeds the limit 5 A"), "{e}");
        // 3 mT at 1 mT/A is 3 A: within the default limit.
        assert!(
            actuator(ActuatorParams::default())
                .plan(&[[1.0, 0.0]])
                .is_ok()
        );
    }

    #[test]
    fn singular_and_badly_conditioned_calibrations_are_refused() {
        let with = |m| ActuatorParams {
            calibration: Calibration {
                matrix: Some(m),
                ..Calibration::default()
            },
            ..ActuatorParams::default()
        };
        let singular = [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        let e = Actuator::new(&with(singular), TimeContext::default()).unwrap_err();
        assert!(e.to_string().contains("singular"), "{e}");
        let ill = [[1.0, 1.0, 0.0], [1.0, 1.0 + 1e-9, 0.0], [0.0, 0.0, 1.0]];
        let e = Actuator::new(&with(ill), TimeContext::default()).unwrap_err();
        assert!(e.to_string().contains("badly conditioned"), "{e}");
        let fine = [[1.0, 0.2, 0.0], [0.1, 0.9, 0.0], [0.0, 0.0, 1.0]];
        assert!(Actuator::new(&with(fine), TimeContext::default()).is_ok());
    }

    #[test]
    fn a_field_that_does_not_point_where_the_plan_says_is_an_error() {
        let zero = ActuatorParams {
            mapping: AxisMapping {
                matrix: Some([[0.0; 3]; 3]),
                ..AxisMapping::default()
            },
            ..ActuatorParams::default()
        };
        let e = Actuator::new(&zero, TimeContext::default()).unwrap_err();
        assert!(e.to_string().contains("no field"), "{e}");
        // 3 mT rounded to 100 mT steps is no field at all.
        let coarse = actuator(ActuatorParams {
            resolution_mt: PerAxis::Same(100.0),
            ..ActuatorParams::default()
        });
        let e = coarse.plan(&[[1.0, 0.0]]).unwrap_err().to_string();
        assert!(
            e.contains("step 0") && e.contains("zero after quantisation"),
            "{e}"
        );
        // 1 mT steps turn a 3 mT field at 10° by more than 5°.
        let rough = actuator(ActuatorParams {
            resolution_mt: PerAxis::Same(1.0),
            max_angle_error_deg: 5.0,
            ..ActuatorParams::default()
        });
        let a = 10f64.to_radians();
        let e = rough
            .plan(&[[1.0, 0.0], [a.cos(), a.sin()]])
            .unwrap_err()
            .to_string();
        assert!(e.contains("step 1") && e.contains("off"), "{e}");
        // A zero direction (no field) is fine.
        assert!(
            actuator(ActuatorParams::default())
                .plan(&[[0.0, 0.0]])
                .is_ok()
        );
    }

    #[test]
    fn the_memory_of_a_plan_is_known_before_planning() {
        let a = Actuator::new(
            &ActuatorParams {
                oscillation: Some(Oscillation {
                    amplitude_mt: 1.0,
                    frequency_hz: 1e5,
                }),
                ..ActuatorParams::default()
            },
            TimeContext::default(),
        )
        .unwrap();
        assert_eq!(a.samples_per_step(), 1_600_000);
        let bytes = a.estimated_bytes(4000);
        assert_eq!(bytes, 4000 * 1_600_000 * BYTES_PER_SAMPLE);
        assert!(
            crate::error::check_memory(|| "the coil plan".into(), bytes, 8_000_000_000).is_err()
        );
    }

    #[test]
    fn time_from_robot_speed() {
        let t = Timing {
            robot_speed_um_s: Some(20.0),
            ..Timing::default()
        };
        let ctx = TimeContext {
            dt: 1.0,
            pixel_size_um: Some(5.0),
            speed_px: 2.0,
        };
        assert!((t.step_seconds(ctx).unwrap() - 0.5).abs() < 1e-12);
        let e = t.step_seconds(TimeContext::default()).unwrap_err();
        assert!(e.to_string().contains("pixel"), "{e}");
        let both = Timing {
            step_s: Some(1.0),
            ..t
        };
        assert!(both.step_seconds(ctx).is_err());
        // A step that overflows, or lasts longer than time stamps can say, is refused.
        let overflow = Timing {
            robot_speed_um_s: Some(1.6e-309),
            pixel_size_um: Some(3.3e71),
            ..Timing::default()
        };
        let e = overflow.step_seconds(ctx).unwrap_err();
        assert!(e.to_string().contains("not a duration"), "{e}");
        let long = Timing {
            step_s: Some(1e7),
            ..Timing::default()
        };
        assert!(long.step_seconds(ctx).is_err());
    }
}
