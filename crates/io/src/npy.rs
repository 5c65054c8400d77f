//! Minimal NumPy `.npy` reading and writing for `f64` arrays.
//!
//! Only what this project needs: little-endian `<f8`, C order. Files are written in
//! NPY format 1.0 (2.0 if the header would not fit), with the header padded so the
//! data starts at a multiple of 64 bytes, as NumPy itself does.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::Path;

use crate::IoError;

const MAGIC: &[u8; 6] = b"\x93NUMPY";
const ALIGN: usize = 64;

/// Builds the complete header (magic, version, length, dict, padding) for `shape`.
fn header_bytes(shape: &[usize]) -> Vec<u8> {
    let shape_str = match shape {
        [n] => format!("({n},)"),
        _ => {
            let parts: Vec<String> = shape.iter().map(|n| n.to_string()).collect();
            format!("({})", parts.join(", "))
        }
    };
    let dict = format!("{{'descr': '<f8', 'fortran_order': False, 'shape': {shape_str}, }}");
    // Version 1.0 has a u16 header length (10-byte preamble), 2.0 a u32 one (12 bytes).
    for (major, preamble) in [(1u8, 10usize), (2, 12)] {
        let unpadded = preamble + dict.len() + 1; // + '\n'
        let total = unpadded.div_ceil(ALIGN) * ALIGN;
        let header_len = total - preamble;
        if major == 1 && header_len > usize::from(u16::MAX) {
            continue;
        }
        let mut out = Vec::with_capacity(total);
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&[major, 0]);
        if major == 1 {
            out.extend_from_slice(&(header_len as u16).to_le_bytes());
        } else {
            out.extend_from_slice(&(header_len as u32).to_le_bytes());
        }
        out.extend_from_slice(dict.as_bytes());
        out.resize(total - 1, b' ');
        out.push(b'\n');
        return out;
    }
    unreachable!("a version 2.0 header always fits")
}

/// Writes `data` with the given `shape` as a `.npy` file (`<f8`, C order).
///
/// `shape.iter().product()` must equal `data.len()` (an empty shape is a scalar and
/// needs exactly one value). NaN and infinities are stored as is.
pub fn write_npy_f64(path: &Path, shape: &[usize], data: &[f64]) -> Result<(), IoError> {
    write_npy_f64_rows(path, shape, [data])
}

/// [`write_npy_f64`] with the data given as consecutive pieces (for example the rows
/// of a padded array), written one after the other without joining them first. Their
/// lengths must add up to `shape.iter().product()`.
pub fn write_npy_f64_rows<'a>(
    path: &Path,
    shape: &[usize],
    rows: impl IntoIterator<Item = &'a [f64]> + Clone,
) -> Result<(), IoError> {
    let expected: usize = shape.iter().product();
    let found: usize = rows.clone().into_iter().map(<[f64]>::len).sum();
    if expected != found {
        return Err(IoError::NpyShape {
            path: path.to_path_buf(),
            shape: shape.to_vec(),
            expected,
            found,
        });
    }
    crate::write_atomic(path, |w| {
        w.write_all(&header_bytes(shape))?;
        // Little-endian bytes a block of 1 MB at a time (few system calls, never a
        // copy of the whole array).
        const BLOCK: usize = 1 << 20;
        let mut block = Vec::with_capacity(BLOCK + 8 * 8192);
        for row in rows {
            for chunk in row.chunks(8192) {
                append_le_bytes(&mut block, chunk);
                if block.len() >= BLOCK {
                    w.write_all(&block)?;
                    block.clear();
                }
            }
        }
        w.write_all(&block)?;
        Ok(())
    })
}

/// Append the little-endian bytes of `values` to `out`: their memory as it is on a
/// little-endian machine, one conversion per value on others.
fn append_le_bytes(out: &mut Vec<u8>, values: &[f64]) {
    if cfg!(target_endian = "little") {
        out.extend_from_slice(bytemuck::cast_slice(values));
    } else {
        out.extend(values.iter().flat_map(|v| v.to_le_bytes()));
    }
}

