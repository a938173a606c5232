//! A simulated airborne survey with known truth: a calibration box at altitude, then survey lines
//! low over a crustal anomaly.
//!
//! ## The flight
//! At 10 Hz and 60 m/s: a box of four legs (headings 0°, 90°, 180°, 270°) at 3000 m, each leg
//! 15 s level, then roll ±10°, pitch ±5° and yaw ±5°, each three periods of 5 s with 5 s of level
//! flight between them, then 10 s level; 90° turns of 30 s at 20° bank between legs; then a turn
//! onto the survey lines at 400 m (heading 0°, a 180° turn, heading 180°, 150 s each). Light
//! turbulence (a few tenths of a degree at 0.2–0.6 Hz) rides on every axis everywhere. Line
//! numbers: the box `1001.01`, the lines `1002.01`, `1003.01`, turns and transit NaN.
//!
//! ## The fields
//! ```text
//! B_e(t)   = F̂ (|F| + anomaly(x, y, h) + diurnal(t))                     earth, NED, nT
//! b(t)     = C_bn(t) B_e(t)                                               true body field
//! fluxgate = A_sm b + H_p + ε_f,              ε_f ~ N(0, σ_f² I)   flux_b, and each extra one
//! scalar_i = |B_e| + Σ_j c_ij a_j(b) + ε_i,   ε_i ~ N(0, σ_i²)            a_j: the TL columns
//! INS      = C_bn(t) turned by a fixed boresight error, plus white noise σ_att
//! ```
//! with `F` the IGRF-like main field at Ottawa in 2020 (`[17 600, −3 900, 51 300]` nT NED), the
//! anomaly a sum of three Gaussian sources whose amplitude falls with `(w/(w + h))²` and whose
//! width grows as `w + h`, and the diurnal `15 sin(2πt/1800) + 3 sin(2πt/300)` nT. The TL
//! interference uses the 18 MagNav.jl columns of the **true** body field with the `z z` induced and
//! eddy coefficients zero (the 16 identifiable ones: `Σu² = 1` and `u·Ḃ ≈ 0` under rotation make
//! the other two redundant).
//!
//! The main fluxgate `flux_b` (`FLUXB`) sits in the tail, clean; an extra one, `flux_c`
//! (`FLUXC`), in the cabin beside the engine: larger hard iron (1–1.6 µT), a 1.5° mounting
//! rotation inside its `A_sm` and 1.5 nT noise. Each extra fluxgate's noise comes from its own
//! random stream (seeded from the scenario's seed and its index), so adding one leaves every
//! other series of a seed unchanged.
//!
//! ## Aircraft currents (opt-in)
//! A scenario may carry aircraft currents ([`SurveyScenario::currents`], empty by default;
//! `magcomp simulate --trajectory survey --survey-currents` adds [`CurrentTruth::strobe`]). Each
//! is a logged column in amperes (`cur_strb`, SGL `CUR_STRB`) and a known interference on some
//! scalars:
//!
//! ```text
//! scalar_i += Σ_c k_ic I_c(t)                          k_ic in nT/A
//! I_strb(t) = s(t) (0.4 + 3.0 exp(−(t − t_f)/0.25 s)) + ε_I,   ε_I ~ N(0, 0.05² A²)
//! ```
//!
//! The anti-collision strobe flashes every 1.25 s (48 a minute, phase random); after each
//! flash `t_f` its power supply recharges the flash capacitor, a 3 A pulse that decays in
//! 0.25 s, over a 0.4 A standing draw. The crew switches it (`s(t)` = 1 on, 0 off): on for
//! 40–120 s, off for 15–45 s, drawn at random. The flashes put the current's variation at
//! 0.8 Hz and its harmonics, the switching at its edges, so its coupling is seen inside the
//! 0.1–0.9 Hz band of the fit. Truth: `k = 0.8 nT/A` on `mag_4_uc` (cabin, 50 cm from the
//! strobe's supply wiring), `k = −1.5 nT/A` on `mag_5_uc`, none on the stinger `mag_1_uc`.
//! Each current's pattern and noise come from its own random stream (seeded from the scenario's
//! seed and its index), so with the currents every other series of a seed is unchanged and
//! the coupled scalars differ by exactly `k I(t)`.

use crate::attitude;
use crate::rng::Rng;
use crate::survey::tl::{self, TermSet};
use nalgebra::{Matrix3, UnitQuaternion, Vector3};
use std::f64::consts::{PI, TAU};

/// One simulated scalar magnetometer's truth.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarTruth {
    /// The column name, MagNav.jl style (`mag_1_uc`).
    pub name: String,
    /// The 18 TL coefficients (MagNav.jl's order and units).
    pub coefficients: Vec<f64>,
    pub noise_nt: f64,
}

