//! The significance test the thesis reports (one-sided Wilcoxon rank-sum, as
//! `scipy.stats.ranksums`), and the normal tail it needs.

use serde::{Deserialize, Serialize};

/// A rank-sum test result: the normal-approximation statistic and its one-sided p-value.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RankSum {
    /// `z = (R_x − n_x(n_x + n_y + 1)/2) / √(n_x n_y (n_x + n_y + 1)/12)`.
    pub statistic: f64,
    pub p: f64,
}

/// One-sided Wilcoxon rank-sum test that `x` tends to be greater than `y`, exactly as
/// `scipy.stats.ranksums(x, y, alternative="greater")`: average ranks for ties, the normal
/// approximation without tie or continuity correction, `p = 1 − Φ(z)`.
///
/// `None` when either sample is empty or holds a NaN (scipy returns NaN there).
pub fn rank_sum_greater(x: &[f64], y: &[f64]) -> Option<RankSum> {
    let statistic = rank_sum_z(x, y)?;
    Some(RankSum { statistic, p: normal_sf(statistic) })
}

/// As [`rank_sum_greater`], for the alternative that `x` tends to be less than `y`
/// (`alternative="less"`, `p = Φ(z)`).
pub fn rank_sum_less(x: &[f64], y: &[f64]) -> Option<RankSum> {
    let statistic = rank_sum_z(x, y)?;
    Some(RankSum { statistic, p: normal_cdf(statistic) })
}

fn rank_sum_z(x: &[f64], y: &[f64]) -> Option<f64> {
    if x.is_empty() || y.is_empty() || x.iter().chain(y).any(|v| v.is_nan()) {
        return None;
    }
    let all: Vec<f64> = x.iter().chain(y).copied().collect();
    let ranks = average_ranks(&all);
    let (nx, ny) = (x.len() as f64, y.len() as f64);
    let rank_sum: f64 = ranks[..x.len()].iter().sum();
    let expected = nx * (nx + ny + 1.0) / 2.0;
    Some((rank_sum - expected) / (nx * ny * (nx + ny + 1.0) / 12.0).sqrt())
}

/// 1-based ranks, tied values sharing the mean of their ranks (`scipy.stats.rankdata`'s
/// "average").
fn average_ranks(values: &[f64]) -> Vec<f64> {
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&a, &b| values[a].total_cmp(&values[b]));
    let mut ranks = vec![0.0; values.len()];
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && values[order[end]] == values[order[start]] {
            end += 1;
        }
        // Positions start..end hold ranks start+1 ..= end.
        let rank = (start + 1 + end) as f64 / 2.0;
        order[start..end].iter().for_each(|&i| ranks[i] = rank);
        start = end;
    }
    ranks
}

/// The standard normal distribution function Φ.
pub fn normal_cdf(z: f64) -> f64 {
    0.5 * erfc(-z / std::f64::consts::SQRT_2)
}

/// The standard normal upper tail `1 − Φ(z)`, computed without cancellation for large `z`.
pub fn normal_sf(z: f64) -> f64 {
    0.5 * erfc(z / std::f64::consts::SQRT_2)
}

