//! The figures survey teams judge a scalar compensation by.
//!
//! - **Fourth-difference noise:** the standard deviation of
//!   `d_k = (x_{k−2} − 4x_{k−1} + 6x_k − 4x_{k+1} + x_{k+2}) / 16`, nT (high-resolution surveys ask
//!   for less than about 0.1 nT).
//! - **Improvement ratio (IR):** `std(band-passed before) / std(band-passed after)` over the same
//!   samples.
//! - **Figure of merit (FOM):** the sum over the box's manoeuvres (4 headings × roll, pitch, yaw)
//!   of the peak-to-peak amplitude of the band-passed signal within each manoeuvre, nT.
//! - **Per line:** the standard deviation of `x − truth` after removing each line's mean.
//!
//! Standard deviations here are population ones (divided by `n`), NaN for empty input.

/// The population standard deviation of `x` (NaN when empty).
pub fn std_dev(x: &[f64]) -> f64 {
    if x.is_empty() {
        return f64::NAN;
    }
    let n = x.len() as f64;
    let mean = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / n).sqrt()
}

/// The fourth difference of `x` divided by 16, `x.len() − 4` values.
pub fn fourth_difference(x: &[f64]) -> Vec<f64> {
    x.windows(5)
        .map(|w| (w[0] - 4.0 * w[1] + 6.0 * w[2] - 4.0 * w[3] + w[4]) / 16.0)
        .collect()
}

/// The standard deviation of the fourth difference, nT (NaN for fewer than 5 samples).
pub fn fourth_difference_noise(x: &[f64]) -> f64 {
    std_dev(&fourth_difference(x))
}

/// `std(before) / std(after)` of two band-passed series.
pub fn improvement_ratio(before_bp: &[f64], after_bp: &[f64]) -> f64 {
    std_dev(before_bp) / std_dev(after_bp)
}

/// The peak-to-peak amplitude of `x` over `range` (NaN when the range is empty).
pub fn peak_to_peak(x: &[f64], range: std::ops::Range<usize>) -> f64 {
    let s = &x[range.start.min(x.len())..range.end.min(x.len())];
    if s.is_empty() {
        return f64::NAN;
    }
    let (lo, hi) = s
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), v| {
            (l.min(*v), h.max(*v))
        });
    hi - lo
}

/// The sum of the peak-to-peak amplitudes of the band-passed `x_bp` over the manoeuvres.
pub fn figure_of_merit(x_bp: &[f64], manoeuvres: &[std::ops::Range<usize>]) -> f64 {
    manoeuvres
        .iter()
        .map(|r| peak_to_peak(x_bp, r.clone()))
        .sum()
}

/// One line's error figure.
#[derive(Debug, Clone, PartialEq)]
pub struct LineStd {
    pub line: f64,
    pub samples: usize,
    /// The line's mean of `x − truth`, nT.
    pub mean_nt: f64,
    /// The standard deviation of `x − truth` after removing that mean, nT.
    pub std_nt: f64,
}

/// Per line (in the order lines first appear), the std of `x − truth` after removing the line's
/// mean. Samples with a non-finite difference or line number are left out.
pub fn per_line_std(x: &[f64], truth: &[f64], lines: &[f64]) -> Vec<LineStd> {
    let mut order: Vec<f64> = Vec::new();
    let mut groups: Vec<Vec<f64>> = Vec::new();
    for ((a, t), l) in x.iter().zip(truth).zip(lines) {
        let d = a - t;
        if !d.is_finite() || !l.is_finite() {
            continue;
        }
        let i = match order.iter().position(|o| o == l) {
            Some(i) => i,
            None => {
                order.push(*l);
                groups.push(Vec::new());
                order.len() - 1
            }
        };
        groups[i].push(d);
    }
    order
        .into_iter()
        .zip(groups)
        .map(|(line, d)| LineStd {
            line,
            samples: d.len(),
            mean_nt: d.iter().sum::<f64>() / d.len() as f64,
            std_nt: std_dev(&d),
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fourth_difference_of_a_cubic_is_zero_and_of_white_noise_is_known() {
        let cubic: Vec<f64> = (0..50)
            .map(|k| (k as f64).powi(3) - 2.0 * k as f64)
            .collect();
        assert!(fourth_difference_noise(&cubic) < 1e-9);
        // For white noise of σ = 1 the fourth difference / 16 has σ √70 / 16 ≈ 0.523.
        let mut rng = crate::rng::Rng::new(3);
        let x: Vec<f64> = (0..200_000).map(|_| rng.normal()).collect();
        let got = fourth_difference_noise(&x);
        assert!((got - 70f64.sqrt() / 16.0).abs() < 0.005, "{got}");
    }

    #[test]
    fn fom_sums_peak_to_peak_and_lines_remove_their_means() {
        let x = [0.0, 2.0, -1.0, 5.0, 4.0, 4.0];
        assert_eq!(figure_of_merit(&x, &[0..3, 3..6]), 3.0 + 1.0);
        let lines = [1.0, 1.0, 1.0, 2.0, 2.0, 2.0];
        let truth = [0.0; 6];
        let r = per_line_std(&[10.0, 11.0, 12.0, -5.0, -5.0, -5.0], &truth, &lines);
        assert_eq!(r.len(), 2);
        assert!((r[0].std_nt - (2.0f64 / 3.0).sqrt()).abs() < 1e-12);
        assert_eq!(r[1].std_nt, 0.0);
        assert_eq!(r[1].mean_nt, -5.0);
        assert!((improvement_ratio(&[2.0, -2.0], &[1.0, -1.0]) - 2.0).abs() < 1e-15);
    }
}