/// One extra simulated fluxgate's truth: `reading = A_sm b + H_p + ε`, `ε ~ N(0, σ² I)`.
#[derive(Debug, Clone, PartialEq)]
pub struct FluxgateTruth {
    /// The stem, MagNav.jl style (`flux_c`); SGL's is its upper case without `_` (`FLUXC`).
    pub name: String,
    pub a_sm: Matrix3<f64>,
    pub h_p_nt: Vector3<f64>,
    pub noise_nt: f64,
}

/// An extra fluxgate's readings and truth.
#[derive(Debug, Clone, PartialEq)]
pub struct FluxgateSeries {
    pub truth: FluxgateTruth,
    pub values_nt: Vec<Vector3<f64>>,
}

/// The seed of extra fluxgate `i`'s noise: apart from the scenario's main stream.
fn fluxgate_seed(seed: u64, i: usize) -> u64 {
    seed ^ (0xf1_u64 << 32).wrapping_add(i as u64)
}

/// One simulated aircraft current's truth: the logged current and its couplings.
#[derive(Debug, Clone, PartialEq)]
pub struct CurrentTruth {
    /// The column name, MagNav.jl style (`cur_strb`); SGL's is its upper case (`CUR_STRB`).
    pub name: String,
    /// White noise on the logged current, A.
    pub noise_a: f64,
    /// `(scalar name, k)`: the scalar reads `k I(t)` more, k in nT/A.
    pub couplings_nt_per_a: Vec<(String, f64)>,
}

impl CurrentTruth {
    /// The anti-collision strobe of the module docs: 0.8 nT/A on `mag_4_uc`, −1.5 nT/A on
    /// `mag_5_uc`.
    pub fn strobe() -> CurrentTruth {
        CurrentTruth {
            name: "cur_strb".into(),
            noise_a: 0.05,
            couplings_nt_per_a: vec![("mag_4_uc".into(), 0.8), ("mag_5_uc".into(), -1.5)],
        }
    }

    /// The coupling of `scalar` (0 when it has none), nT/A.
    pub fn k_nt_per_a(&self, scalar: &str) -> f64 {
        self.couplings_nt_per_a
            .iter()
            .filter(|(s, _)| s == scalar)
            .fold(0.0, |sum, (_, k)| sum + k)
    }
}

/// A simulated current's logged values and truth.
#[derive(Debug, Clone, PartialEq)]
pub struct CurrentSeries {
    pub truth: CurrentTruth,
    /// The logged current, A (with its noise).
    pub values_a: Vec<f64>,
    /// The current without the logging noise, A: what couples into the scalars.
    pub true_a: Vec<f64>,
}

/// The seed of current `i`'s pattern and noise: apart from the scenario's main stream and the
/// fluxgates'.
fn current_seed(seed: u64, i: usize) -> u64 {
    seed ^ (0xc5_u64 << 32).wrapping_add(i as u64)
}

/// The strobe's current at `n` samples of `rate_hz` (see the module docs): `(true, logged)`, A.
fn strobe_current_a(rng: &mut Rng, n: usize, rate_hz: f64, noise_a: f64) -> (Vec<f64>, Vec<f64>) {
    const PERIOD_S: f64 = 1.25;
    let phase_s = rng.uniform() * PERIOD_S;
    let mut on = true;
    let mut next_switch_s = 40.0 + 80.0 * rng.uniform();
    let (mut truth, mut logged) = (Vec::with_capacity(n), Vec::with_capacity(n));
    for k in 0..n {
        let t = k as f64 / rate_hz;
        while t >= next_switch_s {
            on = !on;
            next_switch_s += if on {
                40.0 + 80.0 * rng.uniform()
            } else {
                15.0 + 30.0 * rng.uniform()
            };
        }
        let since_flash_s = (t - phase_s).rem_euclid(PERIOD_S);
        let i = if on {
            0.4 + 3.0 * (-since_flash_s / 0.25).exp()
        } else {
            0.0
        };
        truth.push(i);
        logged.push(i + noise_a * rng.normal());
    }
    (truth, logged)
}

/// Everything that determines a simulated survey.
#[derive(Debug, Clone, PartialEq)]
pub struct SurveyScenario {
    pub seed: u64,
    pub rate_hz: f64,
    pub speed_m_s: f64,
    pub main_field_ned_nt: Vector3<f64>,
    pub fluxgate_a_sm: Matrix3<f64>,
    pub fluxgate_h_p_nt: Vector3<f64>,
    pub fluxgate_noise_nt: f64,
    /// Fluxgates beside `flux_b`, written after it.
    pub extra_fluxgates: Vec<FluxgateTruth>,
    /// INS attitude: fixed boresight error (scaled axis, rad) and white noise per axis (rad).
    pub ins_boresight_rad: Vector3<f64>,
    pub ins_noise_rad: f64,
    pub scalars: Vec<ScalarTruth>,
    /// Turbulence amplitude per axis, rad.
    pub turbulence_rad: f64,
    pub box_height_m: f64,
    pub line_height_m: f64,
    /// Aircraft currents and their couplings (default none; see the module docs).
    pub currents: Vec<CurrentTruth>,
}

