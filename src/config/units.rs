//! Physical units and quantities for pipeline files.
//!
//! Pipeline files state physical quantities as text, e.g. `"0.5 deg/√h"`,
//! `"3 mg"` or `"200 Hz"`. This module turns such text into SI values — radians
//! (rad), metres (m) and seconds (s) — and checks their [`Dimension`], so that an
//! angle random walk cannot silently be given in `deg/s`.
//!
//! Radians are treated as a base dimension (unlike strict SI, where they are
//! dimensionless) so that an angular rate (`rad/s`) is never mistaken for a
//! frequency (`1/s`).
//!
//! # Unit grammar
//!
//! * Atoms: see the table in [`parse_unit`]; `1` is the dimensionless unit.
//! * Multiplication: a space, `*`, `·`, `⋅` or `×` (`m s^-2`, `m·s^-2`).
//! * Division: `/`, left-associative, so `a/b/c` is `a/(b c)`. A multiplication
//!   after a `/` (`deg/s h`) is rejected as ambiguous; write `deg/s/h`,
//!   `deg/(s h)` or `deg h/s` instead.
//! * Powers: `^2`, `^-1`, `^0.5`, `^1.5`, `^(-2)` or superscripts (`²`, `³`,
//!   `⁻¹`). Exponents must be multiples of 0.5.
//! * Square roots: `√h`, `√(h)` or `sqrt(h)`, all meaning `h^0.5`.
//! * Parentheses group: `(m/s)^2`, `deg/(s h)`.

use std::f64::consts::PI;
use std::fmt;
use std::iter::Peekable;
use std::str::FromStr;

use thiserror::Error;

use crate::nav::earth::STANDARD_GRAVITY_M_S2;
use crate::suggest::suggest;

/// One degree in radians.
const DEG: f64 = PI / 180.0;

/// Physical dimension of a quantity: exponents of angle (rad), length (m) and
/// time (s).
///
/// Each exponent is stored as *twice* its value, so half powers such as the
/// `√h` in `deg/√h` are represented exactly. Exponents can range from -64 to
/// 63.5.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Default)]
pub struct Dimension {
    angle2: i8,
    length2: i8,
    time2: i8,
}

/// Human-readable information about a named dimension.
struct Named {
    dimension: Dimension,
    name: &'static str,
    examples: &'static [&'static str],
}

/// Named dimensions, used in error messages.
const NAMED: &[Named] = &[
    Named {
        dimension: Dimension::DIMENSIONLESS,
        name: "dimensionless number",
        examples: &["ppm", "%"],
    },
    Named {
        dimension: Dimension::ANGLE,
        name: "angle",
        examples: &["deg", "mrad", "arcsec"],
    },
    Named {
        dimension: Dimension::ANGULAR_RATE,
        name: "angular rate",
        examples: &["deg/s", "deg/h"],
    },
    Named {
        dimension: Dimension::LENGTH,
        name: "length",
        examples: &["m", "mm"],
    },
    Named {
        dimension: Dimension::VELOCITY,
        name: "velocity",
        examples: &["m/s", "km/h"],
    },
    Named {
        dimension: Dimension::ACCELERATION,
        name: "acceleration",
        examples: &["m/s^2", "mg"],
    },
    Named {
        dimension: Dimension::TIME,
        name: "time",
        examples: &["s", "h"],
    },
    Named {
        dimension: Dimension::FREQUENCY,
        name: "frequency",
        examples: &["Hz", "1/s"],
    },
    Named {
        dimension: Dimension::ANGLE_RANDOM_WALK,
        name: "angle random walk",
        examples: &["deg/√h", "deg/s/√Hz"],
    },
    Named {
        dimension: Dimension::VELOCITY_RANDOM_WALK,
        name: "velocity random walk",
        examples: &["m/s/√h", "mg/√Hz"],
    },
    Named {
        dimension: Dimension::RATE_RANDOM_WALK,
        name: "rate random walk",
        examples: &["deg/h/√h", "deg/h^1.5"],
    },
    Named {
        dimension: Dimension::ACCEL_RANDOM_WALK,
        name: "acceleration random walk",
        examples: &["m/s/h^1.5", "mg/√h"],
    },
    Named {
        dimension: Dimension::RATE_RAMP,
        name: "rate ramp",
        examples: &["deg/h^2", "deg/s/h"],
    },
    Named {
        dimension: Dimension::ACCEL_RAMP,
        name: "acceleration ramp",
        examples: &["m/s^3", "mg/h"],
    },
];

/// Why a power of a dimension could not be formed.
enum PowError {
    /// The result would need a quarter (or finer) power.
    Fraction,
    /// An exponent would leave the representable range.
    Overflow,
}

impl Dimension {
    /// No dimension (SI unit `1`): ratios, scale factors, ppm, %.
    pub const DIMENSIONLESS: Self = Self::from_twice_exponents(0, 0, 0);
    /// Angle, SI unit rad.
    pub const ANGLE: Self = Self::from_twice_exponents(2, 0, 0);
    /// Angular rate, SI unit rad/s.
    pub const ANGULAR_RATE: Self = Self::from_twice_exponents(2, 0, -2);
    /// Length, SI unit m.
    pub const LENGTH: Self = Self::from_twice_exponents(0, 2, 0);
    /// Velocity, SI unit m/s.
    pub const VELOCITY: Self = Self::from_twice_exponents(0, 2, -2);
    /// Acceleration or specific force, SI unit m/s².
    pub const ACCELERATION: Self = Self::from_twice_exponents(0, 2, -4);
    /// Time, SI unit s.
    pub const TIME: Self = Self::from_twice_exponents(0, 0, 2);
    /// Frequency, SI unit 1/s (Hz).
    pub const FREQUENCY: Self = Self::from_twice_exponents(0, 0, -2);
    /// Angle random walk, SI unit rad/s^0.5 (= rad/√s); `deg/√h`,
    /// `deg/s/√Hz` and `deg/h/√Hz` all have this dimension.
    pub const ANGLE_RANDOM_WALK: Self = Self::from_twice_exponents(2, 0, -1);
    /// Velocity random walk, SI unit m/s^1.5 (= m/s/√s), e.g. `m/s/√h`.
    pub const VELOCITY_RANDOM_WALK: Self = Self::from_twice_exponents(0, 2, -3);
    /// Rate random walk, SI unit rad/s^1.5 (= rad/s/√s), e.g. `deg/h/√h`
    /// (= `deg/h^1.5`).
    pub const RATE_RANDOM_WALK: Self = Self::from_twice_exponents(2, 0, -3);
    /// Acceleration random walk, SI unit m/s^2.5 (= m/s²/√s), e.g. `m/s/h^1.5`.
    pub const ACCEL_RANDOM_WALK: Self = Self::from_twice_exponents(0, 2, -5);
    /// Rate ramp, SI unit rad/s², e.g. `deg/h^2`.
    pub const RATE_RAMP: Self = Self::from_twice_exponents(2, 0, -4);
    /// Acceleration ramp, SI unit m/s³, e.g. `mg/h`.
    pub const ACCEL_RAMP: Self = Self::from_twice_exponents(0, 2, -6);

    /// Builds a dimension from *twice* the exponents of angle (rad), length (m)
    /// and time (s); e.g. rad/√s is `from_twice_exponents(2, 0, -1)`.
    pub const fn from_twice_exponents(angle: i8, length: i8, time: i8) -> Self {
        Self {
            angle2: angle,
            length2: length,
            time2: time,
        }
    }