/// The complementary error function, by W. J. Cody's rational Chebyshev approximations (SPECFUN
/// `CALERF`, 1969/1985): relative error below about 1e-15 over the whole real line.
// Cody's coefficients as published, digits beyond f64 included.
#[allow(clippy::excessive_precision)]
pub fn erfc(x: f64) -> f64 {
    const A: [f64; 5] = [
        3.16112374387056560e00,
        1.13864154151050156e02,
        3.77485237685302021e02,
        3.20937758913846947e03,
        1.85777706184603153e-1,
    ];
    const B: [f64; 4] =
        [2.36012909523441209e01, 2.44024637934444173e02, 1.28261652607737228e03, 2.84423683343917062e03];
    const C: [f64; 9] = [
        5.64188496988670089e-1,
        8.88314979438837594e00,
        6.61191906371416295e01,
        2.98635138197400131e02,
        8.81952221241769090e02,
        1.71204761263407058e03,
        2.05107837782607147e03,
        1.23033935479799725e03,
        2.15311535474403846e-8,
    ];
    const D: [f64; 8] = [
        1.57449261107098347e01,
        1.17693950891312499e02,
        5.37181101862009858e02,
        1.62138957456669019e03,
        3.29079923573345963e03,
        4.36261909014324716e03,
        3.43936767414372164e03,
        1.23033935480374942e03,
    ];
    const P: [f64; 6] = [
        3.05326634961232344e-1,
        3.60344899949804439e-1,
        1.25781726111229246e-1,
        1.60837851487422766e-2,
        6.58749161529837803e-4,
        1.63153871373020978e-2,
    ];
    const Q: [f64; 5] = [
        2.56852019228982242e00,
        1.87295284992346047e00,
        5.27905102951428412e-1,
        6.05183413124413191e-2,
        2.33520497626869185e-3,
    ];
    /// 1/√π.
    const FRAC_1_SQRT_PI: f64 = 5.6418958354775628695e-1;
    /// Beyond this erfc underflows to 0 in f64.
    const XBIG: f64 = 26.543;

    if x.is_nan() {
        return f64::NAN;
    }
    let y = x.abs();
    if y <= 0.46875 {
        // erf by a rational function of x², then 1 − erf.
        let ysq = if y > 1.11e-16 { y * y } else { 0.0 };
        let (mut num, mut den) = (A[4] * ysq, ysq);
        for i in 0..3 {
            num = (num + A[i]) * ysq;
            den = (den + B[i]) * ysq;
        }
        return 1.0 - x * (num + A[3]) / (den + B[3]);
    }
    // exp(−y²) split as exp(−ŷ²)·exp(−(y−ŷ)(y+ŷ)) with ŷ = y truncated to 1/16, to keep its
    // accuracy for large y.
    let scaled_exp = |r: f64| {
        let ysq = (y * 16.0).trunc() / 16.0;
        let del = (y - ysq) * (y + ysq);
        (-ysq * ysq).exp() * (-del).exp() * r
    };
    let tail = if y <= 4.0 {
        let (mut num, mut den) = (C[8] * y, y);
        for i in 0..7 {
            num = (num + C[i]) * y;
            den = (den + D[i]) * y;
        }
        scaled_exp((num + C[7]) / (den + D[7]))
    } else if y >= XBIG {
        0.0
    } else {
        let ysq = 1.0 / (y * y);
        let (mut num, mut den) = (P[5] * ysq, ysq);
        for i in 0..4 {
            num = (num + P[i]) * ysq;
            den = (den + Q[i]) * ysq;
        }
        let r = ysq * (num + P[4]) / (den + Q[4]);
        scaled_exp((FRAC_1_SQRT_PI - r) / y)
    };
    if x < 0.0 { 2.0 - tail } else { tail }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rel_close(a: f64, b: f64, tol: f64) -> bool {
        a == b || ((a - b) / b).abs() < tol
    }

    #[test]
    fn erfc_matches_scipy_in_every_interval() {
        // scipy.special.erfc (scipy 1.17.1), across Cody's three intervals and both signs.
        let reference = [
            (-3.0, 1.9999779095030015),
            (-0.5, 1.5204998778130465),
            (0.0, 1.0),
            (0.1, 0.8875370839817152),
            (0.46875, 0.507386526782062),
            (0.5, 0.4795001221869535),
            (1.0, 0.15729920705028516),
            (2.0, 0.004677734981047266),
            (3.9, 3.479224859723178e-08),
            (4.0, 1.541725790028002e-08),
            (4.5, 1.9661604415428878e-10),
            (6.0, 2.1519736712498913e-17),
            (10.0, 2.0884875837625446e-45),
            (26.0, 5.663192408856145e-296),
            (27.0, 0.0),
        ];
        for (x, want) in reference {
            assert!(rel_close(erfc(x), want, 1e-13), "erfc({x}) = {} ≠ {want}", erfc(x));
        }
        assert!(erfc(f64::NAN).is_nan());
        assert_eq!(erfc(f64::INFINITY), 0.0);
        assert_eq!(erfc(f64::NEG_INFINITY), 2.0);
    }

    #[test]
    fn normal_tails_are_complementary_and_symmetric() {
        assert!(rel_close(normal_cdf(1.959963984540054), 0.975, 1e-14));
        assert!(rel_close(normal_sf(1.959963984540054), 0.025, 1e-13));
        assert_eq!(normal_cdf(0.0), 0.5);
        for z in [-2.5, -0.3, 0.7, 3.1] {
            assert!((normal_cdf(z) + normal_sf(z) - 1.0).abs() < 1e-15);
            assert!((normal_cdf(-z) - normal_sf(z)).abs() < 1e-15);
        }
    }

    #[test]
    fn average_ranks_share_ties() {
        assert_eq!(
            average_ranks(&[1.0, 2.0, 2.0, 3.0, 5.0, 2.0, 3.0, 3.0, 4.0]),
            [1.0, 3.0, 3.0, 6.0, 9.0, 3.0, 6.0, 6.0, 8.0]
        );
    }

    #[test]
    fn separated_samples_by_hand() {
        // x holds ranks 7..=12 (sum 57), expected 6·13/2 = 39, sd √(36·13/12) = √39.
        let x = [10.0, 11.0, 12.0, 13.0, 14.0, 15.0];
        let y = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0];
        let r = rank_sum_greater(&x, &y).unwrap();
        assert!((r.statistic - 18.0 / 39f64.sqrt()).abs() < 1e-12);
        // scipy.stats.ranksums(x, y, alternative="greater") → (2.8823067684915684, 0.0019738759284517286)
        assert!(rel_close(r.statistic, 2.8823067684915684, 1e-14));
        assert!(rel_close(r.p, 0.0019738759284517286, 1e-12));
        let l = rank_sum_less(&x, &y).unwrap();
        assert_eq!(l.statistic, r.statistic);
        assert!(rel_close(l.p, 0.9980261240715482, 1e-12));
    }

    #[test]
    fn ties_get_average_ranks_as_in_scipy() {
        // Ranks of x: 1, 3, 3, 6, 9 → 22 against 25 expected, sd √(20·10/12).
        let x = [1.0, 2.0, 2.0, 3.0, 5.0];
        let y = [2.0, 3.0, 3.0, 4.0];
        let r = rank_sum_greater(&x, &y).unwrap();
        // scipy.stats.ranksums(x, y, alternative="greater") → (-0.7348469228349533, 0.7687836367747618)
        assert!(rel_close(r.statistic, -0.7348469228349533, 1e-14));
        assert!(rel_close(r.p, 0.7687836367747618, 1e-12));
        // alternative="less" → 0.2312163632252382
        assert!(rel_close(rank_sum_less(&x, &y).unwrap().p, 0.2312163632252382, 1e-12));
    }

    #[test]
    fn thesis_style_comparisons_match_scipy() {
        // Reciprocal learning, iteration 2 vs 1 per subject:
        // scipy.stats.ranksums([.88,.71,.68,.94,.80], [.61,.69,.70,.86,.82], alternative="greater")
        let r = rank_sum_greater(&[0.88, 0.71, 0.68, 0.94, 0.80], &[0.61, 0.69, 0.70, 0.86, 0.82]).unwrap();
        assert!(rel_close(r.statistic, 0.9400193421607683, 1e-14));
        assert!(rel_close(r.p, 0.17360381967471228, 1e-12));
        // scipy.stats.ranksums([79.3,81.0,77.5,83.2,75.9], [73.0,71.5,74.1,70.2,76.0], alternative="greater")
        let r = rank_sum_greater(&[79.3, 81.0, 77.5, 83.2, 75.9], &[73.0, 71.5, 74.1, 70.2, 76.0]).unwrap();
        assert!(rel_close(r.statistic, 2.40227165218863, 1e-14));
        assert!(rel_close(r.p, 0.008146801810514264, 1e-12));
    }

    #[test]
    fn empty_or_nan_samples_have_no_test() {
        assert_eq!(rank_sum_greater(&[], &[1.0]), None);
        assert_eq!(rank_sum_less(&[1.0], &[]), None);
        assert_eq!(rank_sum_greater(&[1.0, f64::NAN], &[2.0]), None);
    }
}