impl Default for SurveyScenario {
    fn default() -> Self {
        // The stinger: small terms; cabin 4: large permanent and induced terms; cabin 5: strong
        // eddy currents. Order: u x y z, induced xx xy xz yy yz zz, eddy xx xy xz yx yy yz zx zy zz.
        let stinger = vec![
            12.0, -8.0, 5.0, 6.0, -3.0, 4.0, -5.0, 2.0, 0.0, 40.0, -25.0, 15.0, 30.0, -20.0, 10.0,
            -15.0, 25.0, 0.0,
        ];
        let cabin4 = vec![
            350.0, -420.0, 280.0, -260.0, 140.0, -310.0, 190.0, -120.0, 0.0, 600.0, -450.0, 300.0,
            -380.0, 520.0, -260.0, 410.0, -330.0, 0.0,
        ];
        let cabin5 = vec![
            60.0, 90.0, -45.0, 40.0, -30.0, 25.0, -35.0, 20.0, 0.0, 2500.0, -1800.0, 1200.0,
            -1500.0, 2100.0, -900.0, 1600.0, -1300.0, 0.0,
        ];
        let deg = PI / 180.0;
        SurveyScenario {
            seed: 26,
            rate_hz: 10.0,
            speed_m_s: 60.0,
            main_field_ned_nt: Vector3::new(17_600.0, -3_900.0, 51_300.0),
            fluxgate_a_sm: Matrix3::new(
                1.02, 0.01, -0.008, 0.004, 0.985, 0.012, -0.006, 0.009, 1.01,
            ),
            fluxgate_h_p_nt: Vector3::new(450.0, -320.0, 610.0),
            fluxgate_noise_nt: 0.5,
            extra_fluxgates: vec![FluxgateTruth {
                name: "flux_c".into(),
                // A 1.5° rotation about x and about z with 1–3 % scale and cross terms.
                a_sm: Matrix3::new(
                    0.97, -0.021, 0.018, 0.027, 1.03, -0.026, -0.012, 0.025, 0.99,
                ),
                h_p_nt: Vector3::new(-1200.0, 850.0, -1600.0),
                noise_nt: 1.5,
            }],
            ins_boresight_rad: Vector3::new(0.1 * deg, -0.15 * deg, 0.2 * deg),
            ins_noise_rad: 0.01 * deg,
            scalars: vec![
                ScalarTruth {
                    name: "mag_1_uc".into(),
                    coefficients: stinger,
                    noise_nt: 0.02,
                },
                ScalarTruth {
                    name: "mag_4_uc".into(),
                    coefficients: cabin4,
                    noise_nt: 0.05,
                },
                ScalarTruth {
                    name: "mag_5_uc".into(),
                    coefficients: cabin5,
                    noise_nt: 0.03,
                },
            ],
            turbulence_rad: 0.3 * deg,
            box_height_m: 3000.0,
            line_height_m: 400.0,
            currents: Vec::new(),
        }
    }
}

/// A simulated scalar magnetometer: its readings and truth.
#[derive(Debug, Clone, PartialEq)]
pub struct ScalarSeries {
    pub truth: ScalarTruth,
    pub values_nt: Vec<f64>,
    /// The true interference `Σ c_j a_j(b)` (plus `Σ_c k_c I_c` with currents), nT.
    pub interference_nt: Vec<f64>,
}

/// A simulated survey flight.
#[derive(Debug, Clone, PartialEq)]
pub struct SurveySimulation {
    pub scenario: SurveyScenario,
    pub time_s: Vec<f64>,
    /// Line numbers (`NaN` in turns and transit).
    pub line: Vec<f64>,
    /// Local north and east from the start, m, and height above the ground, m.
    pub north_m: Vec<f64>,
    pub east_m: Vec<f64>,
    pub height_m: Vec<f64>,
    /// The true attitude and the INS's (boresight and noise).
    pub q_true: Vec<UnitQuaternion<f64>>,
    pub q_ins: Vec<UnitQuaternion<f64>>,
    /// The true body-frame field and the fluxgate's reading, nT.
    pub b_body_true_nt: Vec<Vector3<f64>>,
    pub fluxgate_nt: Vec<Vector3<f64>>,
    /// The extra fluxgates' readings, in the scenario's order.
    pub extra_fluxgates: Vec<FluxgateSeries>,
    /// The earth's total field at the aircraft `|B_e|`, with its anomaly and diurnal parts, nT.
    pub earth_total_nt: Vec<f64>,
    pub anomaly_nt: Vec<f64>,
    pub diurnal_nt: Vec<f64>,
    pub scalars: Vec<ScalarSeries>,
    /// The aircraft currents, in the scenario's order.
    pub currents: Vec<CurrentSeries>,
    /// The calibration box's samples.
    pub box_range: std::ops::Range<usize>,
}

