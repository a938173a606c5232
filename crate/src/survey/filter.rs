//! Butterworth filters as second-order sections, run forward and backward.
//!
//! ## Design
//! The analog prototype of order `n` has the poles `p_k = exp(iπ(2k + n + 1)/(2n))`,
//! `k = 0 … n−1`, on the left half of the unit circle. The band edges are prewarped,
//! `Ω = 2 f_s tan(π f / f_s)`; a band-pass maps each prototype pole to the two roots of
//! `s² − p·B·s + Ω₀² = 0` (`B = Ω₂ − Ω₁`, `Ω₀² = Ω₁Ω₂`) and adds `n` zeros at `s = 0`; a low-pass
//! scales the poles by `Ω₂`, a high-pass inverts them (`Ω₁/p`) and adds `n` zeros at 0. The
//! bilinear transform `z = (2f_s + s)/(2f_s − s)` sends the analog zeros at 0 to `z = 1` and those
//! at infinity to `z = −1`. The gain makes the response exactly 1 at the band's centre (the
//! prototype's gain): `|H| = 1` at `Ω₀` (band-pass), DC (low-pass) or Nyquist (high-pass). This is
//! the design of SciPy's `butter` and Julia's DSP.jl `digitalfilter(Bandpass(…), Butterworth(n))`,
//! which MagNav.jl's `get_bpf` uses (4 poles, 0.1–0.9 Hz at 10 Hz).
//!
//! ## Forward and backward
//! [`Sos::filtfilt`] runs the cascade forward, then backward over the reversed output, so the
//! phase cancels and the magnitude response is squared. The ends are handled as DSP.jl and SciPy
//! do: the signal is extended at each end by an odd reflection about its end sample
//! (`2x₀ − x_k`) of `3·(2·sections)` samples, and each pass starts every section in the steady
//! state of a unit step scaled by the first sample. The first and last samples are still less
//! trustworthy than the middle: callers trim them (MagNav.jl trims 20 at each end).
//!
//! Sections are in direct form II transposed: `y = b₀x + s₁; s₁ = b₁x − a₁y + s₂; s₂ = b₂x − a₂y`.

use crate::error::{Error, Result};
use nalgebra::{Complex, Matrix2, Vector2};

/// One second-order section `(b₀ + b₁z⁻¹ + b₂z⁻²)/(1 + a₁z⁻¹ + a₂z⁻²)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Biquad {
    pub b: [f64; 3],
    /// `[a₁, a₂]` (`a₀ = 1`).
    pub a: [f64; 2],
}

/// A cascade of second-order sections.
#[derive(Debug, Clone, PartialEq)]
pub struct Sos {
    pub sections: Vec<Biquad>,
}

/// Which band a Butterworth filter passes, frequencies in Hz.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Band {
    BandPass { low_hz: f64, high_hz: f64 },
    LowPass { high_hz: f64 },
    HighPass { low_hz: f64 },
}

impl Band {
    /// MagNav.jl's choice from two edges: a band-pass when both lie strictly inside
    /// `(0, f_s/2)`, a low-pass or high-pass when only one does, `None` (no filter) otherwise.
    pub fn from_edges(low_hz: f64, high_hz: f64, rate_hz: f64) -> Option<Band> {
        let inside = |f: f64| f > 0.0 && f < rate_hz / 2.0;
        match (inside(low_hz), inside(high_hz)) {
            (true, true) => Some(Band::BandPass { low_hz, high_hz }),
            (false, true) => Some(Band::LowPass { high_hz }),
            (true, false) => Some(Band::HighPass { low_hz }),
            (false, false) => None,
        }
    }
}

