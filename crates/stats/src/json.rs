//! Serde helpers: non-finite numbers are written as the strings `"inf"`, `"-inf"` and
//! `"nan"`, since JSON has no such numbers and `null` would hide what happened.

use serde::{Serialize, Serializer};

/// An `f64` that serializes as a number when finite, else as `"inf"`, `"-inf"` or `"nan"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JsonNumber(pub f64);

impl Serialize for JsonNumber {
    fn serialize<S: Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        let v = self.0;
        if v.is_finite() {
            s.serialize_f64(v)
        } else if v.is_nan() {
            s.serialize_str("nan")
        } else if v > 0.0 {
            s.serialize_str("inf")
        } else {
            s.serialize_str("-inf")
        }
    }
}

pub(crate) fn num<S: Serializer>(v: &f64, s: S) -> Result<S::Ok, S::Error> {
    JsonNumber(*v).serialize(s)
}

pub(crate) fn nums<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
    s.collect_seq(v.iter().map(|&x| JsonNumber(x)))
}

/// One number for a single regressor, a list for several.
pub(crate) fn num_or_list<S: Serializer>(v: &[f64], s: S) -> Result<S::Ok, S::Error> {
    if let [one] = v {
        num(one, s)
    } else {
        nums(v, s)
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn non_finite_numbers_become_strings() {
        let v = [1.5, f64::INFINITY, f64::NEG_INFINITY, f64::NAN].map(JsonNumber);
        assert_eq!(
            serde_json::to_string(&v).unwrap(),
            r#"[1.5,"inf","-inf","nan"]"#
        );
    }
}