/// Roll, pitch, yaw (rad) and line of the nominal flight at time `t`, plus the segment table's
/// total duration when `t` is beyond it.
struct Plan {
    segments: Vec<Segment>,
}

#[derive(Clone, Copy)]
struct Segment {
    duration_s: f64,
    kind: Kind,
    line: f64,
    height_m: f64,
}

#[derive(Clone, Copy)]
enum Kind {
    Level {
        heading_rad: f64,
    },
    Manoeuvre {
        heading_rad: f64,
        axis: usize,
        amplitude_rad: f64,
    },
    Turn {
        from_rad: f64,
        by_rad: f64,
    },
}

impl Plan {
    fn new(box_h: f64, line_h: f64) -> Plan {
        let deg = PI / 180.0;
        let mut s = Vec::new();
        let box_line = 1001.01;
        for leg in 0..4 {
            let h = leg as f64 * 90.0 * deg;
            let level = |d: f64| Segment {
                duration_s: d,
                kind: Kind::Level { heading_rad: h },
                line: box_line,
                height_m: box_h,
            };
            let man = |axis: usize, a: f64| Segment {
                duration_s: 15.0,
                kind: Kind::Manoeuvre {
                    heading_rad: h,
                    axis,
                    amplitude_rad: a * deg,
                },
                line: box_line,
                height_m: box_h,
            };
            s.extend([
                level(15.0),
                man(0, 10.0),
                level(5.0),
                man(1, 5.0),
                level(5.0),
                man(2, 5.0),
                level(10.0),
            ]);
            if leg < 3 {
                s.push(Segment {
                    duration_s: 30.0,
                    kind: Kind::Turn {
                        from_rad: h,
                        by_rad: 90.0 * deg,
                    },
                    line: box_line,
                    height_m: box_h,
                });
            }
        }
        let transit = |d: f64, kind: Kind, height_m: f64| Segment {
            duration_s: d,
            kind,
            line: f64::NAN,
            height_m,
        };
        s.push(transit(
            30.0,
            Kind::Turn {
                from_rad: 270.0 * deg,
                by_rad: 90.0 * deg,
            },
            box_h,
        ));
        s.push(transit(60.0, Kind::Level { heading_rad: 0.0 }, line_h));
        s.push(Segment {
            duration_s: 150.0,
            kind: Kind::Level { heading_rad: 0.0 },
            line: 1002.01,
            height_m: line_h,
        });
        s.push(transit(
            60.0,
            Kind::Turn {
                from_rad: 0.0,
                by_rad: 180.0 * deg,
            },
            line_h,
        ));
        s.push(Segment {
            duration_s: 150.0,
            kind: Kind::Level { heading_rad: PI },
            line: 1003.01,
            height_m: line_h,
        });
        Plan { segments: s }
    }

    fn duration_s(&self) -> f64 {
        self.segments.iter().map(|s| s.duration_s).sum()
    }

    /// `(roll, pitch, yaw, line, height, in_box)` at `t`.
    fn at(&self, t: f64) -> (f64, f64, f64, f64, f64, bool) {
        let mut start = 0.0;
        let last = self.segments.len() - 1;
        for (i, seg) in self.segments.iter().enumerate() {
            if t < start + seg.duration_s || i == last {
                let tau = (t - start).clamp(0.0, seg.duration_s);
                let in_box = seg.line == 1001.01;
                let (r, p, y) = match seg.kind {
                    Kind::Level { heading_rad } => (0.0, 0.0, heading_rad),
                    Kind::Manoeuvre {
                        heading_rad,
                        axis,
                        amplitude_rad,
                    } => {
                        let v = amplitude_rad * (TAU * tau / 5.0).sin();
                        let mut rpy = [0.0, 0.0, heading_rad];
                        rpy[axis] += v;
                        (rpy[0], rpy[1], rpy[2])
                    }
                    Kind::Turn { from_rad, by_rad } => {
                        // A smooth turn: heading follows a raised-cosine ramp, bank its rate.
                        let u = tau / seg.duration_s;
                        let yaw = from_rad + by_rad * (u - (TAU * u).sin() / TAU);
                        let bank = 20f64.to_radians() * (1.0 - (TAU * u).cos()) / 2.0;
                        (bank * by_rad.signum(), 0.0, yaw)
                    }
                };
                return (r, p, y, seg.line, seg.height_m, in_box);
            }
            start += seg.duration_s;
        }
        (0.0, 0.0, 0.0, f64::NAN, 0.0, false)
    }
}