    /// Twice the exponents of angle (rad), length (m) and time (s), in that
    /// order; the inverse of [`Dimension::from_twice_exponents`].
    pub const fn twice_exponents(self) -> (i8, i8, i8) {
        (self.angle2, self.length2, self.time2)
    }

    /// Whether all exponents are zero (SI unit `1`).
    pub const fn is_dimensionless(self) -> bool {
        self.angle2 == 0 && self.length2 == 0 && self.time2 == 0
    }

    /// Dimension of a product of quantities with dimensions `self` and `rhs`
    /// (exponents add); `None` if an exponent leaves the representable range.
    pub fn checked_mul(self, rhs: Self) -> Option<Self> {
        Some(Self {
            angle2: self.angle2.checked_add(rhs.angle2)?,
            length2: self.length2.checked_add(rhs.length2)?,
            time2: self.time2.checked_add(rhs.time2)?,
        })
    }

    /// Dimension of the quotient `self / rhs` (exponents subtract); `None` if
    /// an exponent leaves the representable range.
    pub fn checked_div(self, rhs: Self) -> Option<Self> {
        Some(Self {
            angle2: self.angle2.checked_sub(rhs.angle2)?,
            length2: self.length2.checked_sub(rhs.length2)?,
            time2: self.time2.checked_sub(rhs.time2)?,
        })
    }

    /// Dimension of `self` raised to the power `twice_exponent / 2` (so `1`
    /// is a square root, `4` a square); `None` if an exponent leaves the
    /// representable range or would not be a multiple of 0.5.
    pub fn checked_pow(self, twice_exponent: i32) -> Option<Self> {
        self.pow_twice(twice_exponent).ok()
    }

    /// [`Dimension::checked_pow`] with the reason for failure.
    fn pow_twice(self, twice_exponent: i32) -> Result<Self, PowError> {
        let scale = |e2: i8| {
            let quadruple = i32::from(e2)
                .checked_mul(twice_exponent)
                .ok_or(PowError::Overflow)?;
            if quadruple % 2 != 0 {
                return Err(PowError::Fraction);
            }
            i8::try_from(quadruple / 2).map_err(|_| PowError::Overflow)
        };
        Ok(Self {
            angle2: scale(self.angle2)?,
            length2: scale(self.length2)?,
            time2: scale(self.time2)?,
        })
    }

    /// Human name of the dimension, e.g. `"angle random walk"` for rad/s^0.5;
    /// `None` for dimensions without a name (e.g. m³).
    pub fn name(self) -> Option<&'static str> {
        self.named().map(|n| n.name)
    }

    /// Typical units of the dimension as written in pipeline files, e.g.
    /// `["deg/√h", "deg/s/√Hz"]` for an angle random walk; empty for
    /// dimensions without a name.
    pub fn examples(self) -> &'static [&'static str] {
        self.named().map_or(&[], |n| n.examples)
    }

    fn named(self) -> Option<&'static Named> {
        NAMED.iter().find(|n| n.dimension == self)
    }

    /// Noun phrase for messages, e.g. "an angular rate (rad/s)".
    fn describe(self) -> String {
        match self.name() {
            Some(name) if self.is_dimensionless() => format!("a {name}"),
            Some(name) => {
                let article = if name.starts_with(['a', 'e', 'i', 'o', 'u']) {
                    "an"
                } else {
                    "a"
                };
                format!("{article} {name} ({self})")
            }
            None => format!("a quantity in {self}"),
        }
    }
}

/// Renders the SI unit of the dimension, e.g. `rad/s`, `m/s^2`, `rad/s^0.5`,
/// `1/s`, or `1` when dimensionless. The output is accepted by [`parse_unit`].
impl fmt::Display for Dimension {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        fn push_power(out: &mut String, symbol: &str, twice: i32) {
            out.push_str(symbol);
            match twice {
                2 => {}
                t if t % 2 == 0 => out.push_str(&format!("^{}", t / 2)),
                t => out.push_str(&format!("^{}.5", t / 2)),
            }
        }
        let parts = [
            ("rad", i32::from(self.angle2)),
            ("m", i32::from(self.length2)),
            ("s", i32::from(self.time2)),
        ];
        let mut out = String::new();
        for &(symbol, twice) in parts.iter().filter(|(_, t)| *t > 0) {
            if !out.is_empty() {
                out.push('·');
            }
            push_power(&mut out, symbol, twice);
        }
        if out.is_empty() {
            out.push('1');
        }
        for &(symbol, twice) in parts.iter().filter(|(_, t)| *t < 0) {
            out.push('/');
            push_power(&mut out, symbol, -twice);
        }
        f.pad(&out)
    }
}

/// A parsed unit: a scale factor to SI and a dimension.
///
/// A value `x` in this unit equals `x * factor` in the SI unit of
/// `dimension` (rad, m, s and their products).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Unit {
    /// SI value of one of this unit, e.g. π/180/60 (rad/√s) for `deg/√h`.
    pub factor: f64,
    /// Dimension of the unit.
    pub dimension: Dimension,
}

impl Unit {
    /// The dimensionless unit `1`.
    const ONE: Self = Self {
        factor: 1.0,
        dimension: Dimension::DIMENSIONLESS,
    };

    /// Converts a value in this unit to SI (rad, m, s).
    pub fn to_si(&self, value: f64) -> f64 {
        value * self.factor
    }

    /// Converts an SI value (rad, m, s) to this unit, e.g. an angle random walk
    /// in rad/√s to deg/√h for a report.
    pub fn from_si(&self, si: f64) -> f64 {
        si / self.factor
    }

    fn checked_mul(self, rhs: Self) -> Option<Self> {
        Some(Self {
            factor: self.factor * rhs.factor,
            dimension: self.dimension.checked_mul(rhs.dimension)?,
        })
    }

    fn checked_div(self, rhs: Self) -> Option<Self> {
        Some(Self {
            factor: self.factor / rhs.factor,
            dimension: self.dimension.checked_div(rhs.dimension)?,
        })
    }
}

/// Parses a unit string; same as [`parse_unit`].
impl FromStr for Unit {
    type Err = UnitError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        parse_unit(s)
    }
}

