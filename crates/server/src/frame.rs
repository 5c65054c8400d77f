//! The binary frames of the WebSocket `/api/ws`: one message per simulation tick with
//! every robot's position and state.
//!
//! All numbers little-endian; a frame of `n` robots has `HEADER_BYTES + 5·n` bytes:
//!
//! | offset | type | meaning |
//! |---|---|---|
//! | 0 | u32 | magic [`MAGIC`] (`"SWF1"`) |
//! | 4 | u32 | step (steps taken since the last reset) |
//! | 8 | u32 | robots `n` |
//! | 12 | u32 | robots arrived (in the target) |
//! | 16 | f32 | common direction ux (x right) |
//! | 20 | f32 | common direction uy (y down); (0, 0) = no field |
//! | 24 | u32 | field version: changes whenever the field is re-solved or the map edited |
//! | 28 | u32 | state version: changes with any setting (policy, speed, play/pause, ...) |
//! | 32 | u32 | map width `W`, pixels |
//! | 36 | u32 | map height `H`, pixels |
//! | 40 | u8 | flags: bit 0 running, bit 1 read-only viewer |
//! | 41 | 3 bytes | zero |
//! | 44 | 3 × f32 | the coil field B this direction becomes, mT per coil axis (x, y, z); NaN when the actuator cannot produce it |
//! | 56 | n × (u16, u16) | positions, quantised: `qx = round((x + ½)·65535 / W)`, `qy` likewise with `H` |
//! | 56 + 4n | n × u8 | states: 0 active, 1 arrived, 2 unreachable (cut off from the target), 3 stuck |
//!
//! A position is decoded as `x = qx·W / 65535 − ½`: the quantisation step is
//! `W / 65535` pixels (under 0.02 px on a 1024-pixel map). Pixel centres sit at
//! integer coordinates, so every position of a robot in the map lies in
//! `[−½, W − ½]`; anything outside is clamped.

use swarmsteer_core::sim::RobotState;

/// The first four bytes of every frame, `"SWF1"` read as a little-endian u32.
pub const MAGIC: u32 = u32::from_le_bytes(*b"SWF1");

/// Bytes before the positions.
pub const HEADER_BYTES: usize = 56;

/// The state code of a robot in a frame.
pub fn state_code(s: RobotState) -> u8 {
    match s {
        RobotState::Active => 0,
        RobotState::Arrived => 1,
        RobotState::Unreachable => 2,
        RobotState::Stuck => 3,
    }
}

/// Everything a frame carries besides the robots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameHeader {
    /// Steps since the last reset.
    pub step: u32,
    /// Robots arrived.
    pub reached: u32,
    /// Common direction.
    pub direction: [f64; 2],
    /// The coil field of the direction, mT (NaN when the actuator cannot produce it).
    pub b_mt: [f64; 3],
    /// Changes whenever the field changes.
    pub field_version: u32,
    /// Changes with any setting.
    pub state_version: u32,
    /// Map size, pixels.
    pub size: [usize; 2],
    /// Whether the simulation is running.
    pub running: bool,
    /// Whether the viewer is read-only.
    pub read_only: bool,
}

/// Encode one frame (see the [module docs](self)). `states` gives each robot's
/// state code ([`state_code`]) and must be as long as `positions`.
pub fn encode(header: &FrameHeader, positions: &[[f64; 2]], states: &[u8]) -> Vec<u8> {
    let n = positions.len();
    let mut out = Vec::with_capacity(HEADER_BYTES + 5 * n);
    let u32s = [
        MAGIC,
        header.step,
        n as u32,
        header.reached,
        (header.direction[0] as f32).to_bits(),
        (header.direction[1] as f32).to_bits(),
        header.field_version,
        header.state_version,
        header.size[0] as u32,
        header.size[1] as u32,
    ];
    for v in u32s {
        out.extend_from_slice(&v.to_le_bytes());
    }
    let flags = u8::from(header.running) | (u8::from(header.read_only) << 1);
    out.extend_from_slice(&[flags, 0, 0, 0]);
    for b in header.b_mt {
        out.extend_from_slice(&(b as f32).to_le_bytes());
    }
    let scale = [
        65535.0 / header.size[0].max(1) as f64,
        65535.0 / header.size[1].max(1) as f64,
    ];
    for p in positions {
        for k in 0..2 {
            let q = ((p[k] + 0.5) * scale[k]).round();
            // NaN (never produced by the simulation) becomes 0.
            let q = if q.is_nan() {
                0.0
            } else {
                q.clamp(0.0, 65535.0)
            };
            out.extend_from_slice(&(q as u16).to_le_bytes());
        }
    }
    out.extend((0..n).map(|i| states.get(i).copied().unwrap_or(0)));
    out
}

