//! The contract every number read from a file must meet: finite, and inside
//! a physically meaningful range. Every parser checks its numbers with
//! [`Range::check`] (or [`check_count`] for sizes), so that every message
//! says it the same way: the field, the value, the range and its unit.
//!
//! The ranges are wide enough for any real cell (positions within 10 km of
//! the origin, speeds up to 20 m/s, rates up to 100 kHz) and narrow enough
//! that sums, products and step counts built from them stay finite and
//! bounded.

use thiserror::Error;

/// A number outside its contract.
#[derive(Debug, Clone, PartialEq, Error)]
#[error("{field} = {value}: expected {range}")]
pub struct OutOfRange {
    /// The field, as the file names it (`robot.nav.v_max_m_s`, `column na`).
    pub field: String,
    /// The value found, as text (a float, or a count).
    pub value: String,
    /// The range, with its unit, as text (`a finite number in (0, 20] m/s`).
    pub range: String,
}

/// A closed or half-open interval of finite numbers with its unit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// Lower end.
    pub lo: f64,
    /// Upper end (always included).
    pub hi: f64,
    /// Whether `lo` itself is allowed.
    pub lo_included: bool,
    /// Unit for messages (`"m"`, `"m/s"`, `""` for none).
    pub unit: &'static str,
}

impl Range {
    /// `[lo, hi]`.
    pub const fn closed(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self { lo, hi, lo_included: true, unit }
    }

    /// `(lo, hi]`: for quantities that must be strictly positive.
    pub const fn above(lo: f64, hi: f64, unit: &'static str) -> Self {
        Self { lo, hi, lo_included: false, unit }
    }

    /// Whether `v` is finite and inside.
    pub fn contains(&self, v: f64) -> bool {
        v.is_finite() && v <= self.hi && if self.lo_included { v >= self.lo } else { v > self.lo }
    }

    /// `v` when it is inside, else an error naming `field`, `v` and the range.
    pub fn check(&self, field: &str, v: f64) -> Result<f64, OutOfRange> {
        if self.contains(v) {
            Ok(v)
        } else {
            Err(OutOfRange { field: field.to_string(), value: show(v), range: self.describe() })
        }
    }

    /// Checks every element of `values`, naming the first bad one `field[i]`.
    pub fn check_all(&self, field: &str, values: &[f64]) -> Result<(), OutOfRange> {
        for (i, v) in values.iter().enumerate() {
            self.check(&format!("{field}[{i}]"), *v)?;
        }
        Ok(())
    }

    /// The range as words, e.g. `a finite number in (0, 20] m/s`.
    pub fn describe(&self) -> String {
        let open = if self.lo_included { '[' } else { '(' };
        let unit = if self.unit.is_empty() { String::new() } else { format!(" {}", self.unit) };
        format!("a finite number in {open}{}, {}]{unit}", self.lo, self.hi)
    }
}

/// A number for a message: plain when moderate, in exponent form when huge
/// or tiny (`1e308`, not 309 digits).
pub fn show(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-6..1e15).contains(&a) { format!("{v:e}") } else { format!("{v}") }
}

/// Checks a count (rows, chains, samples, steps) against `max`; `option`
/// names how a user raises the bound (a command-line flag), if there is one.
pub fn check_count(field: &str, value: u64, min: u64, max: u64, option: Option<&str>) -> Result<u64, OutOfRange> {
    if (min..=max).contains(&value) {
        return Ok(value);
    }
    let raise = match option {
        Some(o) if value > max => format!(" ({o} raises the bound)"),
        _ => String::new(),
    };
    Err(OutOfRange {
        field: field.to_string(),
        value: value.to_string(),
        range: format!("a count in [{min}, {max}]{raise}"),
    })
}

/// Bytes that are not UTF-8 text, and where the first bad byte is.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("not UTF-8 text: invalid byte 0x{byte:02x} at line {line}, column {column}")]
pub struct NotUtf8 {
    /// 1-based line of the first invalid byte.
    pub line: usize,
    /// 1-based column (in bytes) of the first invalid byte.
    pub column: usize,
    /// The byte.
    pub byte: u8,
}

/// `bytes` as text, or where they stop being UTF-8.
pub fn utf8(bytes: &[u8]) -> Result<&str, NotUtf8> {
    std::str::from_utf8(bytes).map_err(|e| {
        let good = &bytes[..e.valid_up_to()];
        let line = good.iter().filter(|&&b| b == b'\n').count() + 1;
        let column = good.len() - good.iter().rposition(|&b| b == b'\n').map_or(0, |i| i + 1) + 1;
        NotUtf8 { line, column, byte: bytes.get(e.valid_up_to()).copied().unwrap_or(0) }
    })
}