/// Errors from parsing units and quantities. Every message is a complete
/// sentence naming the offending text.
#[derive(Debug, Clone, PartialEq, Eq, Error)]
pub enum UnitError {
    /// The unit string was empty or blank.
    #[error("The unit is empty; write a unit such as `deg/h`, or `1` for a dimensionless value.")]
    EmptyUnit,
    /// The quantity string was empty or blank.
    #[error(
        "The quantity is empty; write a number followed by a unit, such as `0.5 deg/√h`, or a bare number for a dimensionless value."
    )]
    EmptyQuantity,
    /// A unit name is not known.
    #[error("{}", unknown_unit_message(.input, .atom, .suggestion))]
    UnknownUnit {
        /// The whole text being parsed.
        input: String,
        /// The unknown unit name, e.g. `dg`.
        atom: String,
        /// `input` with `atom` replaced by the closest known unit, if one is
        /// close (see [`crate::suggest::suggest`]), e.g. `deg/s` for `dg/s`.
        suggestion: Option<String>,
    },
    /// An exponent is not a multiple of 0.5, e.g. `h^0.3`.
    #[error(
        "The exponent `{exponent}` in `{input}` is not supported; only whole and half powers such as `^2`, `^-1`, `^0.5` or `^1.5` are allowed."
    )]
    BadExponent {
        /// The whole text being parsed.
        input: String,
        /// The exponent as written, e.g. `0.3`.
        exponent: String,
    },
    /// Powers are too large to represent, e.g. `s^100`.
    #[error(
        "The powers in `{input}` are too large; exponents of rad, m and s must stay between -64 and 63.5 and the scale factor must be representable."
    )]
    ExponentOverflow {
        /// The whole text being parsed.
        input: String,
    },
    /// The unit does not follow the grammar, e.g. `m//s` or `deg/s h`.
    #[error("Cannot parse the unit in `{input}`: {detail}.")]
    Syntax {
        /// The whole text being parsed.
        input: String,
        /// What went wrong and where (character positions count from 1).
        detail: String,
    },
    /// A quantity does not start with a valid, finite number.
    #[error("`{input}` is not a valid quantity: {detail}.")]
    MalformedNumber {
        /// The whole quantity text.
        input: String,
        /// What is wrong with the number.
        detail: &'static str,
    },
    /// The quantity or unit has a different dimension than required.
    #[error("{}", wrong_dimension_message(.input, *.found, *.expected))]
    WrongDimension {
        /// The quantity or unit text as written.
        input: String,
        /// Dimension of `input`.
        found: Dimension,
        /// Dimension the caller required.
        expected: Dimension,
    },
}

fn unknown_unit_message(input: &str, atom: &str, suggestion: &Option<String>) -> String {
    match suggestion {
        Some(s) => format!("Unknown unit `{atom}` in `{input}`; did you mean `{s}`?"),
        None => {
            let known: Vec<&str> = ATOMS.iter().map(|a| a.names[0]).collect();
            format!(
                "Unknown unit `{atom}` in `{input}`; known units are {} and 1 (dimensionless), combined with `/`, `*`, `^` and `√`.",
                known.join(", ")
            )
        }
    }
}

fn wrong_dimension_message(input: &str, found: Dimension, expected: Dimension) -> String {
    let head = format!(
        "`{input}` is {}, but {} was expected",
        found.describe(),
        expected.describe()
    );
    let examples: Vec<String> = expected
        .examples()
        .iter()
        .map(|e| format!("`{e}`"))
        .collect();
    let list = match examples.as_slice() {
        [] => return format!("{head}."),
        [only] => only.clone(),
        [init @ .., last] => format!("{} or {last}", init.join(", ")),
    };
    if expected.is_dimensionless() {
        format!("{head}; use a bare number or a unit such as {list}.")
    } else {
        format!("{head}; use a unit such as {list}.")
    }
}

/// A named unit and its SI value.
struct Atom {
    /// Spellings; the first one is listed in error messages.
    names: &'static [&'static str],
    /// SI value of one of this unit.
    factor: f64,
    dimension: Dimension,
}

/// Known unit names.
const ATOMS: &[Atom] = &[
    Atom {
        names: &["rad"],
        factor: 1.0,
        dimension: Dimension::ANGLE,
    },
    Atom {
        names: &["mrad"],
        factor: 1e-3,
        dimension: Dimension::ANGLE,
    },
    Atom {
        names: &["urad", "µrad", "μrad"],
        factor: 1e-6,
        dimension: Dimension::ANGLE,
    },
    Atom {
        names: &["deg", "°"],
        factor: DEG,
        dimension: Dimension::ANGLE,
    },
    Atom {
        names: &["arcmin"],
        factor: DEG / 60.0,
        dimension: Dimension::ANGLE,
    },
    Atom {
        names: &["arcsec"],
        factor: DEG / 3600.0,
        dimension: Dimension::ANGLE,
    },
    Atom {
        names: &["rev"],
        factor: 2.0 * PI,
        dimension: Dimension::ANGLE,
    },
    Atom {
        names: &["m"],
        factor: 1.0,
        dimension: Dimension::LENGTH,
    },
    Atom {
        names: &["mm"],
        factor: 1e-3,
        dimension: Dimension::LENGTH,
    },
    Atom {
        names: &["cm"],
        factor: 1e-2,
        dimension: Dimension::LENGTH,
    },
    Atom {
        names: &["km"],
        factor: 1e3,
        dimension: Dimension::LENGTH,
    },
    Atom {
        names: &["um", "µm", "μm"],
        factor: 1e-6,
        dimension: Dimension::LENGTH,
    },
    Atom {
        names: &["s", "sec"],
        factor: 1.0,
        dimension: Dimension::TIME,
    },
    Atom {
        names: &["ms"],
        factor: 1e-3,
        dimension: Dimension::TIME,
    },
    Atom {
        names: &["us", "µs", "μs"],
        factor: 1e-6,
        dimension: Dimension::TIME,
    },
    Atom {
        names: &["min"],
        factor: 60.0,
        dimension: Dimension::TIME,
    },
    Atom {
        names: &["h", "hr"],
        factor: 3600.0,
        dimension: Dimension::TIME,
    },
    Atom {
        names: &["Hz"],
        factor: 1.0,
        dimension: Dimension::FREQUENCY,
    },
    Atom {
        names: &["kHz"],
        factor: 1e3,
        dimension: Dimension::FREQUENCY,
    },
    Atom {
        names: &["g"],
        factor: STANDARD_GRAVITY_M_S2,
        dimension: Dimension::ACCELERATION,
    },
    Atom {
        names: &["mg"],
        factor: STANDARD_GRAVITY_M_S2 * 1e-3,
        dimension: Dimension::ACCELERATION,
    },
    Atom {
        names: &["ug", "µg", "μg"],
        factor: STANDARD_GRAVITY_M_S2 * 1e-6,
        dimension: Dimension::ACCELERATION,
    },
    Atom {
        names: &["ppm"],
        factor: 1e-6,
        dimension: Dimension::DIMENSIONLESS,
    },
    Atom {
        names: &["ppb"],
        factor: 1e-9,
        dimension: Dimension::DIMENSIONLESS,
    },
    Atom {
        names: &["%"],
        factor: 1e-2,
        dimension: Dimension::DIMENSIONLESS,
    },
];

/// Parses a unit string into its SI factor and dimension.
///
/// Known units (SI value in brackets):
///
/// * angle: `rad`, `mrad`, `urad`/`µrad`, `deg`/`°` (π/180 rad), `arcmin`,
///   `arcsec`, `rev` (2π rad);
/// * length: `m`, `mm`, `cm`, `km`, `um`/`µm`;
/// * time: `s`/`sec`, `ms`, `us`/`µs`, `min` (60 s), `h`/`hr` (3600 s);
/// * frequency: `Hz`, `kHz`;
/// * acceleration: `g` (9.80665 m/s²), `mg`, `ug`/`µg`/`μg`;
/// * dimensionless: `ppm` (1e-6), `ppb` (1e-9), `%` (0.01), `1`.
///
/// They combine as described in the [module documentation](self), e.g.
/// `deg/√h`, `deg/h/√Hz`, `m/s^2`, `m/s/h^1.5`, `1/s`.
pub fn parse_unit(s: &str) -> Result<Unit, UnitError> {
    let s = s.trim();
    if s.is_empty() {
        return Err(UnitError::EmptyUnit);
    }
    parse_unit_at(s, 0)
}