/// The crustal anomaly at local position `(north, east)` m and height `h` m above the sources.
pub fn anomaly_nt(north_m: f64, east_m: f64, height_m: f64) -> f64 {
    const SOURCES: [(f64, f64, f64, f64); 3] = [
        // north, east, amplitude nT, width m
        (4_000.0, 19_000.0, 300.0, 300.0),
        (9_500.0, 18_500.0, -180.0, 450.0),
        (6_000.0, 20_500.0, 120.0, 250.0),
    ];
    SOURCES
        .iter()
        .map(|&(n, e, a, w)| {
            let s = w + height_m;
            let r2 = (north_m - n).powi(2) + (east_m - e).powi(2);
            a * (w / s).powi(2) * (-r2 / (2.0 * s * s)).exp()
        })
        .sum()
}

/// The diurnal variation at `t`, nT.
pub fn diurnal_nt(t_s: f64) -> f64 {
    15.0 * (TAU * t_s / 1800.0).sin() + 3.0 * (TAU * t_s / 300.0).sin()
}

/// Generates the survey of a scenario; the same scenario always gives the same flight.
pub fn simulate_survey(sc: &SurveyScenario) -> SurveySimulation {
    let plan = Plan::new(sc.box_height_m, sc.line_height_m);
    let n = (plan.duration_s() * sc.rate_hz).round() as usize;
    let mut rng = Rng::new(sc.seed);
    // Turbulence: three sinusoids per axis with random phases.
    let phases: Vec<[f64; 3]> = (0..3)
        .map(|_| {
            [
                rng.uniform() * TAU,
                rng.uniform() * TAU,
                rng.uniform() * TAU,
            ]
        })
        .collect();
    let freqs = [0.21, 0.37, 0.58];
    let boresight = UnitQuaternion::from_scaled_axis(sc.ins_boresight_rad);
    let f_hat = sc.main_field_ned_nt.normalize();
    let f_norm = sc.main_field_ned_nt.norm();
    let mut out = SurveySimulation {
        scenario: sc.clone(),
        time_s: Vec::with_capacity(n),
        line: Vec::with_capacity(n),
        north_m: Vec::with_capacity(n),
        east_m: Vec::with_capacity(n),
        height_m: Vec::with_capacity(n),
        q_true: Vec::with_capacity(n),
        q_ins: Vec::with_capacity(n),
        b_body_true_nt: Vec::with_capacity(n),
        fluxgate_nt: Vec::with_capacity(n),
        extra_fluxgates: Vec::new(),
        earth_total_nt: Vec::with_capacity(n),
        anomaly_nt: Vec::with_capacity(n),
        diurnal_nt: Vec::with_capacity(n),
        scalars: Vec::new(),
        currents: Vec::new(),
        box_range: 0..0,
    };
    let (mut north, mut east) = (0.0, 16_000.0);
    let (mut box_start, mut box_end) = (None, 0);
    for k in 0..n {
        let t = k as f64 / sc.rate_hz;
        let (r0, p0, y0, line, h, in_box) = plan.at(t);
        let turb = |axis: usize| {
            let scale = if axis == 2 { 0.5 } else { 1.0 };
            sc.turbulence_rad * scale / 3.0
                * (0..3)
                    .map(|i| (TAU * freqs[i] * t + phases[axis][i]).sin())
                    .sum::<f64>()
        };
        let (roll, pitch, yaw) = (r0 + turb(0), p0 + turb(1), y0 + turb(2));
        let q = attitude::q_from_aerospace(roll, pitch, yaw);
        north += sc.speed_m_s / sc.rate_hz * y0.cos();
        east += sc.speed_m_s / sc.rate_hz * y0.sin();
        let anomaly = anomaly_nt(north, east, h);
        let diurnal = diurnal_nt(t);
        let b_ned = f_hat * (f_norm + anomaly + diurnal);
        let b_body = q.inverse_transform_vector(&b_ned);
        let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal());
        let flux = sc.fluxgate_a_sm * b_body + sc.fluxgate_h_p_nt + noise * sc.fluxgate_noise_nt;
        let delta = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * sc.ins_noise_rad;
        let q_ins = q * boresight * UnitQuaternion::from_scaled_axis(delta);
        if in_box {
            box_start.get_or_insert(k);
            box_end = k + 1;
        }
        out.time_s.push(t);
        out.line.push(line);
        out.north_m.push(north);
        out.east_m.push(east);
        out.height_m.push(h);
        out.q_true.push(q);
        out.q_ins.push(q_ins);
        out.b_body_true_nt.push(b_body);
        out.fluxgate_nt.push(flux);
        out.earth_total_nt.push(b_ned.norm());
        out.anomaly_nt.push(anomaly);
        out.diurnal_nt.push(diurnal);
    }
    out.box_range = box_start.unwrap_or(0)..box_end;
    for (i, truth) in sc.extra_fluxgates.iter().enumerate() {
        let mut noise = Rng::new(fluxgate_seed(sc.seed, i));
        let values_nt = out
            .b_body_true_nt
            .iter()
            .map(|b| {
                let e = Vector3::new(noise.normal(), noise.normal(), noise.normal());
                truth.a_sm * b + truth.h_p_nt + e * truth.noise_nt
            })
            .collect();
        out.extra_fluxgates.push(FluxgateSeries {
            truth: truth.clone(),
            values_nt,
        });
    }
    let columns =
        tl::columns(&out.b_body_true_nt, None, &TermSet::default(), &[]).unwrap_or_default();
    for truth in &sc.scalars {
        let interference = tl::interference(&columns, &truth.coefficients);
        let values = (0..n)
            .map(|k| out.earth_total_nt[k] + interference[k] + truth.noise_nt * rng.normal())
            .collect();
        out.scalars.push(ScalarSeries {
            truth: truth.clone(),
            values_nt: values,
            interference_nt: interference,
        });
    }
    for (i, truth) in sc.currents.iter().enumerate() {
        let mut rng = Rng::new(current_seed(sc.seed, i));
        let (true_a, values_a) = strobe_current_a(&mut rng, n, sc.rate_hz, truth.noise_a);
        for s in &mut out.scalars {
            let k = truth.k_nt_per_a(&s.truth.name);
            if k != 0.0 {
                for (j, current) in true_a.iter().enumerate() {
                    s.values_nt[j] += k * current;
                    s.interference_nt[j] += k * current;
                }
            }
        }
        out.currents.push(CurrentSeries {
            truth: truth.clone(),
            values_a,
            true_a,
        });
    }
    out
}

