//! Loading a binary free/obstacle map from an image or a CSV file.

use std::path::Path;

use image::ImageReader;

use crate::IoError;

/// How to turn an image or CSV into free/obstacle cells.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadOptions {
    /// Luma threshold for images: a pixel is free when its 8-bit luma is strictly
    /// greater than `threshold` (default 128). Ignored for CSV maps.
    pub threshold: u8,
    /// Swap free and obstacle (images: dark = free; CSV: 0 = free). Default `false`.
    pub invert: bool,
}

impl Default for LoadOptions {
    fn default() -> Self {
        Self {
            threshold: 128,
            invert: false,
        }
    }
}

/// A binary map: `free[y * width + x]` is true where robots may be.
///
/// x = column, y = row, origin top-left.
#[derive(Debug, Clone, PartialEq)]
pub struct MapImage {
    /// Number of columns.
    pub width: usize,
    /// Number of rows.
    pub height: usize,
    /// Row-major free flags, `width * height` long.
    pub free: Vec<bool>,
}

impl MapImage {
    /// Whether cell `(x, y)` is free. Panics if out of bounds.
    pub fn is_free(&self, x: usize, y: usize) -> bool {
        assert!(
            x < self.width && y < self.height,
            "cell ({x}, {y}) outside map"
        );
        self.free[y * self.width + x]
    }

    /// Number of free cells.
    pub fn free_count(&self) -> usize {
        self.free.iter().filter(|&&f| f).count()
    }
}

/// Loads a map from `path`.
///
/// Files whose extension is `.csv` (any case) are parsed with [`parse_csv_map`].
/// Anything else must be a PNG, BMP, PGM/PPM or TIFF image (first page); the format is
/// detected from the file content. Grey or colour images of 8 or 16 bits, with or without
/// alpha (alpha is ignored), are converted to 8-bit luma and a pixel is free when
/// `luma > opts.threshold` (strictly brighter), or `luma <= threshold` with `opts.invert`.
pub fn load_map(path: &Path, opts: &LoadOptions) -> Result<MapImage, IoError> {
    let is_csv = path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let read_err = |source| IoError::Read {
        what: "map",
        path: path.to_path_buf(),
        source,
    };
    if path.is_dir() {
        return Err(IoError::IsFolder {
            what: "map",
            path: path.to_path_buf(),
        });
    }
    if is_csv {
        let text = std::fs::read_to_string(path).map_err(read_err)?;
        return parse_csv_map(&text, &path.display().to_string(), opts);
    }

    let reader = ImageReader::open(path)
        .map_err(read_err)?
        .with_guessed_format()
        .map_err(read_err)?;
    if reader.format().is_none() {
        return Err(IoError::UnknownFormat {
            path: path.to_path_buf(),
        });
    }
    let img = reader.decode().map_err(|source| IoError::Decode {
        path: path.to_path_buf(),
        source,
    })?;
    let luma = img.to_luma8();
    let (width, height) = (luma.width() as usize, luma.height() as usize);
    if width == 0 || height == 0 {
        return Err(IoError::EmptyMap {
            name: path.display().to_string(),
            width,
            height,
        });
    }
    let free = luma
        .as_raw()
        .iter()
        .map(|&l| (l > opts.threshold) != opts.invert)
        .collect();
    Ok(MapImage {
        width,
        height,
        free,
    })
}

/// The size `(width, height)` of the map image at `path`, read from its header without
/// decoding it; `None` for CSV maps (whose size is only known once parsed) and for
/// files whose header gives no size.
///
/// # Errors
/// [`IoError::Read`] or [`IoError::IsFolder`] when the file cannot be opened.
pub fn map_size(path: &Path) -> Result<Option<(usize, usize)>, IoError> {
    let read_err = |source| IoError::Read {
        what: "map",
        path: path.to_path_buf(),
        source,
    };
    if path.is_dir() {
        return Err(IoError::IsFolder {
            what: "map",
            path: path.to_path_buf(),
        });
    }
    if path
        .extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
    {
        return Ok(None);
    }
    let reader = ImageReader::open(path)
        .map_err(read_err)?
        .with_guessed_format()
        .map_err(read_err)?;
    if reader.format().is_none() {
        return Ok(None);
    }
    Ok(reader
        .into_dimensions()
        .ok()
        .map(|(w, h)| (w as usize, h as usize)))
}

