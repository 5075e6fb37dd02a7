//! Serde for `f64` values that may be infinite or NaN (an infinite
//! separation: nobody in view): JSON has no such numbers, so they are
//! written as the strings `"inf"`, `"-inf"` and `"nan"`, and read back to
//! the same value. Finite values are plain numbers.

use serde::{Deserialize, Deserializer, Serializer};

/// Writes `x`.
pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    if x.is_finite() {
        s.serialize_f64(*x)
    } else if x.is_nan() {
        s.serialize_str("nan")
    } else if *x > 0.0 {
        s.serialize_str("inf")
    } else {
        s.serialize_str("-inf")
    }
}

#[derive(Deserialize)]
#[serde(untagged)]
enum Repr {
    Number(f64),
    Text(String),
}

/// Reads what [`serialize`] wrote.
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
    match Repr::deserialize(d)? {
        Repr::Number(x) => Ok(x),
        Repr::Text(t) => match t.as_str() {
            "inf" => Ok(f64::INFINITY),
            "-inf" => Ok(f64::NEG_INFINITY),
            "nan" => Ok(f64::NAN),
            other => {
                Err(serde::de::Error::custom(format!("`{other}`: expected a number, \"inf\", \"-inf\" or \"nan\"")))
            }
        },
    }
}

#[cfg(test)]
mod tests {
    use serde::{Deserialize, Serialize};

    #[derive(Debug, Serialize, Deserialize)]
    struct S {
        #[serde(with = "super")]
        x: f64,
    }

    #[test]
    fn every_value_round_trips_exactly() {
        for x in [0.1, -3.5e-300, 1e300, f64::INFINITY, f64::NEG_INFINITY, 0.30000000000000004] {
            let text = serde_json::to_string(&S { x }).unwrap();
            assert_eq!(serde_json::from_str::<S>(&text).unwrap().x.to_bits(), x.to_bits(), "{text}");
        }
        assert!(serde_json::from_str::<S>(r#"{"x":"nan"}"#).unwrap().x.is_nan());
        assert!(serde_json::from_str::<S>(r#"{"x":"big"}"#).is_err());
    }
}
