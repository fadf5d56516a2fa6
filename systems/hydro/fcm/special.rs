//! The error function, which the closed-form Gaussian mobilities (`FcmUnbounded`) and
//! the Ewald sums of the validation need and the standard library lacks: a
//! positive-term series below x = 2 and the continued fraction of erfc above, both good
//! to a few units in the last place.

use std::f64::consts::PI;

/// Where the series hands over to the continued fraction.
const SWITCH: f64 = 2.0;

/// erf(x) = (2 / sqrt(pi)) int_0^x exp(-t^2) dt.
pub fn erf(x: f64) -> f64 {
    if x < 0.0 {
        -erf(-x)
    } else if x < SWITCH {
        erf_series(x)
    } else {
        1.0 - erfc_fraction(x)
    }
}

/// erfc(x) = 1 - erf(x), accurate in relative terms for large x.
pub fn erfc(x: f64) -> f64 {
    if x < SWITCH {
        1.0 - erf(x)
    } else {
        erfc_fraction(x)
    }
}

/// erf(x) = (2 / sqrt(pi)) exp(-x^2) sum_n 2^n x^(2n+1) / (2n+1)!!, all terms positive.
fn erf_series(x: f64) -> f64 {
    let x2 = x * x;
    let mut term = x;
    let mut sum = x;
    let mut n = 0.0;
    while term > 1e-17 * sum {
        n += 1.0;
        term *= 2.0 * x2 / (2.0 * n + 1.0);
        sum += term;
    }
    2.0 / PI.sqrt() * (-x2).exp() * sum
}

/// erfc(x) = exp(-x^2) / sqrt(pi) / (x + (1/2) / (x + 1 / (x + (3/2) / (x + ...)))),
/// evaluated backwards from a depth that converges for x >= 2.
fn erfc_fraction(x: f64) -> f64 {
    let mut f = x;
    for n in (1..=60).rev() {
        f = x + 0.5 * n as f64 / f;
    }
    (-x * x).exp() / (PI.sqrt() * f)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_tabulated_values() {
        let table = [
            (0.1, 0.1124629160182849),
            (0.5, 0.5204998778130465),
            (1.0, 0.8427007929497149),
            (1.9, 0.9927904292352575),
            (2.5, 0.999593047982555),
        ];
        for (x, e) in table {
            assert!((erf(x) - e).abs() < 4e-16, "erf({x}) = {} vs {e}", erf(x));
            assert!((erf(-x) + e).abs() < 4e-16);
        }
        let tail = [
            (2.0, 4.677734981047265e-3),
            (3.0, 2.2090496998585438e-5),
            (5.0, 1.5374597944280351e-12),
            (8.0, 1.1224297172982928e-29),
        ];
        for (x, e) in tail {
            assert!(
                ((erfc(x) - e) / e).abs() < 1e-14,
                "erfc({x}) = {} vs {e}",
                erfc(x)
            );
        }
        assert!((erfc(0.5) - (1.0 - 0.5204998778130465)).abs() < 2e-16);
    }
}