/// Saves `map` as an 8-bit grey PNG: free cells white (255), obstacles black (0), so
/// that [`load_map`] with the default options reads it back unchanged.
///
/// # Errors
/// [`IoError::Write`] naming `path` when the file cannot be written (it is written
/// whole or not at all);
/// [`IoError::EmptyMap`] when the map has no cells or its mask does not match its size.
pub fn save_map_png(path: &Path, map: &MapImage) -> Result<(), IoError> {
    let (w, h) = (map.width, map.height);
    let empty = || IoError::EmptyMap {
        name: path.display().to_string(),
        width: w,
        height: h,
    };
    if w == 0 || h == 0 || map.free.len() != w * h {
        return Err(empty());
    }
    let (Ok(w32), Ok(h32)) = (u32::try_from(w), u32::try_from(h)) else {
        return Err(empty());
    };
    let pixels = map.free.iter().map(|&f| if f { 255 } else { 0 }).collect();
    let img = image::GrayImage::from_raw(w32, h32, pixels).ok_or_else(empty)?;
    crate::write_atomic(path, |w| {
        use image::ImageEncoder as _;
        image::codecs::png::PngEncoder::new(w)
            .write_image(img.as_raw(), w32, h32, image::ExtendedColorType::L8)
            .map_err(std::io::Error::other)
    })
}

/// Parses a CSV map: rows of `0`/`1` separated by commas, semicolons or whitespace.
///
/// `1` = free, `0` = obstacle (swapped with `opts.invert`). Blank lines and lines whose
/// first non-blank character is `#` are ignored. All rows must have the same number of
/// cells. `source_name` is only used in error messages; columns in errors are 1-based
/// character positions within the line.
pub fn parse_csv_map(
    text: &str,
    source_name: &str,
    opts: &LoadOptions,
) -> Result<MapImage, IoError> {
    let mut free = Vec::new();
    let mut width = 0;
    let mut height = 0;
    let mut first_line = 0;
    // A byte-order mark (as some spreadsheet programs write) is not a cell.
    let text = text.strip_prefix('\u{feff}').unwrap_or(text);
    for (line_idx, line) in text.lines().enumerate() {
        let line_no = line_idx + 1;
        let trimmed = line.trim();
        if trimmed.is_empty() || trimmed.starts_with('#') {
            continue;
        }
        let mut count = 0;
        for (start, cell) in split_cells(line) {
            let value = match cell {
                "0" => false,
                "1" => true,
                other => {
                    return Err(IoError::CsvCell {
                        name: source_name.to_string(),
                        line: line_no,
                        column: line[..start].chars().count() + 1,
                        found: other.to_string(),
                    });
                }
            };
            free.push(value != opts.invert);
            count += 1;
        }
        if height == 0 {
            width = count;
            first_line = line_no;
        } else if count != width {
            return Err(IoError::CsvRagged {
                name: source_name.to_string(),
                line: line_no,
                found: count,
                expected: width,
                first_line,
            });
        }
        height += 1;
    }
    if height == 0 {
        return Err(IoError::CsvEmpty {
            name: source_name.to_string(),
        });
    }
    Ok(MapImage {
        width,
        height,
        free,
    })
}

/// Splits a line into cells, returning each cell with its byte offset.
///
/// Separators are `,`, `;` and whitespace; a run of whitespace around a `,`/`;` counts as
/// one separator, but two commas in a row delimit an empty cell (reported as an error).
fn split_cells(line: &str) -> Vec<(usize, &str)> {
    let mut cells = Vec::new();
    let mut start: Option<usize> = None;
    // True right after a comma/semicolon (or at line start) with no cell since.
    let mut after_sep = true;
    for (i, c) in line.char_indices() {
        let is_hard = c == ',' || c == ';';
        if is_hard || c.is_whitespace() {
            if let Some(s) = start.take() {
                cells.push((s, &line[s..i]));
                after_sep = false;
            } else if is_hard && after_sep {
                // Empty cell between two separators (or before the first one).
                cells.push((i, ""));
            }
            if is_hard {
                after_sep = true;
            }
        } else if start.is_none() {
            start = Some(i);
        }
    }
    // A trailing separator ("0,1,") is tolerated: it is common in exported CSVs.
    if let Some(s) = start {
        cells.push((s, &line[s..]));
    }
    cells
}

#[cfg(test)]
mod tests {
    use super::*;
    use image::{GrayImage, ImageFormat, Luma, Rgb, RgbImage, Rgba, RgbaImage};