/// Reads a `.npy` file of `<f8` values in C order (NPY versions 1.0, 2.0 and 3.0).
///
/// Returns the shape and the data in row-major order. Other dtypes, Fortran order,
/// or a size that does not match the shape give [`IoError::NpyFormat`].
pub fn read_npy_f64(path: &Path) -> Result<(Vec<usize>, Vec<f64>), IoError> {
    let read_err = |source| IoError::Read {
        what: "NPY file",
        path: path.to_path_buf(),
        source,
    };
    let bad = |reason: String| IoError::NpyFormat {
        path: path.to_path_buf(),
        reason,
    };
    let file = File::open(path).map_err(read_err)?;
    let mut r = BufReader::new(file);
    let mut bytes = Vec::new();
    r.read_to_end(&mut bytes).map_err(read_err)?;

    if bytes.len() < 10 || &bytes[..6] != MAGIC {
        return Err(bad("not a NPY file (bad magic string)".into()));
    }
    let major = bytes[6];
    let (header_len, preamble) = match major {
        1 => (usize::from(u16::from_le_bytes([bytes[8], bytes[9]])), 10),
        2 | 3 => {
            if bytes.len() < 12 {
                return Err(bad("truncated header".into()));
            }
            let n = u32::from_le_bytes([bytes[8], bytes[9], bytes[10], bytes[11]]);
            (n as usize, 12)
        }
        v => return Err(bad(format!("unsupported NPY version {v}.{}", bytes[7]))),
    };
    let data_start = preamble + header_len;
    if bytes.len() < data_start {
        return Err(bad("truncated header".into()));
    }
    let header = std::str::from_utf8(&bytes[preamble..data_start])
        .map_err(|_| bad("header is not valid text".into()))?;
    let descr = dict_value(header, "descr").ok_or_else(|| bad("header has no 'descr'".into()))?;
    let descr = descr.trim_matches(|c| c == '\'' || c == '"');
    if descr != "<f8" && descr != "<d" {
        return Err(bad(format!(
            "unsupported dtype '{descr}' (only little-endian float64 '<f8')"
        )));
    }
    match dict_value(header, "fortran_order") {
        Some("False") => {}
        Some("True") => return Err(bad("Fortran order is not supported".into())),
        _ => return Err(bad("header has no valid 'fortran_order'".into())),
    }
    let shape_str =
        dict_value(header, "shape").ok_or_else(|| bad("header has no 'shape'".into()))?;
    let shape = parse_shape(shape_str).ok_or_else(|| bad(format!("invalid shape {shape_str}")))?;

    let count = shape
        .iter()
        .try_fold(1usize, |acc, &n| acc.checked_mul(n))
        .ok_or_else(|| bad("shape too large".into()))?;
    let payload = &bytes[data_start..];
    if Some(payload.len()) != count.checked_mul(8) {
        return Err(bad(format!(
            "shape {shape:?} needs {count} values but the file holds {} bytes of data",
            payload.len()
        )));
    }
    let data = payload
        .chunks_exact(8)
        .map(|c| f64::from_le_bytes(c.try_into().expect("chunks of 8")))
        .collect();
    Ok((shape, data))
}

/// Returns the raw text of the value for `key` in a NPY header dict.
///
/// Handles values that are quoted strings, bare words, or parenthesised tuples.
fn dict_value<'h>(header: &'h str, key: &str) -> Option<&'h str> {
    let pos = header
        .find(&format!("'{key}'"))
        .or_else(|| header.find(&format!("\"{key}\"")))?;
    let rest = &header[pos + key.len() + 2..];
    let rest = rest.trim_start().strip_prefix(':')?.trim_start();
    let end = match rest.chars().next()? {
        '(' => rest.find(')')? + 1,
        q @ ('\'' | '"') => rest[1..].find(q)? + 2,
        _ => rest.find([',', '}']).unwrap_or(rest.len()),
    };
    Some(rest[..end].trim())
}