/// Designs an order-`poles` Butterworth filter for samples at `rate_hz`.
///
/// Fails when the order is 0 or above 20, the rate is not positive, an edge is not inside
/// `(0, rate/2)` or a band-pass's edges are not increasing.
pub fn butterworth(poles: usize, band: Band, rate_hz: f64) -> Result<Sos> {
    if poles == 0 || poles > 20 {
        return Err(Error::invalid(format!(
            "a Butterworth filter needs between 1 and 20 poles, not {poles}"
        )));
    }
    if !(rate_hz > 0.0 && rate_hz.is_finite()) {
        return Err(Error::invalid(format!(
            "the sample rate must be positive to design a filter, not {rate_hz} Hz"
        )));
    }
    let nyquist = rate_hz / 2.0;
    let check = |f: f64| {
        if f > 0.0 && f < nyquist {
            Ok(())
        } else {
            Err(Error::invalid(format!(
                "a band edge of {f} Hz is not between 0 and the Nyquist frequency {nyquist} Hz; \
                 choose edges inside it (MagNav.jl: 0.1 and 0.9 Hz at 10 Hz)"
            )))
        }
    };
    let fs2 = 2.0 * rate_hz;
    let warp = |f: f64| fs2 * (std::f64::consts::PI * f / rate_hz).tan();
    let proto: Vec<Complex<f64>> = (0..poles)
        .map(|k| {
            let theta = std::f64::consts::PI * (2 * k + poles + 1) as f64 / (2 * poles) as f64;
            Complex::new(theta.cos(), theta.sin())
        })
        .collect();
    // Analog poles, the number of analog zeros at s = 0, and the frequency (rad/s, digital) where
    // the gain is normalised to 1.
    let (analog, zeros_at_zero, centre_rad) = match band {
        Band::BandPass { low_hz, high_hz } => {
            check(low_hz)?;
            check(high_hz)?;
            if low_hz >= high_hz {
                return Err(Error::invalid(format!(
                    "the band's low edge ({low_hz} Hz) must be below its high edge ({high_hz} Hz)"
                )));
            }
            let (w1, w2) = (warp(low_hz), warp(high_hz));
            let (bw, w0sq) = (w2 - w1, w1 * w2);
            let mut out = Vec::with_capacity(2 * poles);
            for p in &proto {
                let half = p * (bw / 2.0);
                let root = (half * half - w0sq).sqrt();
                out.push(half + root);
                out.push(half - root);
            }
            let centre = 2.0 * (w0sq.sqrt() / fs2).atan();
            (out, poles, centre)
        }
        Band::LowPass { high_hz } => {
            check(high_hz)?;
            let w = warp(high_hz);
            (proto.iter().map(|p| p * w).collect(), 0, 0.0)
        }
        Band::HighPass { low_hz } => {
            check(low_hz)?;
            let w = warp(low_hz);
            let poles_hp = proto.iter().map(|p| Complex::new(w, 0.0) / p).collect();
            (poles_hp, poles, std::f64::consts::PI)
        }
    };
    let digital: Vec<Complex<f64>> = analog
        .iter()
        .map(|p| (Complex::new(fs2, 0.0) + p) / (Complex::new(fs2, 0.0) - p))
        .collect();
    // Zeros: the analog ones at 0 go to z = 1, the rest (at infinity) to z = −1.
    let mut zeros = vec![1.0; zeros_at_zero];
    zeros.resize(digital.len(), -1.0);
    let sections = pair_sections(&digital, &zeros);
    let mut sos = Sos { sections };
    let gain = sos.response(centre_rad).norm();
    if !(gain > 0.0 && gain.is_finite()) {
        return Err(Error::invalid(
            "the filter's band is too narrow for the sample rate; widen it",
        ));
    }
    for b in &mut sos.sections[0].b {
        *b /= gain;
    }
    Ok(sos)
}

