//! ArUco dictionaries: OpenCV's predefined ones bit for bit, and the files
//! OpenCV's `Dictionary::writeDictionary` writes.
//!
//! The bit tables in `data/aruco_dictionaries.txt` were dumped from OpenCV
//! 5.1.0 (`cv2.aruco.getPredefinedDictionary`) by `tools/aruco_dictionaries.py`
//! and cross-checked there against the images OpenCV draws. A code holds a
//! marker's `n × n` inner bits row by row from the printed top-left, the first
//! bit in the most significant position, 1 = white.

use std::fmt;
use std::str::FromStr;
use std::sync::OnceLock;

use crate::VisionError;
use crate::opencv_yaml::{self, Entry, Node};

/// The committed bit tables.
const DATA: &str = include_str!("../data/aruco_dictionaries.txt");

/// One of OpenCV's predefined dictionaries.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[allow(missing_docs)]
pub enum DictionaryName {
    Dict4x4_50,
    Dict4x4_100,
    Dict4x4_250,
    Dict4x4_1000,
    Dict5x5_50,
    Dict5x5_100,
    Dict5x5_250,
    Dict5x5_1000,
    Dict6x6_50,
    Dict6x6_100,
    Dict6x6_250,
    Dict6x6_1000,
    Dict7x7_50,
    Dict7x7_100,
    Dict7x7_250,
    Dict7x7_1000,
    ArucoOriginal,
    AprilTag16h5,
    AprilTag25h9,
    AprilTag36h10,
    AprilTag36h11,
    ArucoMip36h12,
}

impl DictionaryName {
    /// Every predefined dictionary, in OpenCV's enum order.
    pub const ALL: [DictionaryName; 22] = [
        Self::Dict4x4_50,
        Self::Dict4x4_100,
        Self::Dict4x4_250,
        Self::Dict4x4_1000,
        Self::Dict5x5_50,
        Self::Dict5x5_100,
        Self::Dict5x5_250,
        Self::Dict5x5_1000,
        Self::Dict6x6_50,
        Self::Dict6x6_100,
        Self::Dict6x6_250,
        Self::Dict6x6_1000,
        Self::Dict7x7_50,
        Self::Dict7x7_100,
        Self::Dict7x7_250,
        Self::Dict7x7_1000,
        Self::ArucoOriginal,
        Self::AprilTag16h5,
        Self::AprilTag25h9,
        Self::AprilTag36h10,
        Self::AprilTag36h11,
        Self::ArucoMip36h12,
    ];

    /// OpenCV's name, e.g. `DICT_6X6_100`.
    pub fn opencv_name(self) -> &'static str {
        match self {
            Self::Dict4x4_50 => "DICT_4X4_50",
            Self::Dict4x4_100 => "DICT_4X4_100",
            Self::Dict4x4_250 => "DICT_4X4_250",
            Self::Dict4x4_1000 => "DICT_4X4_1000",
            Self::Dict5x5_50 => "DICT_5X5_50",
            Self::Dict5x5_100 => "DICT_5X5_100",
            Self::Dict5x5_250 => "DICT_5X5_250",
            Self::Dict5x5_1000 => "DICT_5X5_1000",
            Self::Dict6x6_50 => "DICT_6X6_50",
            Self::Dict6x6_100 => "DICT_6X6_100",
            Self::Dict6x6_250 => "DICT_6X6_250",
            Self::Dict6x6_1000 => "DICT_6X6_1000",
            Self::Dict7x7_50 => "DICT_7X7_50",
            Self::Dict7x7_100 => "DICT_7X7_100",
            Self::Dict7x7_250 => "DICT_7X7_250",
            Self::Dict7x7_1000 => "DICT_7X7_1000",
            Self::ArucoOriginal => "DICT_ARUCO_ORIGINAL",
            Self::AprilTag16h5 => "DICT_APRILTAG_16h5",
            Self::AprilTag25h9 => "DICT_APRILTAG_25h9",
            Self::AprilTag36h10 => "DICT_APRILTAG_36h10",
            Self::AprilTag36h11 => "DICT_APRILTAG_36h11",
            Self::ArucoMip36h12 => "DICT_ARUCO_MIP_36h12",
        }
    }

    /// The short name used on the command line, e.g. `6x6_100`.
    pub fn short_name(self) -> String {
        self.opencv_name().trim_start_matches("DICT_").to_ascii_lowercase()
    }

    /// The dictionary's data (parsed once, then shared).
    pub fn dictionary(self) -> &'static Dictionary {
        let all = ALL_DICTIONARIES.get_or_init(parse_all);
        &all[self as usize]
    }
}

