//! How numbers are shown: the unit each kind of reported number is shown in, per sensor —
//! the units of the paper's tables (deg/√h, deg/h, deg/h^1.5 for gyros; m/s/√h, m/s/h,
//! m/s/h^1.5 for accelerometers). Used by the stages' CSV/text writers and the report alike.

use serde::Serialize;

use crate::config::units::parse_unit;
use crate::imu_log::Sensor;
use crate::stochastic::allan::NoiseTerm;
use crate::stochastic::process::SiUnit;

/// What a reported number is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Quantity {
    /// A rate: bias, σ of a Gauss–Markov term, Allan deviation.
    Rate,
    /// White-noise density N (ARW / VRW).
    WhiteNoise,
    /// Quantisation coefficient Q.
    Quantisation,
    /// Bias instability B.
    BiasInstability,
    /// Random-walk coefficient K (RRW / AccRW).
    RandomWalk,
    /// Rate-ramp slope R.
    RateRamp,
}

impl Quantity {
    /// The quantity an Allan noise term measures.
    pub fn of_noise_term(term: NoiseTerm) -> Quantity {
        match term {
            NoiseTerm::QN => Quantity::Quantisation,
            NoiseTerm::WN => Quantity::WhiteNoise,
            NoiseTerm::BI => Quantity::BiasInstability,
            NoiseTerm::RW => Quantity::RandomWalk,
            NoiseTerm::DR => Quantity::RateRamp,
        }
    }
}

/// The display unit of `quantity` for `sensor`.
pub fn display_unit(sensor: Sensor, quantity: Quantity) -> &'static str {
    match (sensor, quantity) {
        (Sensor::Gyro, Quantity::Rate) => "deg/h",
        (Sensor::Gyro, Quantity::WhiteNoise) => "deg/√h",
        (Sensor::Gyro, Quantity::Quantisation) => "deg",
        (Sensor::Gyro, Quantity::BiasInstability) => "deg/h",
        (Sensor::Gyro, Quantity::RandomWalk) => "deg/h^1.5",
        (Sensor::Gyro, Quantity::RateRamp) => "deg/h^2",
        (Sensor::Accel, Quantity::Rate) => "m/s^2",
        (Sensor::Accel, Quantity::WhiteNoise) => "m/s/√h",
        (Sensor::Accel, Quantity::Quantisation) => "m/s",
        (Sensor::Accel, Quantity::BiasInstability) => "m/s/h",
        (Sensor::Accel, Quantity::RandomWalk) => "m/s/h^1.5",
        (Sensor::Accel, Quantity::RateRamp) => "m/s^2/h",
    }
}

/// `si` expressed in the display unit of `quantity` for `sensor`, with that unit.
pub fn to_display(sensor: Sensor, quantity: Quantity, si: f64) -> (f64, &'static str) {
    let text = display_unit(sensor, quantity);
    let unit = parse_unit(text).expect("display units parse");
    (unit.from_si(si), text)
}

/// A catalogue parameter (unit relative to the sensor's rate unit u) in its display unit.
pub fn physical_display(sensor: Sensor, unit: SiUnit, si: f64) -> (f64, &'static str) {
    let quantity = match unit {
        SiUnit::U => Quantity::Rate,
        SiUnit::UTimesSqrtS => Quantity::WhiteNoise,
        SiUnit::UPerSqrtS => Quantity::RandomWalk,
        SiUnit::UPerS => Quantity::RateRamp,
        SiUnit::UTimesS => Quantity::Quantisation,
        SiUnit::PerS => return (si, "1/s"),
        SiUnit::S => return (si, "s"),
    };
    to_display(sensor, quantity, si)
}

/// The SI text of a catalogue unit for `sensor` (u = rad/s or m/s²).
pub fn si_text(sensor: Sensor, unit: SiUnit) -> &'static str {
    match (sensor, unit) {
        (_, SiUnit::PerS) => "1/s",
        (_, SiUnit::S) => "s",
        (Sensor::Gyro, SiUnit::U) => "rad/s",
        (Sensor::Gyro, SiUnit::UTimesSqrtS) => "rad/s^0.5",
        (Sensor::Gyro, SiUnit::UPerSqrtS) => "rad/s^1.5",
        (Sensor::Gyro, SiUnit::UPerS) => "rad/s^2",
        (Sensor::Gyro, SiUnit::UTimesS) => "rad",
        (Sensor::Accel, SiUnit::U) => "m/s^2",
        (Sensor::Accel, SiUnit::UTimesSqrtS) => "m/s^1.5",
        (Sensor::Accel, SiUnit::UPerSqrtS) => "m/s^2.5",
        (Sensor::Accel, SiUnit::UPerS) => "m/s^3",
        (Sensor::Accel, SiUnit::UTimesS) => "m/s",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_units_by_hand() {
        // 1 deg/√h = (π/180)/60 rad/√s; 1 m/s/h = 1/3600 m/s².
        let (v, u) = to_display(Sensor::Gyro, Quantity::WhiteNoise, 1f64.to_radians() / 60.0);
        assert!((v - 1.0).abs() < 1e-12 && u == "deg/√h");
        let (v, _) = to_display(Sensor::Accel, Quantity::BiasInstability, 1.0 / 3600.0);
        assert!((v - 1.0).abs() < 1e-12);
        // 1 deg/h^1.5 = (π/180)/3600^1.5 rad/s^1.5.
        let (v, _) = to_display(
            Sensor::Gyro,
            Quantity::RandomWalk,
            1f64.to_radians() / 3600f64.powf(1.5),
        );
        assert!((v - 1.0).abs() < 1e-12);
    }

    #[test]
    fn si_texts_parse_to_the_catalogue_exponents() {
        use crate::config::units::Dimension;
        // u^a · s^b with u = rad/s: angle exponent a, time exponent b − a.
        for unit in [
            SiUnit::U,
            SiUnit::UTimesSqrtS,
            SiUnit::UPerSqrtS,
            SiUnit::UPerS,
            SiUnit::UTimesS,
        ] {
            let (a, b) = unit.exponents();
            let parsed = parse_unit(si_text(Sensor::Gyro, unit)).unwrap();
            let want =
                Dimension::from_twice_exponents(2 * a as i8, 0, (2.0 * (b - f64::from(a))) as i8);
            assert_eq!(parsed.dimension, want, "{unit:?}");
            assert_eq!(parsed.factor, 1.0);
        }
    }
}