/// Groups poles (conjugate pairs, then real ones two by two) and real zeros into sections.
fn pair_sections(poles: &[Complex<f64>], zeros: &[f64]) -> Vec<Biquad> {
    let tiny = 1e-12;
    let mut quadratics: Vec<[f64; 2]> = Vec::new();
    let mut reals: Vec<f64> = Vec::new();
    for p in poles {
        if p.im > tiny {
            quadratics.push([-2.0 * p.re, p.norm_sqr()]);
        } else if p.im.abs() <= tiny {
            reals.push(p.re);
        }
    }
    for pair in reals.chunks(2) {
        match pair {
            [p, q] => quadratics.push([-(p + q), p * q]),
            [p] => quadratics.push([-p, 0.0]),
            _ => {}
        }
    }
    // Zeros at +1 are paired with zeros at −1 first (band-pass: 1 − z⁻²).
    let mut ones: Vec<f64> = zeros.iter().copied().filter(|z| *z > 0.0).collect();
    let mut minus: Vec<f64> = zeros.iter().copied().filter(|z| *z < 0.0).collect();
    let mut numerators = Vec::new();
    while !ones.is_empty() || !minus.is_empty() {
        let (z1, z2) = match (ones.pop(), minus.pop()) {
            (Some(a), Some(b)) => (Some(a), Some(b)),
            (Some(a), None) => (Some(a), ones.pop()),
            (None, Some(b)) => (Some(b), minus.pop()),
            (None, None) => (None, None),
        };
        numerators.push(match (z1, z2) {
            (Some(a), Some(b)) => [1.0, -(a + b), a * b],
            (Some(a), None) => [1.0, -a, 0.0],
            _ => [1.0, 0.0, 0.0],
        });
    }
    quadratics
        .iter()
        .enumerate()
        .map(|(i, a)| Biquad {
            b: numerators.get(i).copied().unwrap_or([1.0, 0.0, 0.0]),
            a: *a,
        })
        .collect()
}

impl Biquad {
    /// The state `[s₁, s₂]` after a long run of unit input: solves `(I − F) s = g` for the
    /// direct form II transposed recursion `s ← F s + g`.
    fn step_state(&self) -> [f64; 2] {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        // s₁' = −a₁ s₁ + s₂ + (b₁ − a₁ b₀), s₂' = −a₂ s₁ + (b₂ − a₂ b₀).
        let m = Matrix2::new(1.0 + a1, -1.0, a2, 1.0);
        let g = Vector2::new(b1 - a1 * b0, b2 - a2 * b0);
        match m.lu().solve(&g) {
            Some(s) => [s[0], s[1]],
            None => [0.0, 0.0],
        }
    }

    /// Runs this section in place from the state `s`.
    fn run(&self, x: &mut [f64], mut s: [f64; 2]) {
        let [b0, b1, b2] = self.b;
        let [a1, a2] = self.a;
        for v in x.iter_mut() {
            let input = *v;
            let y = b0 * input + s[0];
            s[0] = b1 * input - a1 * y + s[1];
            s[1] = b2 * input - a2 * y;
            *v = y;
        }
    }
}

impl Sos {
    /// The complex response at the digital frequency `omega` (rad/sample).
    pub fn response(&self, omega: f64) -> Complex<f64> {
        let z1 = Complex::new(omega.cos(), -omega.sin());
        let z2 = z1 * z1;
        self.sections.iter().fold(Complex::new(1.0, 0.0), |acc, s| {
            let num = Complex::new(s.b[0], 0.0) + z1 * s.b[1] + z2 * s.b[2];
            let den = Complex::new(1.0, 0.0) + z1 * s.a[0] + z2 * s.a[1];
            acc * num / den
        })
    }

    /// The samples added at each end before filtering forward and backward.
    pub fn pad_len(&self) -> usize {
        6 * self.sections.len()
    }

    /// Runs the cascade forward from the steady state of the first sample.
    fn forward(&self, x: &mut [f64]) {
        let Some(&first) = x.first() else { return };
        // The steady state of each section scales with the DC level it sees, which is the
        // first sample times the DC gains of the sections before it.
        let mut level = first;
        for s in &self.sections {
            let zi = s.step_state();
            s.run(x, [zi[0] * level, zi[1] * level]);
            let dc = (s.b[0] + s.b[1] + s.b[2]) / (1.0 + s.a[0] + s.a[1]);
            level *= dc;
        }
    }