impl fmt::Display for DictionaryName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.short_name())
    }
}

impl FromStr for DictionaryName {
    type Err = VisionError;

    /// Accepts `6x6_100`, `DICT_6X6_100`, `aruco_original`, `apriltag_36h11`
    /// in any case.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let wanted = s.trim().to_ascii_lowercase();
        let wanted = wanted.strip_prefix("dict_").unwrap_or(&wanted);
        Self::ALL
            .into_iter()
            .find(|d| d.short_name() == wanted)
            .ok_or_else(|| VisionError::UnknownDictionary(s.to_string()))
    }
}

/// A dictionary: its marker side in bits, its codes and its correction power.
#[derive(Debug, Clone, PartialEq)]
pub struct Dictionary {
    /// OpenCV's name for a predefined dictionary (`DICT_6X6_100`), or the
    /// name a dictionary file was read under.
    pub name: String,
    /// Number of inner bits per side (3 to 8), without the black border.
    pub marker_size: usize,
    /// One code per id (see the module docs for the bit layout).
    pub codes: Vec<u64>,
    /// OpenCV's `maxCorrectionBits`: bit errors the dictionary can correct.
    pub max_correction_bits: u32,
}

/// A successful dictionary lookup.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Identified {
    /// The marker id.
    pub id: u32,
    /// How many quarter turns the read code is away from the printed one:
    /// the printed top-left is the read grid's corner `rotation` (0 = read
    /// top-left, 1 = read top-right, … clockwise).
    pub rotation: u8,
    /// Number of bits that differed and were corrected.
    pub bit_errors: u32,
}

impl Dictionary {
    /// Number of markers.
    pub fn len(&self) -> usize {
        self.codes.len()
    }

    /// Whether the dictionary has no markers (never true for the predefined ones).
    pub fn is_empty(&self) -> bool {
        self.codes.is_empty()
    }

    /// The code of marker `id`.
    pub fn code(&self, id: u32) -> Result<u64, VisionError> {
        self.codes.get(id as usize).copied().ok_or(VisionError::IdOutOfRange {
            id,
            dictionary: self.name.clone(),
            count: self.codes.len(),
        })
    }

    /// The inner bits of marker `id` as printed, `bits[row][col]`, true = white.
    pub fn bits(&self, id: u32) -> Result<Vec<Vec<bool>>, VisionError> {
        let code = self.code(id)?;
        Ok(code_to_bits(code, self.marker_size))
    }

    /// Looks a read code up, trying the four rotations, and accepts the
    /// closest marker when at most `max_bit_errors` bits differ.
    pub fn identify(&self, read: u64, max_bit_errors: u32) -> Option<Identified> {
        let mut best: Option<Identified> = None;
        let mut rotated = read;
        for rotation in 0..4u8 {
            for (id, &code) in self.codes.iter().enumerate() {
                let bit_errors = (rotated ^ code).count_ones();
                if bit_errors <= max_bit_errors && best.is_none_or(|b| bit_errors < b.bit_errors) {
                    best = Some(Identified { id: id as u32, rotation, bit_errors });
                }
            }
            rotated = rotate_code(rotated, self.marker_size);
        }
        best
    }
}

/// Smallest and largest marker side (inner bits) a dictionary may have: a
/// code of up to 8 × 8 bits fits a `u64`.
pub const MARKER_SIZES: std::ops::RangeInclusive<usize> = 3..=8;

impl Dictionary {
    /// A dictionary from its parts, checked: marker side 3 to 8 bits, at
    /// least one marker, every code within `marker_size²` bits, no code equal
    /// to another one in any of its four rotations, and at most
    /// `marker_size²` correction bits.
    pub fn new(
        name: impl Into<String>,
        marker_size: usize,
        codes: Vec<u64>,
        max_correction_bits: u32,
    ) -> Result<Self, VisionError> {
        let bad = |field: &str, reason: String| VisionError::InvalidField { field: field.into(), reason };
        if !MARKER_SIZES.contains(&marker_size) {
            return Err(bad("marker_size", format!("{marker_size} bits per side, expected 3 to 8")));
        }
        if codes.is_empty() {
            return Err(bad("codes", "no markers".into()));
        }
        let bits = marker_size * marker_size;
        if let Some(id) = codes.iter().position(|&c| bits < 64 && c >> bits != 0) {
            return Err(bad("codes", format!("marker {id} has more than {bits} bits")));
        }
        for (id, &code) in codes.iter().enumerate() {
            if let Some((other, turns)) = duplicate_of(&codes[..id], code, marker_size) {
                return Err(bad("codes", format!("marker {id} is marker {other} {}", turned(turns))));
            }
        }
        if max_correction_bits as usize > bits {
            return Err(bad("max_correction_bits", format!("{max_correction_bits} is more than the {bits} bits")));
        }
        Ok(Self { name: name.into(), marker_size, codes, max_correction_bits })
    }

