//! How a field of a CSV row struct is written and read back, for `#[serde(with = "...")]`.
//!
//! Each module writes a value exactly as the project's files have always shown it (a fixed
//! number of decimals, Rust's shortest round-trip form, `0`/`1` for flags, `;`-joined lists) and
//! reads that text back. Fields without an attribute use the csv crate's own form (integers and
//! strings as written, an empty field for `None`).

use serde::de::Error as _;
use serde::{Deserialize, Deserializer, Serializer};

/// Defines a float format `$plain` for `f64` and `$opt` for `Option<f64>` (empty when `None`).
macro_rules! float_format {
    ($plain:ident, $opt:ident, $doc:literal, $fmt:literal) => {
        #[doc = $doc]
        pub mod $plain {
            use serde::{Deserialize, Deserializer, Serializer};

            /// Writes the value.
            pub fn serialize<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
                s.collect_str(&format_args!($fmt, x))
            }

            /// Reads the value.
            pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<f64, D::Error> {
                f64::deserialize(d)
            }
        }

        #[doc = $doc]
        /// An empty field is `None`.
        pub mod $opt {
            use serde::{Deserialize, Deserializer, Serializer};

            /// Writes the value, or an empty field.
            pub fn serialize<S: Serializer>(x: &Option<f64>, s: S) -> Result<S::Ok, S::Error> {
                match x {
                    Some(v) => s.collect_str(&format_args!($fmt, v)),
                    None => s.serialize_none(),
                }
            }

            /// Reads the value; an empty field is `None`.
            pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<f64>, D::Error> {
                Option::<f64>::deserialize(d)
            }
        }
    };
}

float_format!(fixed1, opt_fixed1, "One decimal (`{:.1}`).", "{:.1}");
float_format!(fixed3, opt_fixed3, "Three decimals (`{:.3}`).", "{:.3}");
float_format!(fixed6, opt_fixed6, "Six decimals (`{:.6}`).", "{:.6}");
float_format!(sci6, opt_sci6, "Scientific with six decimals (`{:.6e}`, e.g. `1.000000e-3`).", "{:.6e}");
float_format!(shortest, opt_shortest, "Rust's shortest round-trip form (`{:?}`, e.g. `0.5`, `1.0`, `-inf`).", "{:?}");

/// A flag as `1` / `0`.
pub mod bit {
    use super::*;

    /// Writes `1` or `0`.
    pub fn serialize<S: Serializer>(x: &bool, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_u8(*x as u8)
    }

    /// Reads `1` or `0`.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<bool, D::Error> {
        match u8::deserialize(d)? {
            0 => Ok(false),
            1 => Ok(true),
            n => Err(D::Error::custom(format!("{n} is not a flag (0 or 1)"))),
        }
    }
}

/// An optional flag as `1` / `0`, empty when `None`.
pub mod opt_bit {
    use super::*;

    /// Writes `1`, `0` or an empty field.
    pub fn serialize<S: Serializer>(x: &Option<bool>, s: S) -> Result<S::Ok, S::Error> {
        match x {
            Some(v) => s.serialize_u8(*v as u8),
            None => s.serialize_none(),
        }
    }

    /// Reads `1`, `0` or an empty field.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Option<bool>, D::Error> {
        match Option::<u8>::deserialize(d)? {
            None => Ok(None),
            Some(0) => Ok(Some(false)),
            Some(1) => Ok(Some(true)),
            Some(n) => Err(D::Error::custom(format!("{n} is not a flag (0 or 1)"))),
        }
    }
}

/// Organ ids joined by `;` (`3;17;5`; empty for none).
pub mod ids {
    use super::*;

    /// Writes the ids.
    pub fn serialize<S: Serializer>(x: &[u32], s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&x.iter().map(|v| v.to_string()).collect::<Vec<_>>().join(";"))
    }

    /// Reads the ids.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<u32>, D::Error> {
        let text = String::deserialize(d)?;
        text.split(';')
            .filter(|x| !x.is_empty())
            .map(|x| x.parse().map_err(|_| D::Error::custom(format!("`{x}` is not an id"))))
            .collect()
    }
}

/// Floats in the shortest round-trip form joined by `;` (`0.5;-inf`; empty for none).
pub mod shortest_list {
    use super::*;

    /// Writes the values.
    pub fn serialize<S: Serializer>(x: &[f64], s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&x.iter().map(|v| format!("{v:?}")).collect::<Vec<_>>().join(";"))
    }

    /// Reads the values.
    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Vec<f64>, D::Error> {
        let text = String::deserialize(d)?;
        text.split(';')
            .filter(|x| !x.is_empty())
            .map(|x| x.parse().map_err(|_| D::Error::custom(format!("`{x}` is not a number"))))
            .collect()
    }
}

/// A value written with `Display` and read with `FromStr` (e.g. a label variant's name).
pub mod display {
    use super::*;
    use std::fmt::Display;
    use std::str::FromStr;

    /// Writes the value's `Display` form.
    pub fn serialize<T: Display, S: Serializer>(x: &T, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(x)
    }

    /// Reads the value with `FromStr`.
    pub fn deserialize<'de, T, D>(d: D) -> Result<T, D::Error>
    where
        T: FromStr,
        T::Err: Display,
        D: Deserializer<'de>,
    {
        String::deserialize(d)?.parse().map_err(D::Error::custom)
    }
}