impl SurveySimulation {
    /// The INS's roll, pitch and yaw (rad) per sample.
    pub fn ins_rpy_rad(&self) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
        let mut r = Vec::with_capacity(self.time_s.len());
        let mut p = Vec::with_capacity(self.time_s.len());
        let mut y = Vec::with_capacity(self.time_s.len());
        for q in &self.q_ins {
            let (a, b, c) = attitude::aerospace_from_q(q);
            r.push(a);
            p.push(b);
            y.push(c);
        }
        (r, p, y)
    }

    /// The main field turned into the body frame by the INS attitude, nT (the attitude source of
    /// the direction cosines).
    pub fn reference_body_nt(&self) -> Vec<Vector3<f64>> {
        self.q_ins
            .iter()
            .map(|q| q.inverse_transform_vector(&self.scenario.main_field_ned_nt))
            .collect()
    }
}

/// The site the local north/east coordinates start from (Ottawa), degrees.
pub const ORIGIN_LAT_DEG: f64 = 45.3;
pub const ORIGIN_LON_DEG: f64 = -75.7;

/// How the simulated survey is written.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SurveyFormat {
    /// Geosoft XYZ with SGL's column names (`UNCOMPMAG1`, `FLUXB_X`, `MSL-Z`, …).
    GeosoftXyz,
    /// CSV with MagNav.jl's HDF5 field names (`mag_1_uc`, `flux_b_x`, `alt`, …).
    Csv,
}