/// Decode a frame made by [`encode`]: the header, the positions and the state codes
/// (for tests and for clients written in Rust). `None` when the bytes are not a
/// whole frame.
pub fn decode(bytes: &[u8]) -> Option<(FrameHeader, Vec<[f64; 2]>, Vec<u8>)> {
    let u32_at = |o: usize| -> Option<u32> {
        Some(u32::from_le_bytes(bytes.get(o..o + 4)?.try_into().ok()?))
    };
    if u32_at(0)? != MAGIC {
        return None;
    }
    let n = u32_at(8)? as usize;
    if bytes.len() != HEADER_BYTES + 5 * n {
        return None;
    }
    let size = [u32_at(32)? as usize, u32_at(36)? as usize];
    let flags = bytes[40];
    let header = FrameHeader {
        step: u32_at(4)?,
        reached: u32_at(12)?,
        direction: [
            f64::from(f32::from_bits(u32_at(16)?)),
            f64::from(f32::from_bits(u32_at(20)?)),
        ],
        field_version: u32_at(24)?,
        state_version: u32_at(28)?,
        size,
        b_mt: [
            f64::from(f32::from_bits(u32_at(44)?)),
            f64::from(f32::from_bits(u32_at(48)?)),
            f64::from(f32::from_bits(u32_at(52)?)),
        ],
        running: flags & 1 != 0,
        read_only: flags & 2 != 0,
    };
    let positions = (0..n)
        .map(|i| {
            let o = HEADER_BYTES + 4 * i;
            std::array::from_fn(|k| {
                let q = u16::from_le_bytes([bytes[o + 2 * k], bytes[o + 2 * k + 1]]);
                f64::from(q) * size[k].max(1) as f64 / 65535.0 - 0.5
            })
        })
        .collect();
    let states = bytes[HEADER_BYTES + 4 * n..].to_vec();
    Some((header, positions, states))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_frame_round_trips_within_the_quantisation_step() {
        let header = FrameHeader {
            step: 17,
            reached: 2,
            direction: [0.6, -0.8],
            b_mt: [1.8, -2.4, 0.0],
            field_version: 3,
            state_version: 9,
            size: [512, 300],
            running: true,
            read_only: false,
        };
        let positions = [[0.0, 0.0], [511.0, 299.0], [-0.5, 299.5], [123.456, 7.89]];
        let bytes = encode(&header, &positions, &[0, 1, 2, 3]);
        assert_eq!(bytes.len(), HEADER_BYTES + 5 * positions.len());
        assert_eq!(&bytes[..4], b"SWF1");
        let (h, p, s) = decode(&bytes).unwrap();
        assert_eq!(s, [0, 1, 2, 3]);
        assert_eq!(
            (h.step, h.reached, h.size, h.running),
            (17, 2, [512, 300], true)
        );
        assert!(!h.read_only);
        assert!((h.b_mt[0] - 1.8).abs() < 1e-6 && (h.b_mt[1] + 2.4).abs() < 1e-6);
        assert!((h.direction[0] - 0.6).abs() < 1e-6 && (h.direction[1] + 0.8).abs() < 1e-6);
        for (a, b) in positions.iter().zip(&p) {
            assert!((a[0] - b[0]).abs() <= 512.0 / 65535.0, "{a:?} {b:?}");
            assert!((a[1] - b[1]).abs() <= 300.0 / 65535.0, "{a:?} {b:?}");
        }
        assert!(decode(&bytes[..bytes.len() - 1]).is_none());
        assert!(decode(b"nope").is_none());
    }

    #[test]
    fn out_of_range_positions_are_clamped() {
        let header = FrameHeader {
            step: 0,
            reached: 0,
            direction: [0.0, 0.0],
            b_mt: [f64::NAN; 3],
            field_version: 0,
            state_version: 0,
            size: [10, 10],
            running: false,
            read_only: true,
        };
        let bytes = encode(&header, &[[-5.0, f64::NAN], [1e9, 3.0]], &[0, 0]);
        let (h, p, _) = decode(&bytes).unwrap();
        assert!(h.read_only && h.b_mt[2].is_nan());
        assert_eq!(p[0], [-0.5, -0.5]);
        assert_eq!(p[1][0], 9.5);
    }
}
