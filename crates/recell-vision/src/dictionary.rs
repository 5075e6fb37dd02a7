//! OpenCV's predefined ArUco dictionaries, bit for bit.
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
#[derive(Debug, Clone)]
pub struct Dictionary {
    /// Which predefined dictionary this is.
    pub name: DictionaryName,
    /// Number of inner bits per side (4 to 7), without the black border.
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
            dictionary: self.name.opencv_name(),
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
                name,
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
        assert_eq!(d.name, name, "dictionary data is in enum order");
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