impl SurveySimulation {
    /// The flight's columns as `(SGL XYZ name, MagNav.jl name, values)`. Angles in degrees,
    /// heights in m, fields in nT, `COMPMAG1` the earth's total field at the aircraft (the truth a
    /// compensated stinger approaches), `IGRFMAG1` the main field's magnitude.
    pub fn table(&self) -> Vec<(String, String, Vec<f64>)> {
        let n = self.time_s.len();
        let (roll, pitch, yaw) = self.ins_rpy_rad();
        let deg = |v: Vec<f64>| v.into_iter().map(f64::to_degrees).collect::<Vec<f64>>();
        let m_per_deg_lat = 111_132.0;
        let m_per_deg_lon = 111_320.0 * ORIGIN_LAT_DEG.to_radians().cos();
        let mut t: Vec<(String, String, Vec<f64>)> = vec![
            ("LINE".into(), "line".into(), self.line.clone()),
            ("TIME".into(), "tt".into(), self.time_s.clone()),
            (
                "LAT".into(),
                "lat".into(),
                self.north_m
                    .iter()
                    .map(|n| ORIGIN_LAT_DEG + n / m_per_deg_lat)
                    .collect(),
            ),
            (
                "LONG".into(),
                "lon".into(),
                self.east_m
                    .iter()
                    .map(|e| ORIGIN_LON_DEG + e / m_per_deg_lon)
                    .collect(),
            ),
            ("MSL-Z".into(), "alt".into(), self.height_m.clone()),
            ("ROLL".into(), "ins_roll".into(), deg(roll)),
            ("PITCH".into(), "ins_pitch".into(), deg(pitch)),
            (
                "AZIMUTH".into(),
                "ins_yaw".into(),
                deg(yaw).into_iter().map(|y| y.rem_euclid(360.0)).collect(),
            ),
        ];
        let fluxgates = std::iter::once(("flux_b", &self.fluxgate_nt)).chain(
            self.extra_fluxgates
                .iter()
                .map(|f| (f.truth.name.as_str(), &f.values_nt)),
        );
        for (stem, values) in fluxgates {
            let sgl = stem.replace('_', "").to_uppercase();
            for (i, axis) in ["x", "y", "z"].iter().enumerate() {
                t.push((
                    format!("{sgl}_{}", axis.to_uppercase()),
                    format!("{stem}_{axis}"),
                    values.iter().map(|b| b[i]).collect(),
                ));
            }
            t.push((
                format!("{sgl}_TOT"),
                format!("{stem}_t"),
                values.iter().map(|b| b.norm()).collect(),
            ));
        }
        for s in &self.scalars {
            let digits: String = s.truth.name.chars().filter(char::is_ascii_digit).collect();
            t.push((
                format!("UNCOMPMAG{digits}"),
                s.truth.name.clone(),
                s.values_nt.clone(),
            ));
        }
        t.push((
            "COMPMAG1".into(),
            "mag_1_c".into(),
            self.earth_total_nt.clone(),
        ));
        t.push((
            "IGRFMAG1".into(),
            "mag_1_igrf".into(),
            vec![self.scenario.main_field_ned_nt.norm(); n],
        ));
        t.push(("DIURNAL".into(), "diurnal".into(), self.diurnal_nt.clone()));
        for c in &self.currents {
            t.push((
                c.truth.name.to_uppercase(),
                c.truth.name.clone(),
                c.values_a.clone(),
            ));
        }
        t
    }

    /// The flight as text in `format`.
    pub fn to_text(&self, format: SurveyFormat) -> String {
        let table = self.table();
        let columns: Vec<crate::survey::xyz::Column<'_>> = table
            .iter()
            .map(|(xyz, h5, v)| crate::survey::xyz::Column {
                name: if format == SurveyFormat::GeosoftXyz {
                    xyz
                } else {
                    h5
                },
                values: v,
            })
            .collect();
        match format {
            SurveyFormat::GeosoftXyz => crate::survey::xyz::to_geosoft_xyz(
                &[
                    "magcomp simulated survey: calibration box (line 1001.01) at 3000 m, lines 1002.01 and 1003.01 at 400 m".into(),
                    format!("seed {}, {} Hz", self.scenario.seed, self.scenario.rate_hz),
                ],
                &columns,
            ),
            SurveyFormat::Csv => crate::survey::xyz::to_csv(&columns),
        }
    }

    /// The flight as an HDF5 file with MagNav.jl's layout: each column a flat dataset under its
    /// MagNav.jl name (`tt`, `mag_4_uc`, `flux_b_x`, …), as [`crate::log::hdf5::write`] writes.
    pub fn to_hdf5(&self) -> crate::error::Result<Vec<u8>> {
        let table = self.table();
        let columns: Vec<crate::survey::xyz::Column<'_>> = table
            .iter()
            .map(|(_, h5, v)| crate::survey::xyz::Column {
                name: h5,
                values: v,
            })
            .collect();
        crate::log::hdf5::write(&columns)
    }