    /// Filters `x` forward and backward (zero phase), with odd-reflection padding at both ends.
    ///
    /// Signals shorter than the padding plus one sample are refused: the edges would be all
    /// that is left.
    pub fn filtfilt(&self, x: &[f64]) -> Result<Vec<f64>> {
        let pad = self.pad_len();
        if x.len() <= pad {
            return Err(Error::new(
                crate::ErrorKind::TooFewSamples,
                format!(
                    "{} samples are too few to filter forward and backward with {} sections; \
                     at least {} are needed",
                    x.len(),
                    self.sections.len(),
                    pad + 1
                ),
            ));
        }
        let n = x.len();
        let mut ext = Vec::with_capacity(n + 2 * pad);
        ext.extend((1..=pad).rev().map(|k| 2.0 * x[0] - x[k]));
        ext.extend_from_slice(x);
        ext.extend((1..=pad).map(|k| 2.0 * x[n - 1] - x[n - 1 - k]));
        self.forward(&mut ext);
        ext.reverse();
        self.forward(&mut ext);
        ext.reverse();
        Ok(ext[pad..pad + n].to_vec())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The analog Butterworth band-pass magnitude at the prewarped frequency of `f`.
    fn analog_bandpass(f: f64, lo: f64, hi: f64, fs: f64, n: i32) -> f64 {
        let warp = |f: f64| 2.0 * fs * (std::f64::consts::PI * f / fs).tan();
        let (w, w1, w2) = (warp(f), warp(lo), warp(hi));
        let x = (w * w - w1 * w2) / (w * (w2 - w1));
        1.0 / (1.0 + x.powi(2 * n)).sqrt()
    }

    #[test]
    fn bandpass_matches_the_analog_response_through_the_bilinear_map() {
        let sos = butterworth(
            4,
            Band::BandPass {
                low_hz: 0.1,
                high_hz: 0.9,
            },
            10.0,
        )
        .unwrap();
        assert_eq!(sos.sections.len(), 4);
        for &f in &[0.02, 0.05, 0.1, 0.2, 0.3, 0.5, 0.9, 1.5, 3.0, 4.9] {
            let got = sos.response(2.0 * std::f64::consts::PI * f / 10.0).norm();
            let want = analog_bandpass(f, 0.1, 0.9, 10.0, 4);
            assert!((got - want).abs() < 1e-9, "{f} Hz: {got} vs {want}");
        }
    }

    #[test]
    fn lowpass_and_highpass_have_half_power_at_the_edge() {
        let lp = butterworth(3, Band::LowPass { high_hz: 1.0 }, 10.0).unwrap();
        let hp = butterworth(4, Band::HighPass { low_hz: 1.0 }, 10.0).unwrap();
        let w = 2.0 * std::f64::consts::PI * 0.1;
        assert!((lp.response(w).norm() - 0.5f64.sqrt()).abs() < 1e-9);
        assert!((hp.response(w).norm() - 0.5f64.sqrt()).abs() < 1e-9);
        assert!((lp.response(0.0).norm() - 1.0).abs() < 1e-12);
        assert!(hp.response(0.0).norm() < 1e-12);
    }

    #[test]
    fn filtfilt_keeps_a_constant_at_zero_and_passes_the_band_without_phase() {
        let sos = butterworth(
            4,
            Band::BandPass {
                low_hz: 0.1,
                high_hz: 0.9,
            },
            10.0,
        )
        .unwrap();
        let flat = sos.filtfilt(&vec![50_000.0; 400]).unwrap();
        assert!(flat.iter().all(|v| v.abs() < 1e-6), "{:?}", &flat[..4]);
        // A 0.3 Hz sine passes with gain |H|² and no delay.
        let f = 0.3;
        let x: Vec<f64> = (0..2000)
            .map(|k| (2.0 * std::f64::consts::PI * f * k as f64 / 10.0).sin())
            .collect();
        let y = sos.filtfilt(&x).unwrap();
        let g = sos
            .response(2.0 * std::f64::consts::PI * f / 10.0)
            .norm_sqr();
        for k in 700..1300 {
            assert!(
                (y[k] - g * x[k]).abs() < 1e-6,
                "sample {k}: {} vs {}",
                y[k],
                g * x[k]
            );
        }
    }

    #[test]
    fn bad_designs_are_refused() {
        assert!(butterworth(0, Band::LowPass { high_hz: 1.0 }, 10.0).is_err());
        assert!(butterworth(4, Band::LowPass { high_hz: 5.0 }, 10.0).is_err());
        assert!(butterworth(
            4,
            Band::BandPass {
                low_hz: 0.9,
                high_hz: 0.1
            },
            10.0
        )
        .is_err());
        let sos = butterworth(4, Band::LowPass { high_hz: 1.0 }, 10.0).unwrap();
        assert!(sos.filtfilt(&[1.0; 10]).is_err());
    }
}