    /// Reads the YAML that OpenCV's `Dictionary::writeDictionary` writes
    /// (`nmarkers`, `markersize`, `maxCorrectionBits`, `marker_0`… as
    /// row-major bit strings, 1 = white), from OpenCV 3, 4 or 5: with the
    /// `%YAML:1.0` or `%YAML 1.2` header, with or without `---`, at the top
    /// level or under one name (`writeDictionary(fs, name)`), with or
    /// without `maxCorrectionBits` (0 when missing, as OpenCV reads it).
    ///
    /// Unlike OpenCV, which reads whatever it is given, it refuses a bit
    /// string of the wrong length or with characters other than 0 and 1, a
    /// missing marker, a `marker_N` beyond `nmarkers`, two markers that are
    /// equal in some rotation, `markersize` outside 3..8, and no markers or
    /// more than [`MAX_DICTIONARY_MARKERS`] (the file is read in linear time);
    /// each error names the line and the field. `name` names the result
    /// when the file gives none.
    pub fn from_opencv_yaml(text: &str, name: &str) -> Result<Self, VisionError> {
        let top = opencv_yaml::parse(text)?;
        let (fields, name) = match top.as_slice() {
            [Entry { key, value: Node::Map(inner), .. }] => (inner.as_slice(), key.as_str()),
            _ => (top.as_slice(), name),
        };
        // Each key once, first occurrence: lookups in constant time, so the
        // file is read in time linear in its size.
        let mut by_key: std::collections::HashMap<&str, &Entry> =
            std::collections::HashMap::with_capacity(fields.len());
        for e in fields {
            by_key.entry(e.key.as_str()).or_insert(e);
        }
        let required = |key: &str| {
            by_key.get(key).copied().ok_or_else(|| VisionError::FileField {
                line: 0,
                field: key.into(),
                reason: "missing (not an OpenCV dictionary file?)".into(),
            })
        };
        let count_entry = required("nmarkers")?;
        let count = opencv_yaml::as_int(count_entry)?;
        if count < 1 {
            return Err(opencv_yaml::field_error(
                count_entry,
                format!("{count}: a dictionary needs at least one marker"),
            ));
        }
        if count > MAX_DICTIONARY_MARKERS as i64 {
            return Err(opencv_yaml::field_error(
                count_entry,
                format!("{count}: more than the {MAX_DICTIONARY_MARKERS} markers a dictionary file may hold"),
            ));
        }
        let size_entry = required("markersize")?;
        let size = opencv_yaml::as_int(size_entry)?;
        if !(3..=8).contains(&size) {
            return Err(opencv_yaml::field_error(size_entry, format!("{size} bits per side, expected 3 to 8")));
        }
        let size = size as usize;
        let max_correction_bits = match by_key.get("maxCorrectionBits").copied() {
            Some(e) => {
                let v = opencv_yaml::as_int(e)?;
                if v < 0 || v as usize > size * size {
                    return Err(opencv_yaml::field_error(e, format!("{v}, expected 0 to {}", size * size)));
                }
                v as u32
            }
            None => 0,
        };
        let mut codes = Vec::with_capacity(count as usize);
        // Every code seen, in each of its four turns: the first marker with it.
        let mut seen: std::collections::HashMap<u64, (usize, u8)> = std::collections::HashMap::new();
        for id in 0..count {
            let key = format!("marker_{id}");
            let entry = required(&key)?;
            let bits = opencv_yaml::scalar(entry)?;
            if bits.len() != size * size {
                return Err(opencv_yaml::field_error(
                    entry,
                    format!("{} bits, expected {} (markersize {size} squared)", bits.len(), size * size),
                ));
            }
            let mut code = 0u64;
            for c in bits.chars() {
                let bit = match c {
                    '0' => 0,
                    '1' => 1,
                    other => return Err(opencv_yaml::field_error(entry, format!("'{other}' is not a bit (0 or 1)"))),
                };
                code = (code << 1) | bit;
            }
            if let Some(&(other, turns)) = seen.get(&code) {
                return Err(opencv_yaml::field_error(entry, format!("is marker_{other} {}", turned(turns))));
            }
            // `code` turned by `turns` is this marker: it equals a later code
            // read as this one turned back by the same amount.
            let mut r = code;
            for turns in 0..4u8 {
                seen.entry(r).or_insert((codes.len(), (4 - turns) % 4));
                r = rotate_code(r, size);
            }
            codes.push(code);
        }
        let mut keys = std::collections::HashSet::with_capacity(fields.len());
        for e in fields {
            let known = matches!(e.key.as_str(), "nmarkers" | "markersize" | "maxCorrectionBits");
            let marker = e.key.strip_prefix("marker_").map(str::parse::<i64>);
            if !keys.insert(e.key.as_str()) && (known || matches!(marker, Some(Ok(_)))) {
                return Err(opencv_yaml::field_error(e, "given twice".into()));
            }
            match marker {
                Some(Ok(id)) if id >= count => {
                    return Err(opencv_yaml::field_error(e, format!("beyond nmarkers {count} (ids 0..{})", count - 1)));
                }
                Some(Ok(_)) => {}
                // The detector's own fields in an `ArucoDetector::write` file.
                _ if known || crate::opencv_params::is_opencv_key(&e.key) => {}
                _ => return Err(opencv_yaml::field_error(e, "not a field of an OpenCV dictionary".into())),
            }
        }
        Self::new(name, size, codes, max_correction_bits)
    }