    const PATTERN: [[u8; 3]; 2] = [[0, 200, 129], [128, 255, 10]];
    // free with threshold 128: strictly brighter
    const EXPECTED: [bool; 6] = [false, true, true, false, true, false];

    fn grey() -> GrayImage {
        GrayImage::from_fn(3, 2, |x, y| Luma([PATTERN[y as usize][x as usize]]))
    }

    fn rgb() -> RgbImage {
        RgbImage::from_fn(3, 2, |x, y| {
            let v = PATTERN[y as usize][x as usize];
            Rgb([v, v, v])
        })
    }

    #[test]
    fn grey_png_threshold_and_invert() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.png");
        grey().save(&p).unwrap();
        let m = load_map(&p, &LoadOptions::default()).unwrap();
        assert_eq!((m.width, m.height), (3, 2));
        assert_eq!(m.free, EXPECTED);
        assert!(m.is_free(1, 0));
        assert_eq!(m.free_count(), 3);

        let inv = load_map(
            &p,
            &LoadOptions {
                invert: true,
                ..LoadOptions::default()
            },
        )
        .unwrap();
        assert_eq!(inv.free, EXPECTED.map(|f| !f));

        let low = load_map(
            &p,
            &LoadOptions {
                threshold: 5,
                invert: false,
            },
        )
        .unwrap();
        assert_eq!(low.free, [false, true, true, true, true, true]);
    }

    #[test]
    fn colour_formats_by_content() {
        let dir = tempfile::tempdir().unwrap();
        let cases = [
            ("m.png", ImageFormat::Png),
            ("m.bmp", ImageFormat::Bmp),
            ("m.ppm", ImageFormat::Pnm),
            ("m.tiff", ImageFormat::Tiff),
        ];
        for (name, fmt) in cases {
            let p = dir.path().join(name);
            rgb().save_with_format(&p, fmt).unwrap();
            let m = load_map(&p, &LoadOptions::default()).unwrap();
            assert_eq!(m.free, EXPECTED, "{name}");
        }
        // Format from content, not extension: a PNG named .dat.
        let p = dir.path().join("really_png.dat");
        rgb().save_with_format(&p, ImageFormat::Png).unwrap();
        assert_eq!(
            load_map(&p, &LoadOptions::default()).unwrap().free,
            EXPECTED
        );
    }

    #[test]
    fn grey_pgm_and_tiff() {
        let dir = tempfile::tempdir().unwrap();
        for (name, fmt) in [("m.pgm", ImageFormat::Pnm), ("g.tif", ImageFormat::Tiff)] {
            let p = dir.path().join(name);
            grey().save_with_format(&p, fmt).unwrap();
            assert_eq!(
                load_map(&p, &LoadOptions::default()).unwrap().free,
                EXPECTED
            );
        }
    }

    #[test]
    fn sixteen_bit_and_alpha() {
        let dir = tempfile::tempdir().unwrap();
        let p16 = dir.path().join("g16.png");
        let img16 = image::ImageBuffer::<Luma<u16>, Vec<u16>>::from_fn(2, 1, |x, _| {
            Luma([if x == 0 { 1000 } else { 60000 }])
        });
        img16.save(&p16).unwrap();
        assert_eq!(
            load_map(&p16, &LoadOptions::default()).unwrap().free,
            [false, true]
        );

        let pa = dir.path().join("rgba.png");
        let rgba = RgbaImage::from_fn(2, 1, |x, _| {
            if x == 0 {
                Rgba([255, 255, 255, 0])
            } else {
                Rgba([0, 0, 0, 255])
            }
        });
        rgba.save(&pa).unwrap();
        assert_eq!(
            load_map(&pa, &LoadOptions::default()).unwrap().free,
            [true, false]
        );
    }

    #[test]
    fn missing_file_and_not_an_image() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.png");
        let e = load_map(&missing, &LoadOptions::default()).unwrap_err();
        assert!(matches!(e, IoError::Read { .. }), "{e:?}");
        assert!(e.to_string().contains("nope.png"), "{e}");

        let fake = dir.path().join("fake.png");
        std::fs::write(&fake, "this is just text\n").unwrap();
        let e = load_map(&fake, &LoadOptions::default()).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("cannot read map '"), "{msg}");
        assert!(msg.contains("fake.png"), "{msg}");

        let missing_csv = dir.path().join("nope.CSV");
        let e = load_map(&missing_csv, &LoadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("nope.CSV"), "{e}");
    }

    #[test]
    fn saved_maps_read_back() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.png");
        let map = MapImage {
            width: 3,
            height: 2,
            free: vec![true, false, true, false, false, true],
        };
        save_map_png(&p, &map).unwrap();
        assert_eq!(load_map(&p, &LoadOptions::default()).unwrap(), map);
        let bad = MapImage {
            free: vec![true],
            ..map.clone()
        };
        assert!(matches!(
            save_map_png(&p, &bad),
            Err(IoError::EmptyMap { .. })
        ));
        let e = save_map_png(&dir.path().join("no/such/m.png"), &map).unwrap_err();
        assert!(e.to_string().contains("m.png"), "{e}");
    }

    #[test]
    fn csv_file_by_extension() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("m.CSV");
        std::fs::write(&p, "# comment\n1,0,1\n\n0;1;1\n").unwrap();
        let m = load_map(&p, &LoadOptions::default()).unwrap();
        assert_eq!((m.width, m.height), (3, 2));
        assert_eq!(m.free, [true, false, true, false, true, true]);
    }

    #[test]
    fn csv_separators_and_invert() {
        let text = "  # header\n1, 0 ,1\r\n1 1 0\n\t0\t0\t1,\n";
        let m = parse_csv_map(text, "m.csv", &LoadOptions::default()).unwrap();
        assert_eq!((m.width, m.height), (3, 3));
        assert_eq!(
            m.free,
            [true, false, true, true, true, false, false, false, true]
        );
        let inv = parse_csv_map(
            text,
            "m.csv",
            &LoadOptions {
                invert: true,
                ..LoadOptions::default()
            },
        )
        .unwrap();
        assert_eq!(inv.free, m.free.iter().map(|f| !f).collect::<Vec<_>>());
    }

    #[test]
    fn csv_byte_order_mark_and_folders() {
        let map = parse_csv_map("\u{feff}1,0\n0,1\n", "bom.csv", &LoadOptions::default()).unwrap();
        assert_eq!(map.free, [true, false, false, true]);
        let dir = tempfile::tempdir().unwrap();
        let e = load_map(dir.path(), &LoadOptions::default()).unwrap_err();
        assert!(e.to_string().contains("is a folder"), "{e}");
        assert!(map_size(dir.path()).is_err());
        // The size comes from the header alone, also of a file cut short.
        let png = dir.path().join("m.png");
        let m = MapImage {
            width: 7,
            height: 3,
            free: vec![true; 21],
        };
        save_map_png(&png, &m).unwrap();
        assert_eq!(map_size(&png).unwrap(), Some((7, 3)));
        let pgm = dir.path().join("huge.pgm");
        std::fs::write(&pgm, b"P5 20000 30000 255\n\xff").unwrap();
        assert_eq!(map_size(&pgm).unwrap(), Some((20000, 30000)));
        let csv = dir.path().join("m.csv");
        std::fs::write(&csv, "1,1\n").unwrap();
        assert_eq!(map_size(&csv).unwrap(), None);
    }

    #[test]
    fn csv_errors() {
        let o = LoadOptions::default();
        let e = parse_csv_map("1,1,1,1\n1,1,1,1\n1,1,1,2\n", "m.csv", &o).unwrap_err();
        assert_eq!(
            e.to_string(),
            "CSV map 'm.csv' line 3, column 7: expected 0 or 1, found '2'"
        );

        let e = parse_csv_map("1,1\n#x\n1,1,1\n", "m.csv", &o).unwrap_err();
        assert!(
            matches!(
                e,
                IoError::CsvRagged {
                    line: 3,
                    found: 3,
                    expected: 2,
                    first_line: 1,
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("line 3"), "{e}");

        let e = parse_csv_map("1,,1\n", "m.csv", &o).unwrap_err();
        assert!(
            matches!(e, IoError::CsvCell { line: 1, column: 3, ref found, .. } if found.is_empty()),
            "{e:?}"
        );

        let e = parse_csv_map("# only comments\n\n", "empty.csv", &o).unwrap_err();
        assert_eq!(e.to_string(), "CSV map 'empty.csv' contains no rows");

        let e = parse_csv_map("0 1 x\n", "m.csv", &o).unwrap_err();
        assert!(matches!(e, IoError::CsvCell { column: 5, .. }), "{e:?}");
    }
}