/// A position coordinate in a cell or world frame, m (10 km around the origin).
pub const POSITION_M: Range = Range::closed(-1e4, 1e4, "m");
/// A length that must be positive (sizes, radii, distances, tolerances), m.
pub const LENGTH_M: Range = Range::above(0.0, 1e4, "m");
/// A length that may be zero (offsets, lifts, blur radii), m.
pub const LENGTH_OR_ZERO_M: Range = Range::closed(0.0, 1e4, "m");
/// An angle in a file, degrees (ten turns either way).
pub const ANGLE_DEG: Range = Range::closed(-3600.0, 3600.0, "°");
/// An angle, radians (ten turns either way).
pub const ANGLE_RAD: Range = Range::closed(-20.0 * std::f64::consts::PI, 20.0 * std::f64::consts::PI, "rad");
/// A linear speed of a robot or a person, m/s.
pub const SPEED_M_S: Range = Range::above(0.0, 20.0, "m/s");
/// A linear speed that may be zero (a person standing), m/s.
pub const SPEED_OR_ZERO_M_S: Range = Range::closed(0.0, 20.0, "m/s");
/// An angular speed, rad/s.
pub const ANGULAR_SPEED_RAD_S: Range = Range::above(0.0, 100.0, "rad/s");
/// A linear acceleration or deceleration, m/s².
pub const ACCEL_M_S2: Range = Range::above(0.0, 1000.0, "m/s²");
/// A sampling or control rate, Hz.
pub const RATE_HZ: Range = Range::above(0.0, 1e5, "Hz");
/// A control rate: at least 1 Hz (a step of at most one second).
pub const CONTROL_RATE_HZ: Range = Range::closed(1.0, 1e5, "Hz");
/// A duration that must be positive (about 11.6 days at most), s.
pub const DURATION_S: Range = Range::above(0.0, 1e6, "s");
/// A duration or time that may be zero, s.
pub const DURATION_OR_ZERO_S: Range = Range::closed(0.0, 1e6, "s");
/// A probability.
pub const PROBABILITY: Range = Range::closed(0.0, 1.0, "");
/// A dimensionless positive gain or field parameter.
pub const GAIN: Range = Range::above(0.0, 1e9, "");
/// A dimensionless gain or field parameter that may be zero.
pub const GAIN_OR_ZERO: Range = Range::closed(0.0, 1e9, "");

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_reject_non_finite_and_outside_values_naming_field_and_range() {
        assert_eq!(SPEED_M_S.check("v", 1.5), Ok(1.5));
        for bad in [0.0, -1.0, 1e308, f64::NAN, f64::INFINITY] {
            let e = SPEED_M_S.check("robot.v_max_m_s", bad).unwrap_err().to_string();
            assert!(e.contains("robot.v_max_m_s") && e.contains("(0, 20] m/s"), "{e}");
        }
        assert_eq!(SPEED_M_S.check("v", 1e308).unwrap_err().value, "1e308");
        assert_eq!(show(1e-320), "1e-320");
        assert_eq!(show(-0.25), "-0.25");
        assert!(POSITION_M.contains(-1e4) && !POSITION_M.contains(-1e308));
        assert!(RATE_HZ.check("rate_hz", 1e-320).is_ok(), "1e-320 is positive: CONTROL_RATE_HZ bounds it");
        assert!(CONTROL_RATE_HZ.check("rate_hz", 1e-320).is_err());
        let e = POSITION_M.check_all("start", &[0.0, -1e308]).unwrap_err();
        assert_eq!(e.field, "start[1]");
    }

    #[test]
    fn non_utf8_bytes_are_located() {
        assert_eq!(utf8(b"a,b\n1,2\n"), Ok("a,b\n1,2\n"));
        let e = utf8(b"id,zone\nD1,c\xffover\n").unwrap_err();
        assert_eq!((e.line, e.column, e.byte), (2, 5, 0xff));
        assert!(e.to_string().contains("line 2, column 5"), "{e}");
    }

    #[test]
    fn counts_name_the_option_that_raises_them() {
        assert_eq!(check_count("chains", 4, 1, 64, None), Ok(4));
        let e = check_count("plan.chains", 4_294_967_296, 1, 1024, Some("--max-chains")).unwrap_err().to_string();
        assert!(e.contains("plan.chains = 4294967296") && e.contains("[1, 1024]") && e.contains("--max-chains"), "{e}");
        let e = check_count("rows", 0, 1, 10, Some("--max-rows")).unwrap_err().to_string();
        assert!(!e.contains("--max-rows"), "too few is not fixed by raising the bound: {e}");
    }
}