    /// The dictionary as OpenCV's `writeDictionary` writes it (OpenCV 4's
    /// `%YAML:1.0` header, which OpenCV 3, 4 and 5 all read).
    pub fn to_opencv_yaml(&self) -> String {
        let mut out = format!(
            "%YAML:1.0\n---\nnmarkers: {}\nmarkersize: {}\nmaxCorrectionBits: {}\n",
            self.codes.len(),
            self.marker_size,
            self.max_correction_bits
        );
        let bits = self.marker_size * self.marker_size;
        for (id, code) in self.codes.iter().enumerate() {
            let text: String = (0..bits).map(|k| if (code >> (bits - 1 - k)) & 1 == 1 { '1' } else { '0' }).collect();
            out += &format!("marker_{id}: \"{text}\"\n");
        }
        out
    }
}

/// The most markers a dictionary file may hold: more than any of OpenCV's
/// predefined dictionaries (1024 at most), and a bound on the work of
/// checking that no two are equal in some rotation.
pub const MAX_DICTIONARY_MARKERS: usize = 4096;

/// The first of `earlier` that `code` equals in some rotation: (index, quarter turns).
fn duplicate_of(earlier: &[u64], code: u64, n: usize) -> Option<(usize, u8)> {
    let mut r = code;
    for turns in 0..4u8 {
        if let Some(other) = earlier.iter().position(|&c| c == r) {
            return Some((other, turns));
        }
        r = rotate_code(r, n);
    }
    None
}

fn turned(turns: u8) -> String {
    if turns == 0 { "again (the same code)".into() } else { format!("turned by {}°", 90 * u32::from(turns)) }
}

/// The code read with the grid's next corner (clockwise) taken as top-left:
/// `out[r][c] = in[c][n − 1 − r]`.
pub fn rotate_code(code: u64, n: usize) -> u64 {
    let mut out = 0u64;
    for r in 0..n {
        for c in 0..n {
            let bit = (code >> (n * n - 1 - (c * n + (n - 1 - r)))) & 1;
            out = (out << 1) | bit;
        }
    }
    out
}

/// Packs a bit grid (`bits[row][col]`, true = white) into a code.
pub fn bits_to_code(bits: &[Vec<bool>]) -> u64 {
    bits.iter().flatten().fold(0u64, |acc, &b| (acc << 1) | u64::from(b))
}

/// Unpacks a code into `bits[row][col]`.
pub fn code_to_bits(code: u64, n: usize) -> Vec<Vec<bool>> {
    (0..n).map(|r| (0..n).map(|c| (code >> (n * n - 1 - (r * n + c))) & 1 == 1).collect()).collect()
}

static ALL_DICTIONARIES: OnceLock<Vec<Dictionary>> = OnceLock::new();

