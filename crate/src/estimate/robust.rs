//! Robust weights: a redescending M-estimator that ends in hard rejection, and the excluded
//! segments it leaves.
//!
//! ## Rule
//! With `e` the 3-D residual of a sample under the current weighting model and `σ̂` the robust
//! scale (the median of `|e|` over an even subsample of at most [`SCALE_SAMPLES`] samples,
//! divided by 1.538, the median of a χ₃ variable, so that `σ̂` is the per-component standard
//! deviation of Gaussian residuals):
//!
//! - while iterating, Tukey's biweight on `|e|`: `w = (1 − (|e| / (c σ̂))²)²` for
//!   `|e| < c σ̂`, else 0, with `c =` [`BIWEIGHT_C`];
//! - for the final fit, rejection: `w = 1` for `|e| ≤ r σ̂`, else 0, with `r =` [`REJECT_AT`]
//!   (a Gaussian 3-D residual exceeds 5σ with probability 1.5e-5, so clean data keep full
//!   efficiency while spikes and crashes get no weight at all).
//!
//! Contiguous runs of rejected samples become [`Segment`]s on the log's own time axis.
//!
//! ## References
//! Tukey's biweight: Beaton & Tukey, Technometrics 16 (1974); Maronna, Martin & Yohai, *Robust
//! Statistics* (2006), ch. 2 and 4.

use nalgebra::Vector3;

/// The biweight's tuning constant on the residual norm, in units of `σ̂`.
pub const BIWEIGHT_C: f64 = 6.0;
/// The rejection threshold of the final fit, in units of `σ̂`.
pub const REJECT_AT: f64 = 5.0;
/// The most samples the scale estimate looks at.
pub const SCALE_SAMPLES: usize = 20_000;
/// The median of a χ distribution with three degrees of freedom.
const MEDIAN_CHI3: f64 = 1.5381722;
/// The most residuals kept per segment for its median.
const SEGMENT_RESIDUALS: usize = 4096;

/// The biweight of a residual norm.
#[inline]
pub fn biweight(e_norm: f64, scale: f64) -> f64 {
    let c = BIWEIGHT_C * scale;
    if !(e_norm < c) {
        return 0.0;
    }
    let u = e_norm / c;
    let v = 1.0 - u * u;
    v * v
}

/// The scale `σ̂` from a set of residual norms (consumed).
pub fn scale_from(mut norms: Vec<f64>) -> Option<f64> {
    norms.retain(|v| v.is_finite());
    if norms.is_empty() {
        return None;
    }
    let mid = norms.len() / 2;
    let median = *norms.select_nth_unstable_by(mid, f64::total_cmp).1;
    // A perfect fit has zero residuals; keep the scale positive so that nothing divides by zero
    // and no sample of a noise-free log is rejected.
    Some((median / MEDIAN_CHI3).max(1e-9))
}

/// A contiguous run of samples the robust fit gave no weight.
#[derive(Debug, Clone, PartialEq)]
pub struct Segment {
    /// The input (log) it belongs to.
    pub input: usize,
    pub start_s: f64,
    pub end_s: f64,
    pub samples: usize,
    pub median_residual_nt: f64,
    pub reason: String,
}

/// Collects rejected runs while a pass walks one input in order.
#[derive(Debug, Default)]
pub struct SegmentTracker {
    current: Option<(f64, f64, usize, Vec<f64>)>,
    pub segments: Vec<Segment>,
    pub rejected: usize,
}

impl SegmentTracker {
    /// Records the sample at `time_s`: rejected with residual norm `e_norm`, or accepted.
    #[inline]
    pub fn record(&mut self, input: usize, time_s: f64, rejected: bool, e_norm: f64, thr: f64) {
        if rejected {
            self.rejected += 1;
            match &mut self.current {
                Some((_, end, n, res)) => {
                    *end = time_s;
                    *n += 1;
                    if res.len() < SEGMENT_RESIDUALS {
                        res.push(e_norm);
                    }
                }
                None => self.current = Some((time_s, time_s, 1, vec![e_norm])),
            }
        } else {
            self.close(input, thr);
        }
    }

    /// Ends the current run, if any.
    pub fn close(&mut self, input: usize, thr: f64) {
        if let Some((start_s, end_s, samples, res)) = self.current.take() {
            let median = {
                let mut r = res;
                let mid = r.len() / 2;
                *r.select_nth_unstable_by(mid, f64::total_cmp).1
            };
            let kind = match samples {
                1 | 2 => "spike",
                3..=9 => "short disturbance",
                _ => "sustained disturbance (take-off, landing, a crash or a switched load)",
            };
            self.segments.push(Segment {
                input,
                start_s,
                end_s,
                samples,
                median_residual_nt: median,
                reason: format!(
                    "{kind}: residual {median:.0} nT, above the rejection threshold of {thr:.0} nT ({REJECT_AT} × the robust scale)"
                ),
            });
        }
    }
}

/// The residual norm of a compensated vector against the reference.
#[inline]
pub fn residual_norm(comp: &Vector3<f64>, reference_body: &Vector3<f64>) -> f64 {
    (comp - reference_body).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn scale_of_gaussian_norms_is_the_component_sigma() {
        // Norms of 3-D vectors with unit components on a regular grid of quantiles are not
        // available in closed form; a deterministic pseudo-random sample of 20 000 suffices
        // (the median's sampling error is about 1 %).
        let mut rng = crate::rng::Rng::new(7);
        let norms: Vec<f64> = (0..20_000)
            .map(|_| Vector3::new(rng.normal(), rng.normal(), rng.normal()).norm() * 4.0)
            .collect();
        let s = scale_from(norms).unwrap();
        assert!((s - 4.0).abs() < 0.1, "{s}");
        assert_eq!(biweight(25.0, 4.0), 0.0);
        assert!((biweight(0.0, 4.0) - 1.0).abs() < 1e-15);
    }

    #[test]
    fn runs_become_segments() {
        let mut t = SegmentTracker::default();
        for k in 0..20 {
            let rejected = (5..9).contains(&k);
            t.record(0, k as f64 * 0.1, rejected, 1000.0 + k as f64, 50.0);
        }
        t.close(0, 50.0);
        assert_eq!(t.segments.len(), 1);
        let s = &t.segments[0];
        assert_eq!((s.samples, s.start_s, s.end_s), (4, 0.5, 0.8));
        assert_eq!(s.median_residual_nt, 1007.0);
        assert_eq!(t.rejected, 4);
    }
}
