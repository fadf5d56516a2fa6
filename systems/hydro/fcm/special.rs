//! The error function, which the closed-form Gaussian mobilities (`FcmUnbounded`, the
//! fast split's pair corrections) and the Ewald sums of the validation need and the
//! standard library lacks: libm's erf and erfc (the FreeBSD/musl rational
//! approximations, within an ulp or two, and several times cheaper than a series or a
//! continued fraction, which matters where every near pair needs a dozen of them).

pub use libm::{erf, erfc};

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