/// Parses `(2, 3)`, `(5,)` or `()`.
fn parse_shape(s: &str) -> Option<Vec<usize>> {
    let inner = s.strip_prefix('(')?.strip_suffix(')')?;
    inner
        .split(',')
        .map(str::trim)
        .filter(|p| !p.is_empty())
        .map(|p| p.trim_end_matches('L').parse().ok())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_write_the_same_file_as_one_slice() {
        let dir = tempfile::tempdir().unwrap();
        let data: Vec<f64> = (0..20_000).map(|i| f64::from(i) * 0.25 - 7.0).collect();
        let (a, b) = (dir.path().join("a.npy"), dir.path().join("b.npy"));
        write_npy_f64(&a, &[4, 5000], &data).unwrap();
        write_npy_f64_rows(&b, &[4, 5000], data.chunks(5000)).unwrap();
        assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        assert_eq!(read_npy_f64(&b).unwrap(), (vec![4, 5000], data.clone()));
        let e = write_npy_f64_rows(&b, &[4, 5001], data.chunks(5000)).unwrap_err();
        assert!(e.to_string().contains("b.npy"), "{e}");
    }

    #[test]
    fn header_for_2x3_is_exact() {
        let h = header_bytes(&[2, 3]);
        assert_eq!(h.len(), 128);
        assert_eq!(&h[..8], b"\x93NUMPY\x01\x00");
        assert_eq!(u16::from_le_bytes([h[8], h[9]]), 118);
        let dict = "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }";
        let mut expected = dict.as_bytes().to_vec();
        expected.resize(117, b' ');
        expected.push(b'\n');
        assert_eq!(&h[10..], expected.as_slice());
    }

    #[test]
    fn one_element_shape_has_trailing_comma() {
        let h = header_bytes(&[5]);
        let text = std::str::from_utf8(&h[10..]).unwrap();
        assert!(text.contains("'shape': (5,), }"), "{text}");
        assert_eq!(h.len() % 64, 0);
        let scalar = header_bytes(&[]);
        assert!(
            std::str::from_utf8(&scalar[10..])
                .unwrap()
                .contains("'shape': (), }")
        );
    }

    #[test]
    fn round_trips() {
        let dir = tempfile::tempdir().unwrap();
        let cases: Vec<(Vec<usize>, Vec<f64>)> = vec![
            (vec![5], vec![1.0, -2.5, f64::NAN, f64::INFINITY, 0.0]),
            (vec![2, 3], (0..6).map(|i| i as f64 * 0.1).collect()),
            (vec![2, 3, 4], (0..24).map(|i| (i as f64).sqrt()).collect()),
            (vec![0, 3], vec![]),
            (vec![], vec![42.0]),
        ];
        for (i, (shape, data)) in cases.iter().enumerate() {
            let p = dir.path().join(format!("a{i}.npy"));
            write_npy_f64(&p, shape, data).unwrap();
            let len = std::fs::metadata(&p).unwrap().len() as usize;
            assert_eq!((len - data.len() * 8) % 64, 0);
            let (s, d) = read_npy_f64(&p).unwrap();
            assert_eq!(&s, shape);
            assert_eq!(d.len(), data.len());
            for (a, b) in d.iter().zip(data) {
                assert_eq!(a.to_bits(), b.to_bits());
            }
        }
    }

    #[test]
    fn reads_version_2_with_other_key_order() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("v2.npy");
        let dict = "{'shape': (3,), 'fortran_order': False, 'descr': '<f8'}";
        let total = (12 + dict.len() + 1).div_ceil(64) * 64;
        let mut bytes = b"\x93NUMPY\x02\x00".to_vec();
        bytes.extend_from_slice(&((total - 12) as u32).to_le_bytes());
        bytes.extend_from_slice(dict.as_bytes());
        bytes.resize(total - 1, b' ');
        bytes.push(b'\n');
        for v in [1.5f64, -0.0, 3.0] {
            bytes.extend_from_slice(&v.to_le_bytes());
        }
        std::fs::write(&p, &bytes).unwrap();
        let (shape, data) = read_npy_f64(&p).unwrap();
        assert_eq!(shape, [3]);
        assert_eq!(data, [1.5, -0.0, 3.0]);
    }

    #[test]
    fn errors() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("bad.npy");
        let e = write_npy_f64(&p, &[2, 2], &[1.0; 3]).unwrap_err();
        assert!(
            matches!(
                e,
                IoError::NpyShape {
                    expected: 4,
                    found: 3,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("bad.npy"));

        std::fs::write(&p, b"hello world, not numpy").unwrap();
        let e = read_npy_f64(&p).unwrap_err();
        assert!(matches!(e, IoError::NpyFormat { .. }), "{e:?}");

        // Fortran order and another dtype are refused.
        let mut h = header_bytes(&[2]);
        let text = String::from_utf8(h[10..].to_vec()).unwrap();
        let fortran = text.replace("False", "True ");
        h.truncate(10);
        h.extend_from_slice(fortran.as_bytes());
        h.extend_from_slice(&[0u8; 16]);
        std::fs::write(&p, &h).unwrap();
        let e = read_npy_f64(&p).unwrap_err();
        assert!(e.to_string().contains("Fortran"), "{e}");

        let mut h = header_bytes(&[2]);
        let text = String::from_utf8(h[10..].to_vec()).unwrap();
        let f4 = text.replace("<f8", "<f4");
        h.truncate(10);
        h.extend_from_slice(f4.as_bytes());
        h.extend_from_slice(&[0u8; 8]);
        std::fs::write(&p, &h).unwrap();
        let e = read_npy_f64(&p).unwrap_err();
        assert!(e.to_string().contains("<f4"), "{e}");

        // Truncated data.
        write_npy_f64(&p, &[3], &[1.0, 2.0, 3.0]).unwrap();
        let mut bytes = std::fs::read(&p).unwrap();
        bytes.pop();
        std::fs::write(&p, &bytes).unwrap();
        assert!(read_npy_f64(&p).is_err());

        let e = read_npy_f64(&dir.path().join("missing.npy")).unwrap_err();
        assert!(e.to_string().contains("missing.npy"), "{e}");
    }
}