    /// The truth as JSON: TL term names and coefficients per sensor, the fluxgate's vector model,
    /// the INS errors, the box's time span.
    pub fn truth_json(&self) -> serde_json::Value {
        let sc = &self.scenario;
        let m = |a: &Matrix3<f64>| {
            (0..3)
                .map(|r| [a[(r, 0)], a[(r, 1)], a[(r, 2)]])
                .collect::<Vec<_>>()
        };
        let flux = |name: &str, a: &Matrix3<f64>, h: &Vector3<f64>, noise: f64| serde_json::json!({ "name": name, "a_sm": m(a), "h_p_nt": h.as_slice(), "noise_nt": noise });
        serde_json::json!({
            "scenario": "survey",
            "seed": sc.seed,
            "rate_hz": sc.rate_hz,
            "tl_terms": TermSet::default().names(),
            "scalars": sc.scalars.iter().map(|s| serde_json::json!({
                "name": s.name, "coefficients": s.coefficients, "noise_nt": s.noise_nt,
            })).collect::<Vec<_>>(),
            "fluxgate": flux("flux_b", &sc.fluxgate_a_sm, &sc.fluxgate_h_p_nt, sc.fluxgate_noise_nt),
            "fluxgates": std::iter::once(flux("flux_b", &sc.fluxgate_a_sm, &sc.fluxgate_h_p_nt, sc.fluxgate_noise_nt))
                .chain(sc.extra_fluxgates.iter().map(|f| flux(&f.name, &f.a_sm, &f.h_p_nt, f.noise_nt)))
                .collect::<Vec<_>>(),
            "currents": sc.currents.iter().map(|c| serde_json::json!({
                "name": c.name, "unit": "A", "noise_a": c.noise_a,
                "k_nt_per_a": c.couplings_nt_per_a.iter().map(|(s, k)| (s.clone(), serde_json::json!(k))).collect::<serde_json::Map<_, _>>(),
            })).collect::<Vec<_>>(),
            "main_field_ned_nt": sc.main_field_ned_nt.as_slice(),
            "ins_boresight_deg": sc.ins_boresight_rad.iter().map(|v| v.to_degrees()).collect::<Vec<_>>(),
            "ins_noise_deg": sc.ins_noise_rad.to_degrees(),
            "box_time_s": [self.time_s.get(self.box_range.start).copied().unwrap_or(0.0),
                           self.time_s.get(self.box_range.end.saturating_sub(1)).copied().unwrap_or(0.0)],
            "box_line": 1001.01,
            "survey_lines": [1002.01, 1003.01],
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flight_has_a_box_and_two_lines_and_repeats_itself() {
        let a = simulate_survey(&SurveyScenario::default());
        let b = simulate_survey(&SurveyScenario::default());
        assert!(a.fluxgate_nt == b.fluxgate_nt && a.scalars == b.scalars && a.q_ins == b.q_ins);
        assert_eq!(a.box_range.start, 0);
        assert!((a.box_range.len() as f64 / 10.0 - 410.0).abs() < 0.2);
        let lines: Vec<f64> = [1002.01, 1003.01].to_vec();
        for l in lines {
            assert_eq!(a.line.iter().filter(|v| **v == l).count(), 1500);
        }
        // The anomaly is small on the box and large on the lines.
        let max_abs =
            |r: std::ops::Range<usize>| a.anomaly_nt[r].iter().fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(max_abs(a.box_range.clone()) < 5.0);
        assert!(max_abs(a.box_range.end..a.time_s.len()) > 20.0);
    }

    #[test]
    fn the_strobe_adds_exactly_its_coupling_and_leaves_every_other_series_alone() {
        let plain = simulate_survey(&SurveyScenario::default());
        let with = simulate_survey(&SurveyScenario {
            currents: vec![CurrentTruth::strobe()],
            ..SurveyScenario::default()
        });
        assert!(plain.fluxgate_nt == with.fluxgate_nt && plain.q_ins == with.q_ins);
        assert_eq!(plain.extra_fluxgates, with.extra_fluxgates);
        let i = &with.currents[0];
        for (p, w) in plain.scalars.iter().zip(&with.scalars) {
            let k = i.truth.k_nt_per_a(&p.truth.name);
            for j in 0..p.values_nt.len() {
                // The sum's rounding only: k I is a few nT beside 54 000 nT.
                let d = w.values_nt[j] - p.values_nt[j] - k * i.true_a[j];
                assert!(d.abs() < 1e-10, "{} sample {j}: {d}", p.truth.name);
            }
        }
        assert_eq!(with.scalars[0].values_nt, plain.scalars[0].values_nt);
        // The strobe is switched off and on during the box and flashes when on: at 10 Hz a
        // sample falls within 0.05 s of every other flash, 0.4 + 3 e^(−0.2) = 2.86 A at least.
        let box_a = &i.true_a[with.box_range.clone()];
        let top = box_a.iter().fold(0.0f64, |m, a| m.max(*a));
        let off = box_a.iter().filter(|a| **a == 0.0).count();
        assert!(off > 0 && top > 2.8, "off {off} samples, top {top} A");
        let xyz = with.to_text(SurveyFormat::GeosoftXyz);
        assert!(xyz.lines().nth(2).unwrap().ends_with("CUR_STRB"));
        assert_eq!(
            with.truth_json()["currents"][0]["k_nt_per_a"]["mag_5_uc"],
            -1.5
        );
    }

    #[test]
    fn the_text_has_every_column_on_every_row() {
        let sim = simulate_survey(&SurveyScenario::default());
        let xyz = sim.to_text(SurveyFormat::GeosoftXyz);
        let header = xyz.lines().nth(2).unwrap();
        assert!(
            header.starts_with('/') && header.contains("MSL-Z") && header.contains("UNCOMPMAG4")
        );
        let width = header.split_whitespace().count() - 1;
        assert!(xyz
            .lines()
            .skip(3)
            .all(|l| l.split_whitespace().count() == width));
        assert_eq!(xyz.lines().count(), 3 + sim.time_s.len());
        let csv = sim.to_text(SurveyFormat::Csv);
        assert!(csv.starts_with("line,tt,lat,lon,alt,ins_roll,ins_pitch,ins_yaw,flux_b_x"));
        assert_eq!(sim.truth_json()["scalars"][1]["name"], "mag_4_uc");
    }
}