/// Parses the committed data; it is part of the build, so a malformed line is
/// a programming error caught by the tests.
fn parse_all() -> Vec<Dictionary> {
    let mut out: Vec<Dictionary> = Vec::with_capacity(DictionaryName::ALL.len());
    for line in DATA.lines().filter(|l| !l.starts_with('#') && !l.trim().is_empty()) {
        if let Some(header) = line.strip_prefix("dict ") {
            let fields: Vec<&str> = header.split_whitespace().collect();
            let name = DictionaryName::ALL
                .into_iter()
                .find(|d| d.opencv_name() == fields[0])
                .expect("dictionary data names a known dictionary");
            out.push(Dictionary {
                name: name.opencv_name().to_string(),
                marker_size: fields[1].parse().expect("marker size"),
                codes: Vec::with_capacity(fields[2].parse().expect("marker count")),
                max_correction_bits: fields[3].parse().expect("correction bits"),
            });
        } else {
            let dict = out.last_mut().expect("codes follow a dict header");
            dict.codes.push(u64::from_str_radix(line.trim(), 16).expect("hex code"));
        }
    }
    for (d, name) in out.iter().zip(DictionaryName::ALL) {
        assert_eq!(d.name, name.opencv_name(), "dictionary data is in enum order");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn grid(rows: &[&str]) -> Vec<Vec<bool>> {
        rows.iter().map(|r| r.chars().map(|c| c == '1').collect()).collect()
    }

    #[test]
    fn every_dictionary_loads_with_opencv_sizes() {
        let expect = [
            (4, 50, 1),
            (4, 100, 1),
            (4, 250, 1),
            (4, 1000, 0),
            (5, 50, 3),
            (5, 100, 3),
            (5, 250, 2),
            (5, 1000, 2),
            (6, 50, 6),
            (6, 100, 5),
            (6, 250, 5),
            (6, 1000, 4),
            (7, 50, 9),
            (7, 100, 8),
            (7, 250, 8),
            (7, 1000, 6),
            (5, 1024, 1),
            (4, 30, 2),
            (5, 35, 4),
            (6, 2320, 4),
            (6, 587, 5),
            (6, 250, 5),
        ];
        for (name, (size, count, corr)) in DictionaryName::ALL.into_iter().zip(expect) {
            let d = name.dictionary();
            assert_eq!((d.marker_size, d.len(), d.max_correction_bits), (size, count, corr), "{name}");
            assert!(d.codes.iter().all(|&c| c < 1u64 << (size * size)));
        }
    }

    /// Bits read off OpenCV's drawn markers (`cv2.aruco.generateImageMarker`
    /// with one pixel per cell) and typed in by hand.
    #[test]
    fn codes_match_markers_drawn_by_opencv() {
        let d = DictionaryName::Dict6x6_100.dictionary();
        assert_eq!(d.bits(7).unwrap(), grid(&["100010", "001010", "010100", "001111", "001010", "011010"]));
        let d = DictionaryName::Dict4x4_50.dictionary();
        assert_eq!(d.bits(0).unwrap(), grid(&["1011", "0101", "0011", "0010"]));
        let d = DictionaryName::ArucoOriginal.dictionary();
        assert_eq!(d.bits(1).unwrap(), grid(&["10000", "10000", "10000", "10000", "10111"]));
    }

    #[test]
    fn small_dictionaries_are_prefixes_of_the_large_ones() {
        use DictionaryName::*;
        for (small, large) in [(Dict4x4_50, Dict4x4_1000), (Dict5x5_250, Dict5x5_1000), (Dict6x6_100, Dict6x6_1000)] {
            let (s, l) = (small.dictionary(), large.dictionary());
            assert_eq!(s.codes[..], l.codes[..s.len()]);
        }
    }

    #[test]
    fn names_parse_in_both_spellings() {
        assert_eq!("6x6_100".parse::<DictionaryName>().unwrap(), DictionaryName::Dict6x6_100);
        assert_eq!("DICT_7X7_1000".parse::<DictionaryName>().unwrap(), DictionaryName::Dict7x7_1000);
        assert_eq!("apriltag_36h11".parse::<DictionaryName>().unwrap(), DictionaryName::AprilTag36h11);
        assert!("8x8_50".parse::<DictionaryName>().is_err());
    }

    #[test]
    fn four_rotations_are_the_identity_and_lookup_finds_the_rotation() {
        let d = DictionaryName::Dict6x6_100.dictionary();
        let code = d.code(42).unwrap();
        let mut r = code;
        for k in 1..=4u8 {
            r = rotate_code(r, 6);
            if k < 4 {
                // Reading the grid from a rotated corner must be undone by the lookup.
                let found = d.identify(r, 0).unwrap();
                assert_eq!((found.id, (found.rotation + k) % 4), (42, 0));
            }
        }
        assert_eq!(r, code);
        assert_eq!(d.identify(code, 0), Some(Identified { id: 42, rotation: 0, bit_errors: 0 }));
    }
}