/// Parses a unit string like [`parse_unit`] and requires the dimension
/// `expected`, e.g. a report unit `deg/√h` for [`Dimension::ANGLE_RANDOM_WALK`].
pub fn parse_unit_as(s: &str, expected: Dimension) -> Result<Unit, UnitError> {
    let unit = parse_unit(s)?;
    if unit.dimension == expected {
        Ok(unit)
    } else {
        Err(UnitError::WrongDimension {
            input: s.trim().to_owned(),
            found: unit.dimension,
            expected,
        })
    }
}

/// Parses a quantity `"<number> <unit>"` such as `"0.5 deg/√h"`, `"3 mg"` or
/// `"-1.2e-3 rad/s"` into its SI value (rad, m, s) and dimension.
///
/// The space between number and unit is optional (`"200Hz"`). A bare number
/// is [`Dimension::DIMENSIONLESS`].
pub fn parse_quantity(s: &str) -> Result<(f64, Dimension), UnitError> {
    let input = s.trim();
    if input.is_empty() {
        return Err(UnitError::EmptyQuantity);
    }
    let malformed = |detail| UnitError::MalformedNumber {
        input: input.to_owned(),
        detail,
    };
    let split = number_prefix_len(input);
    if split == 0 {
        return Err(malformed(
            "it must start with a number, as in `0.5 deg/√h` or `3 mg`",
        ));
    }
    let value: f64 = input[..split]
        .replace('−', "-")
        .parse()
        .map_err(|_| malformed("its number cannot be read"))?;
    if !value.is_finite() {
        return Err(malformed("its number is too large to represent"));
    }
    let rest = input[split..].trim_start();
    if rest.is_empty() {
        return Ok((value, Dimension::DIMENSIONLESS));
    }
    let unit = parse_unit_at(input, input.len() - rest.len())?;
    let si = unit.to_si(value);
    if !si.is_finite() {
        return Err(malformed("its value in SI units is too large to represent"));
    }
    Ok((si, unit.dimension))
}

/// Parses a quantity like [`parse_quantity`] and requires the dimension
/// `expected`; returns the SI value (rad, m, s).
///
/// For example `parse_quantity_as("0.5 deg/√h", Dimension::ANGLE_RANDOM_WALK)`
/// gives 1.454e-4 rad/√s, while `"0.5 deg/s"` fails with a message naming both
/// dimensions and suggesting units.
pub fn parse_quantity_as(s: &str, expected: Dimension) -> Result<f64, UnitError> {
    let (value, found) = parse_quantity(s)?;
    if found == expected {
        Ok(value)
    } else {
        Err(UnitError::WrongDimension {
            input: s.trim().to_owned(),
            found,
            expected,
        })
    }
}

/// Length in bytes of the leading decimal number of `s` (sign, digits,
/// fraction, exponent), or 0 if `s` does not start with one.
fn number_prefix_len(s: &str) -> usize {
    let bytes = s.as_bytes();
    let digits = |i: &mut usize| {
        let start = *i;
        while bytes.get(*i).is_some_and(u8::is_ascii_digit) {
            *i += 1;
        }
        *i - start
    };
    let mut i = if s.starts_with('−') {
        '−'.len_utf8()
    } else {
        usize::from(matches!(bytes.first(), Some(b'+' | b'-')))
    };
    let mut mantissa = digits(&mut i);
    if bytes.get(i) == Some(&b'.') {
        i += 1;
        mantissa += digits(&mut i);
    }
    if mantissa == 0 {
        return 0;
    }
    if matches!(bytes.get(i), Some(b'e' | b'E')) {
        let mut j = i + 1;
        if matches!(bytes.get(j), Some(b'+' | b'-')) {
            j += 1;
        }
        if digits(&mut j) > 0 {
            i = j;
        }
    }
    i
}

