//! No non-finite statistic reaches a table: a stage that computes one stops with an analysis
//! error (exit 5) naming the channel, the quantity and the sample most likely responsible.
//! Finite inputs within the plausible ranges checked at ingest (`io::imu`) cannot overflow
//! any sum of squares here (70² · 2⁶⁴ samples is far below f64::MAX); what does is a sample
//! kept by `out_of_range = "flag"`, or an upstream failure.

use crate::imu_log::Sensor;

/// `Err` with the located message when any of `values` (each with the name of the quantity)
/// is NaN or infinite; `x` is the channel's series (SI, in `sensor`'s unit) at interval `dt`
/// [s].
pub(crate) fn check<'a>(
    channel: &str,
    sensor: Sensor,
    x: &[f64],
    dt: f64,
    values: impl IntoIterator<Item = (String, &'a f64)>,
) -> Result<(), String> {
    let Some((quantity, v)) = values.into_iter().find(|(_, v)| !v.is_finite()) else {
        return Ok(());
    };
    Err(format!(
        "{channel}: the {quantity} is not finite ({v}); {}",
        culprit(x, dt, sensor.si_unit())
    ))
}

/// The sample that makes a statistic of `x` non-finite: the first non-finite one, else the
/// largest in magnitude.
fn culprit(x: &[f64], dt: f64, unit: &str) -> String {
    let at = |k: usize| format!("sample {k} (t = {:.3} s)", k as f64 * dt);
    if let Some(k) = x.iter().position(|v| !v.is_finite()) {
        return format!("{} is {}", at(k), x[k]);
    }
    match (0..x.len()).max_by(|&a, &b| x[a].abs().total_cmp(&x[b].abs())) {
        Some(k) => format!(
            "{} holds {:e} {unit}, the largest magnitude in the channel: a corrupted sample \
             (kept by `out_of_range = \"flag\"`?)",
            at(k),
            x[k]
        ),
        None => "the channel is empty".to_owned(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_the_quantity_and_the_largest_sample() {
        let mut x = vec![0.001; 1000];
        x[777] = 1e308;
        let inf = f64::INFINITY;
        let e = check(
            "gyro_y",
            Sensor::Gyro,
            &x,
            0.01,
            [
                ("mean".to_owned(), &0.0),
                ("standard deviation".to_owned(), &inf),
            ],
        )
        .unwrap_err();
        assert_eq!(
            e,
            "gyro_y: the standard deviation is not finite (inf); sample 777 (t = 7.770 s) holds \
             1e308 rad/s, the largest magnitude in the channel: a corrupted sample (kept by \
             `out_of_range = \"flag\"`?)"
        );
        x[3] = f64::NAN;
        let e = check(
            "accel_x",
            Sensor::Accel,
            &x,
            0.5,
            [("Allan variance at τ = 1 s".to_owned(), &f64::NAN)],
        )
        .unwrap_err();
        assert!(e.ends_with("sample 3 (t = 1.500 s) is NaN"), "{e}");
        assert!(
            check(
                "gyro_x",
                Sensor::Gyro,
                &x,
                0.01,
                [("mean".to_owned(), &1.0)]
            )
            .is_ok()
        );
    }
}