/// Parses the unit in `input[offset..]`; errors quote all of `input`.
fn parse_unit_at(input: &str, offset: usize) -> Result<Unit, UnitError> {
    let tokens = tokenize(input, offset)?;
    let unit = Parser {
        input,
        tokens,
        pos: 0,
    }
    .parse_all()?;
    if unit.factor.is_normal() {
        Ok(unit)
    } else {
        Err(UnitError::ExponentOverflow {
            input: input.to_owned(),
        })
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Tok<'a> {
    /// A unit name or `sqrt`.
    Ident(&'a str),
    /// Digits with optional `.`: `1` or an exponent.
    Number(&'a str),
    /// A run of superscript digits and signs, e.g. `⁻¹`.
    Super(&'a str),
    Mul,
    Div,
    Pow,
    Minus,
    Plus,
    Open,
    Close,
    Root,
}

#[derive(Debug, Clone, Copy)]
struct Token<'a> {
    tok: Tok<'a>,
    /// Byte range in the whole input.
    start: usize,
    end: usize,
}

fn superscript_value(c: char) -> Option<u32> {
    match c {
        '⁰' => Some(0),
        '¹' => Some(1),
        '²' => Some(2),
        '³' => Some(3),
        '⁴'..='⁹' => Some(c as u32 - '⁴' as u32 + 4),
        _ => None,
    }
}

fn is_superscript(c: char) -> bool {
    superscript_value(c).is_some() || matches!(c, '⁻' | '⁺')
}

fn column(input: &str, byte: usize) -> usize {
    input[..byte].chars().count() + 1
}

fn tokenize(input: &str, offset: usize) -> Result<Vec<Token<'_>>, UnitError> {
    fn eat_while(
        chars: &mut Peekable<impl Iterator<Item = (usize, char)>>,
        pred: impl Fn(char) -> bool,
    ) {
        while chars.next_if(|&(_, c)| pred(c)).is_some() {}
    }
    /// Byte index of the next character, or `len` at the end.
    fn next_index(chars: &mut Peekable<impl Iterator<Item = (usize, char)>>, len: usize) -> usize {
        chars.peek().map_or(len, |&(i, _)| i)
    }
    let mut tokens = Vec::new();
    let mut chars = input[offset..]
        .char_indices()
        .map(|(i, c)| (i + offset, c))
        .peekable();
    while let Some((start, c)) = chars.next() {
        let tok = match c {
            c if c.is_whitespace() => continue,
            '*' | '·' | '⋅' | '×' => Tok::Mul,
            '/' => Tok::Div,
            '^' => Tok::Pow,
            '-' | '−' => Tok::Minus,
            '+' => Tok::Plus,
            '(' => Tok::Open,
            ')' => Tok::Close,
            '√' => Tok::Root,
            '%' | '°' => Tok::Ident(&input[start..start + c.len_utf8()]),
            c if is_superscript(c) => {
                eat_while(&mut chars, is_superscript);
                Tok::Super(&input[start..next_index(&mut chars, input.len())])
            }
            c if c.is_ascii_digit() || c == '.' => {
                eat_while(&mut chars, |c| c.is_ascii_digit() || c == '.');
                Tok::Number(&input[start..next_index(&mut chars, input.len())])
            }
            c if c.is_alphabetic() => {
                eat_while(&mut chars, char::is_alphabetic);
                Tok::Ident(&input[start..next_index(&mut chars, input.len())])
            }
            other => {
                return Err(UnitError::Syntax {
                    input: input.to_owned(),
                    detail: format!(
                        "unexpected character `{other}` at character {}",
                        column(input, start)
                    ),
                });
            }
        };
        let end = next_index(&mut chars, input.len());
        tokens.push(Token { tok, start, end });
    }
    Ok(tokens)
}

/// Reason an exponent's text is unusable.
enum ExponentProblem {
    Unsupported,
    TooLarge,
}

/// Twice the value of a decimal exponent such as `1.5`, if it is a multiple of
/// 0.5.
fn twice_decimal(digits: &str, negative: bool) -> Result<i32, ExponentProblem> {
    let (whole, fraction) = digits.split_once('.').unwrap_or((digits, ""));
    let half = match fraction.trim_end_matches('0') {
        "" => 0,
        "5" => 1,
        _ => return Err(ExponentProblem::Unsupported),
    };
    if whole.is_empty() && fraction.is_empty() {
        return Err(ExponentProblem::Unsupported);
    }
    let whole: i32 = if whole.is_empty() {
        0
    } else {
        whole.parse().map_err(|_| ExponentProblem::TooLarge)?
    };
    let twice = whole
        .checked_mul(2)
        .and_then(|w| w.checked_add(half))
        .ok_or(ExponentProblem::TooLarge)?;
    Ok(if negative { -twice } else { twice })
}

/// Twice the value of a superscript exponent such as `⁻¹`.
fn twice_superscript(text: &str) -> Result<i32, ExponentProblem> {
    let (negative, digits) = match text.chars().next() {
        Some('⁻') => (true, &text['⁻'.len_utf8()..]),
        Some('⁺') => (false, &text['⁺'.len_utf8()..]),
        _ => (false, text),
    };
    if digits.is_empty() {
        return Err(ExponentProblem::Unsupported);
    }
    let mut value: i32 = 0;
    for c in digits.chars() {
        let digit = superscript_value(c).ok_or(ExponentProblem::Unsupported)?;
        value = value
            .checked_mul(10)
            .and_then(|v| v.checked_add_unsigned(digit))
            .ok_or(ExponentProblem::TooLarge)?;
    }
    let twice = value.checked_mul(2).ok_or(ExponentProblem::TooLarge)?;
    Ok(if negative { -twice } else { twice })
}

/// SI value of `base` raised to `twice / 2`.
fn factor_pow(base: f64, twice: i32) -> f64 {
    let whole = base.powi((twice / 2).abs());
    let magnitude = if twice % 2 == 0 {
        whole
    } else {
        whole * base.sqrt()
    };
    if twice < 0 {
        1.0 / magnitude
    } else {
        magnitude
    }
}

/// Recursive-descent parser over the tokens of one unit.
///
/// ```text
/// term    := factor (('*' | implicit) factor | '/' factor)*
/// factor  := '√' factor | primary exponent?
/// exponent:= '^' ['('] ['-' | '+'] number [')'] | superscript
/// primary := name | '1' | '(' term ')' | 'sqrt' '(' term ')'
/// ```
struct Parser<'a> {
    input: &'a str,
    tokens: Vec<Token<'a>>,
    pos: usize,
}

impl<'a> Parser<'a> {
    fn peek(&self) -> Option<Token<'a>> {
        self.tokens.get(self.pos).copied()
    }

    fn bump(&mut self) -> Option<Token<'a>> {
        let token = self.peek();
        if token.is_some() {
            self.pos += 1;
        }
        token
    }

    fn text(&self, token: Token<'a>) -> &'a str {
        &self.input[token.start..token.end]
    }

    fn column(&self, token: Token<'a>) -> usize {
        column(self.input, token.start)
    }

    fn syntax(&self, detail: String) -> UnitError {
        UnitError::Syntax {
            input: self.input.to_owned(),
            detail,
        }
    }

    fn overflow(&self) -> UnitError {
        UnitError::ExponentOverflow {
            input: self.input.to_owned(),
        }
    }

    /// "but found `x` at character n" or "but the text ended".
    fn found(&self, token: Option<Token<'a>>) -> String {
        match token {
            Some(t) => format!(
                "but found `{}` at character {}",
                self.text(t),
                self.column(t)
            ),
            None => "but the text ended".to_owned(),
        }
    }

    fn parse_all(mut self) -> Result<Unit, UnitError> {
        let unit = self.parse_term()?;
        match self.peek() {
            None => Ok(unit),
            Some(t) if t.tok == Tok::Close => Err(self.syntax(format!(
                "the `)` at character {} has no matching `(`",
                self.column(t)
            ))),
            Some(t) => Err(self.syntax(format!(
                "unexpected `{}` at character {}",
                self.text(t),
                self.column(t)
            ))),
        }
    }

    fn parse_term(&mut self) -> Result<Unit, UnitError> {
        let mut acc = self.parse_factor()?;
        let mut divided = false;
        while let Some(token) = self.peek() {
            match token.tok {
                Tok::Div => {
                    self.pos += 1;
                    let rhs = self.parse_factor()?;
                    acc = acc.checked_div(rhs).ok_or_else(|| self.overflow())?;
                    divided = true;
                }
                Tok::Mul | Tok::Ident(_) | Tok::Open | Tok::Root => {
                    if divided {
                        return Err(self.syntax(format!(
                            "the multiplication at character {} follows a `/` and is ambiguous; \
                             divide by each factor with its own `/` (as in `deg/s/h`), \
                             group the denominator in parentheses (as in `deg/(s h)`) \
                             or move the factor before the `/`",
                            self.column(token)
                        )));
                    }
                    if token.tok == Tok::Mul {
                        self.pos += 1;
                    }
                    let rhs = self.parse_factor()?;
                    acc = acc.checked_mul(rhs).ok_or_else(|| self.overflow())?;
                }
                Tok::Number(text) => {
                    return Err(self.syntax(format!(
                        "unexpected number `{text}` at character {}; write powers with `^` \
                         (as in `s^2`) and put the value before the unit",
                        self.column(token)
                    )));
                }
                _ => break,
            }
        }
        Ok(acc)
    }

    fn parse_factor(&mut self) -> Result<Unit, UnitError> {
        let first = self.peek();
        if let Some(root) = first.filter(|t| t.tok == Tok::Root) {
            self.pos += 1;
            let inner = self.parse_factor()?;
            return self.power(inner, 1, root);
        }
        let base = self.parse_primary()?;
        match self.peek() {
            Some(t) if t.tok == Tok::Pow => {
                self.pos += 1;
                let twice = self.parse_exponent(t)?;
                self.power(base, twice, t)
            }
            Some(
                t @ Token {
                    tok: Tok::Super(text),
                    ..
                },
            ) => {
                self.pos += 1;
                let twice = twice_superscript(text).map_err(|p| self.exponent_error(p, text))?;
                self.power(base, twice, t)
            }
            _ => Ok(base),
        }
    }

    /// Parses the exponent after the `^` token `caret`, returning twice its
    /// value.
    fn parse_exponent(&mut self, caret: Token<'a>) -> Result<i32, UnitError> {
        let first = self.peek();
        let open = first.filter(|t| t.tok == Tok::Open);
        if open.is_some() {
            self.pos += 1;
        }
        let sign = self
            .peek()
            .filter(|t| matches!(t.tok, Tok::Minus | Tok::Plus));
        if sign.is_some() {
            self.pos += 1;
        }
        let number = self.bump();
        let Some(Token {
            tok: Tok::Number(digits),
            end: mut last_end,
            ..
        }) = number
        else {
            return Err(self.syntax(format!(
                "expected a number after the `^` at character {}, {}",
                self.column(caret),
                self.found(number)
            )));
        };
        if let Some(open) = open {
            match self.bump() {
                Some(close) if close.tok == Tok::Close => last_end = close.end,
                other => {
                    return Err(self.syntax(format!(
                        "expected `)` to close the `(` at character {}, {}",
                        self.column(open),
                        self.found(other)
                    )));
                }
            }
        }
        let negative = sign.is_some_and(|t| t.tok == Tok::Minus);
        let text = first.map_or("", |t| &self.input[t.start..last_end]);
        twice_decimal(digits, negative).map_err(|p| self.exponent_error(p, text))
    }

    fn exponent_error(&self, problem: ExponentProblem, text: &str) -> UnitError {
        match problem {
            ExponentProblem::Unsupported => UnitError::BadExponent {
                input: self.input.to_owned(),
                exponent: text.to_owned(),
            },
            ExponentProblem::TooLarge => self.overflow(),
        }
    }

    /// Raises `base` to `twice / 2`; `at` is the `^`, superscript or `√` token.
    fn power(&self, base: Unit, twice: i32, at: Token<'a>) -> Result<Unit, UnitError> {
        match base.dimension.pow_twice(twice) {
            Ok(dimension) => Ok(Unit {
                factor: factor_pow(base.factor, twice),
                dimension,
            }),
            Err(PowError::Overflow) => Err(self.overflow()),
            Err(PowError::Fraction) => Err(self.syntax(format!(
                "the power at character {} gives an exponent that is not a multiple of 0.5; \
                 only whole and half powers are supported",
                self.column(at)
            ))),
        }
    }

    fn parse_primary(&mut self) -> Result<Unit, UnitError> {
        let token = self.bump();
        let Some(token) = token else {
            return Err(self.syntax(format!(
                "expected a unit such as `s` or `deg`, {}",
                self.found(None)
            )));
        };
        match token.tok {
            Tok::Ident("sqrt") => {
                let open = self.bump();
                if open.is_none_or(|t| t.tok != Tok::Open) {
                    return Err(self.syntax(format!(
                        "expected `(` after the `sqrt` at character {}, {}",
                        self.column(token),
                        self.found(open)
                    )));
                }
                let inner = self.parse_group(token)?;
                self.power(inner, 1, token)
            }
            Tok::Ident(name) => match ATOMS.iter().find(|a| a.names.contains(&name)) {
                Some(atom) => Ok(Unit {
                    factor: atom.factor,
                    dimension: atom.dimension,
                }),
                None => Err(self.unknown(token, name)),
            },
            Tok::Number("1") => Ok(Unit::ONE),
            Tok::Number(text) => Err(self.syntax(format!(
                "unexpected number `{text}` at character {}; the only number allowed in a unit is `1` \
                 (as in `1/s`), so put the value before the unit",
                self.column(token)
            ))),
            Tok::Open => self.parse_group(token),
            _ => Err(self.syntax(format!(
                "expected a unit such as `s` or `deg`, {}",
                self.found(Some(token))
            ))),
        }
    }

    /// Parses `term ')'` after the opening token `open` (`(` or `sqrt`).
    fn parse_group(&mut self, open: Token<'a>) -> Result<Unit, UnitError> {
        let inner = self.parse_term()?;
        match self.bump() {
            Some(t) if t.tok == Tok::Close => Ok(inner),
            other => Err(self.syntax(format!(
                "expected `)` to close the `{}` at character {}, {}",
                self.text(open),
                self.column(open),
                self.found(other)
            ))),
        }
    }

    fn unknown(&self, token: Token<'a>, name: &str) -> UnitError {
        let candidates: Vec<&str> = ATOMS
            .iter()
            .flat_map(|a| a.names.iter().copied())
            .chain(["sqrt"])
            .collect();
        let suggestion = suggest(name, &candidates).map(|s| {
            format!(
                "{}{s}{}",
                &self.input[..token.start],
                &self.input[token.end..]
            )
        });
        UnitError::UnknownUnit {
            input: self.input.to_owned(),
            atom: name.to_owned(),
            suggestion,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Asserts `actual` equals `expected` to a relative 1e-12.
    #[track_caller]
    fn assert_close(actual: f64, expected: f64) {
        let scale = expected.abs().max(f64::MIN_POSITIVE);
        assert!(
            ((actual - expected) / scale).abs() < 1e-12,
            "{actual:e} != {expected:e}"
        );
    }

    #[track_caller]
    fn check(unit: &str, factor: f64, dimension: Dimension) {
        let parsed = parse_unit(unit).unwrap_or_else(|e| panic!("{unit}: {e}"));
        assert_eq!(parsed.dimension, dimension, "{unit}");
        assert_close(parsed.factor, factor);
    }

    #[track_caller]
    fn error(unit: &str) -> UnitError {
        parse_unit(unit).expect_err(unit)
    }

    #[test]
    fn angle_random_walk_units() {
        // 1 deg/√h = (π/180) rad / √(3600 s) = 0.017453292519943295/60
        //          = 2.908882086657216e-4 rad/√s
        for u in ["deg/√h", "deg/sqrt(h)", "deg/√(h)", "°/√h", "deg h^-0.5"] {
            check(u, 2.908_882_086_657_216e-4, Dimension::ANGLE_RANDOM_WALK);
        }
        // 1 deg/h/√Hz = (π/180)/3600 rad/s · √s = 4.84813681109536e-6 rad/√s,
        // i.e. 1 deg/√h = 60 deg/h/√Hz.
        check(
            "deg/h/√Hz",
            4.848_136_811_095_36e-6,
            Dimension::ANGLE_RANDOM_WALK,
        );
        // 1 deg/s/√Hz = π/180 rad/√s.
        check("deg/s/√Hz", DEG, Dimension::ANGLE_RANDOM_WALK);
        let ratio = parse_unit("deg/√h").unwrap().factor / parse_unit("deg/h/√Hz").unwrap().factor;
        assert_close(ratio, 60.0);
    }

    #[test]
    fn rate_units() {
        // 1 deg/h = (π/180)/3600 rad/s = 4.84813681109536e-6 rad/s.
        check("deg/h", 4.848_136_811_095_36e-6, Dimension::ANGULAR_RATE);
        check("°/hr", 4.848_136_811_095_36e-6, Dimension::ANGULAR_RATE);
        check("deg/s", DEG, Dimension::ANGULAR_RATE);
        check("rad/s", 1.0, Dimension::ANGULAR_RATE);
        // 1 rev/min = 2π/60 rad/s.
        check("rev/min", 2.0 * PI / 60.0, Dimension::ANGULAR_RATE);
    }

    #[test]
    fn acceleration_units() {
        // 1 mg = 1e-3 · 9.80665 m/s² = 9.80665e-3 m/s².
        check("mg", 9.806_65e-3, Dimension::ACCELERATION);
        check("g", 9.806_65, Dimension::ACCELERATION);
        for u in ["ug", "µg", "μg"] {
            check(u, 9.806_65e-6, Dimension::ACCELERATION);
        }
        for u in [
            "m/s^2",
            "m/s²",
            "m s^-2",
            "m·s⁻²",
            "m*s^(-2)",
            "m/(s s)",
            "m/s/s",
        ] {
            check(u, 1.0, Dimension::ACCELERATION);
        }
    }

    #[test]
    fn random_walk_units() {
        // 1 m/s/√h = 1 m/s / 60 √s = 1/60 m/s^1.5 = 0.016666666666666666.
        check(
            "m/s/√h",
            0.016_666_666_666_666_666,
            Dimension::VELOCITY_RANDOM_WALK,
        );
        check("m/s/sqrt(h)", 1.0 / 60.0, Dimension::VELOCITY_RANDOM_WALK);
        // 1 mg/√Hz = 9.80665e-3 m/s² · √s.
        check("mg/√Hz", 9.806_65e-3, Dimension::VELOCITY_RANDOM_WALK);
        // 1 deg/h^1.5 = (π/180) / 3600^1.5 = 0.017453292519943295/216000
        //             = 8.080228018492267e-8 rad/s^1.5.
        for u in ["deg/h^1.5", "deg/h/√h", "deg/h/sqrt(h)", "deg/(h √h)"] {
            check(u, 8.080_228_018_492_267e-8, Dimension::RATE_RANDOM_WALK);
        }
        // 1 m/s/h^1.5 = 1/216000 m/s^2.5 = 4.6296296296296296e-6.
        check(
            "m/s/h^1.5",
            4.629_629_629_629_63e-6,
            Dimension::ACCEL_RANDOM_WALK,
        );
    }

    #[test]
    fn ramp_units() {
        // deg/s² = π/180 rad/s²; deg/s/h = (π/180)/3600 rad/s²;
        // deg/h² = (π/180)/3600² = 1.346704669748711e-9 rad/s².
        check("deg/s^2", DEG, Dimension::RATE_RAMP);
        check("deg/s/h", 4.848_136_811_095_36e-6, Dimension::RATE_RAMP);
        check("deg/h^2", 1.346_704_669_748_711e-9, Dimension::RATE_RAMP);
        // m/s²/h = 1/3600 m/s³; mg/h = 9.80665e-3/3600 = 2.7240694444444445e-6 m/s³.
        check("m/s^2/h", 1.0 / 3600.0, Dimension::ACCEL_RAMP);
        check("mg/h", 2.724_069_444_444_444_5e-6, Dimension::ACCEL_RAMP);
    }

    #[test]
    fn simple_units() {
        for u in ["1/s", "s^-1", "s⁻¹", "Hz"] {
            check(u, 1.0, Dimension::FREQUENCY);
        }
        check("kHz", 1e3, Dimension::FREQUENCY);
        check("s", 1.0, Dimension::TIME);
        check("ms", 1e-3, Dimension::TIME);
        check("min", 60.0, Dimension::TIME);
        check("h", 3600.0, Dimension::TIME);
        check("mrad", 1e-3, Dimension::ANGLE);
        check("urad", 1e-6, Dimension::ANGLE);
        // 1 arcsec = (π/180)/3600 rad; 1 arcmin = (π/180)/60 rad.
        check("arcsec", 4.848_136_811_095_36e-6, Dimension::ANGLE);
        check("arcmin", 2.908_882_086_657_216e-4, Dimension::ANGLE);
        check("rev", 2.0 * PI, Dimension::ANGLE);
        check("mm", 1e-3, Dimension::LENGTH);
        check("cm", 1e-2, Dimension::LENGTH);
        check("km", 1e3, Dimension::LENGTH);
        // 1 km/h = 1000/3600 m/s.
        check("km/h", 1.0 / 3.6, Dimension::VELOCITY);
        check("(m/s)^2", 1.0, Dimension::from_twice_exponents(0, 4, -4));
        check("ppm", 1e-6, Dimension::DIMENSIONLESS);
        check("ppb", 1e-9, Dimension::DIMENSIONLESS);
        check("%", 1e-2, Dimension::DIMENSIONLESS);
        check("1", 1.0, Dimension::DIMENSIONLESS);
        check(" s^0 ", 1.0, Dimension::DIMENSIONLESS);
        check(
            "h^1.50",
            3600f64.powf(1.5),
            Dimension::from_twice_exponents(0, 0, 3),
        );
    }

    #[test]
    fn quantities() {
        // 0.5 deg/√h = 0.5 · 2.908882086657216e-4 = 1.454441043328608e-4 rad/√s.
        let (v, d) = parse_quantity("0.5 deg/√h").unwrap();
        assert_close(v, 1.454_441_043_328_608e-4);
        assert_eq!(d, Dimension::ANGLE_RANDOM_WALK);
        // 3 mg = 3 · 9.80665e-3 = 0.02941995 m/s².
        let (v, d) = parse_quantity("3 mg").unwrap();
        assert_close(v, 0.029_419_95);
        assert_eq!(d, Dimension::ACCELERATION);
        assert_eq!(
            parse_quantity("-1.2e-3 rad/s").unwrap(),
            (-1.2e-3, Dimension::ANGULAR_RATE)
        );
        assert_eq!(parse_quantity("100 s").unwrap(), (100.0, Dimension::TIME));
        assert_eq!(
            parse_quantity("200Hz").unwrap(),
            (200.0, Dimension::FREQUENCY)
        );
        assert_eq!(
            parse_quantity(" 42 ").unwrap(),
            (42.0, Dimension::DIMENSIONLESS)
        );
        assert_eq!(
            parse_quantity("+.5").unwrap(),
            (0.5, Dimension::DIMENSIONLESS)
        );
        assert_eq!(parse_quantity("−2 m").unwrap(), (-2.0, Dimension::LENGTH));
        assert_eq!(parse_quantity("1e3m").unwrap(), (1e3, Dimension::LENGTH));
        let (v, _) = parse_quantity("5 %").unwrap();
        assert_close(v, 0.05);
        assert_close(
            parse_quantity_as("0.5 deg/√h", Dimension::ANGLE_RANDOM_WALK).unwrap(),
            1.454_441_043_328_608e-4,
        );
    }

    #[test]
    fn malformed_quantities() {
        assert_eq!(parse_quantity("  "), Err(UnitError::EmptyQuantity));
        for q in ["abc", "deg/h", "-", ".", "e5 m", "1e999", "1e300 km^3"] {
            let e = parse_quantity(q).expect_err(q);
            assert!(matches!(e, UnitError::MalformedNumber { .. }), "{q}: {e}");
            assert!(e.to_string().contains(&format!("`{q}`")), "{e}");
        }
    }

    #[test]
    fn dimension_mismatch() {
        let e = parse_quantity_as("0.1 deg/s", Dimension::ANGLE_RANDOM_WALK).unwrap_err();
        assert_eq!(
            e,
            UnitError::WrongDimension {
                input: "0.1 deg/s".into(),
                found: Dimension::ANGULAR_RATE,
                expected: Dimension::ANGLE_RANDOM_WALK,
            }
        );
        assert_eq!(
            e.to_string(),
            "`0.1 deg/s` is an angular rate (rad/s), but an angle random walk (rad/s^0.5) \
             was expected; use a unit such as `deg/√h` or `deg/s/√Hz`."
        );
        let e = parse_quantity_as("0.5", Dimension::TIME).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("`0.5` is a dimensionless number, but a time (s)"),
            "{e}"
        );
        let e = parse_quantity_as("2 deg", Dimension::DIMENSIONLESS).unwrap_err();
        assert!(
            e.to_string()
                .ends_with("use a bare number or a unit such as `ppm` or `%`."),
            "{e}"
        );
        let e = parse_unit_as("m^3", Dimension::from_twice_exponents(2, 2, 0)).unwrap_err();
        assert_eq!(
            e.to_string(),
            "`m^3` is a quantity in m^3, but a quantity in rad·m was expected."
        );
        assert_close(
            parse_unit_as("deg/√h", Dimension::ANGLE_RANDOM_WALK)
                .unwrap()
                .factor,
            DEG / 60.0,
        );
    }

    #[test]
    fn unknown_atom_suggestions() {
        let e = error("dg/s");
        assert_eq!(
            e,
            UnitError::UnknownUnit {
                input: "dg/s".into(),
                atom: "dg".into(),
                suggestion: Some("deg/s".into()),
            }
        );
        assert_eq!(
            e.to_string(),
            "Unknown unit `dg` in `dg/s`; did you mean `deg/s`?"
        );
        let e = parse_quantity("0.5 Deg/√h").unwrap_err();
        assert!(e.to_string().contains("did you mean `0.5 deg/√h`?"), "{e}");
        let e = error("deg/hz");
        assert!(e.to_string().contains("did you mean `deg/Hz`?"), "{e}");
        let e = error("m/sqr(h)");
        assert!(e.to_string().contains("did you mean `m/sqrt(h)`?"), "{e}");
        let e = error("foo");
        assert!(matches!(
            e,
            UnitError::UnknownUnit {
                suggestion: None,
                ..
            }
        ));
        assert!(e.to_string().contains("known units are rad, mrad"), "{e}");
    }

    #[test]
    fn exponents() {
        let e = error("h^0.3");
        assert_eq!(
            e,
            UnitError::BadExponent {
                input: "h^0.3".into(),
                exponent: "0.3".into(),
            }
        );
        assert!(e.to_string().contains("`0.3` in `h^0.3`"), "{e}");
        assert!(
            matches!(error("h^(-1.25)"), UnitError::BadExponent { exponent, .. } if exponent == "(-1.25)")
        );
        assert!(matches!(error("s^1.2.3"), UnitError::BadExponent { .. }));
        assert!(matches!(error("s^⁻"), UnitError::Syntax { .. }));
        assert!(matches!(error("s⁻"), UnitError::BadExponent { .. }));
        assert!(matches!(error("s^100"), UnitError::ExponentOverflow { .. }));
        assert!(matches!(
            error("s^60 s^4"),
            UnitError::ExponentOverflow { .. }
        ));
        assert!(matches!(
            error("s^99999999999"),
            UnitError::ExponentOverflow { .. }
        ));
        assert!(matches!(
            error("ppm^-100"),
            UnitError::ExponentOverflow { .. }
        ));
        assert!(matches!(error("√√h"), UnitError::Syntax { .. }));
    }

    #[test]
    fn syntax_errors() {
        assert_eq!(error(" "), UnitError::EmptyUnit);
        for (unit, detail) in [
            ("m//s", "but found `/` at character 3"),
            ("m/", "but the text ended"),
            ("(m/s", "close the `(` at character 1, but the text ended"),
            ("m)", "the `)` at character 2 has no matching `(`"),
            ("s2", "unexpected number `2` at character 2"),
            ("2 s", "the only number allowed in a unit is `1`"),
            ("m/s h", "the multiplication at character 5 follows a `/`"),
            ("m/s*s", "the multiplication at character 4 follows a `/`"),
            ("sqrt h", "expected `(` after the `sqrt` at character 1"),
            ("h^", "expected a number after the `^` at character 2"),
            ("h^(2", "close the `(` at character 3"),
            ("deg_s", "unexpected character `_` at character 4"),
            ("m^2^2", "unexpected `^` at character 4"),
        ] {
            let e = error(unit);
            let text = e.to_string();
            assert!(matches!(e, UnitError::Syntax { .. }), "{unit}: {text}");
            assert!(
                text.starts_with(&format!("Cannot parse the unit in `{unit}`:")),
                "{text}"
            );
            assert!(text.contains(detail), "{unit}: {text}");
        }
    }

    #[test]
    fn from_si_round_trip() {
        let arw = parse_unit("deg/√h").unwrap();
        // 2.908882086657216e-4 rad/√s is 1 deg/√h.
        assert_close(arw.from_si(2.908_882_086_657_216e-4), 1.0);
        for value in [0.15, -3.0, 1e-9] {
            assert_close(arw.from_si(arw.to_si(value)), value);
        }
        let mg: Unit = "mg".parse().unwrap();
        assert_close(mg.from_si(9.806_65), 1000.0);
    }

    #[test]
    fn named_dimensions_display_and_examples() {
        assert_eq!(Dimension::ANGULAR_RATE.to_string(), "rad/s");
        assert_eq!(Dimension::ACCELERATION.to_string(), "m/s^2");
        assert_eq!(Dimension::ANGLE_RANDOM_WALK.to_string(), "rad/s^0.5");
        assert_eq!(Dimension::ACCEL_RANDOM_WALK.to_string(), "m/s^2.5");
        assert_eq!(Dimension::FREQUENCY.to_string(), "1/s");
        assert_eq!(Dimension::DIMENSIONLESS.to_string(), "1");
        assert_eq!(
            Dimension::from_twice_exponents(-1, 3, -128).to_string(),
            "m^1.5/rad^0.5/s^64"
        );
        assert_eq!(format!("{:>6}", Dimension::TIME), "     s");
        for named in NAMED {
            let dim = named.dimension;
            assert_eq!(dim.name(), Some(named.name));
            // The rendering parses back to the same dimension with factor 1.
            check(&dim.to_string(), 1.0, dim);
            assert!(!dim.examples().is_empty());
            for example in dim.examples() {
                assert_eq!(parse_unit(example).unwrap().dimension, dim, "{example}");
            }
        }
        assert_eq!(Dimension::from_twice_exponents(0, 6, 0).name(), None);
        assert!(
            Dimension::from_twice_exponents(0, 6, 0)
                .examples()
                .is_empty()
        );
    }

    #[test]
    fn dimension_arithmetic() {
        let rate = Dimension::ANGULAR_RATE;
        assert_eq!(
            rate.checked_div(Dimension::TIME),
            Some(Dimension::RATE_RAMP)
        );
        assert_eq!(
            Dimension::ANGLE_RANDOM_WALK.checked_pow(4),
            Some(
                Dimension::ANGLE
                    .checked_pow(4)
                    .unwrap()
                    .checked_div(Dimension::TIME)
                    .unwrap()
            )
        );
        assert_eq!(
            Dimension::VELOCITY.checked_mul(Dimension::FREQUENCY),
            Some(Dimension::ACCELERATION)
        );
        assert_eq!(Dimension::ANGLE_RANDOM_WALK.checked_pow(1), None);
        assert_eq!(Dimension::TIME.checked_pow(200), None);
        assert_eq!(rate.twice_exponents(), (2, 0, -2));
        assert!(Dimension::default().is_dimensionless());
    }
}
