//! Firmware emulation: a parameter file as one firmware version loads it and applies it to the
//! raw sensor stream. Every "flown" (the calibration the vehicle used) and every "loadable" (the
//! file a pilot would load) score is computed here, so that a file is judged by what the
//! firmware does with it, not by the assumptions that wrote it.
//!
//! ## Loading
//! A file is loaded on top of the vehicle's parameters (those of the log): a parameter the
//! firmware has takes the file's value, one it does not have is dropped (and listed), every
//! other keeps the vehicle's value or the firmware's default. Which parameters exist is the
//! log's own parameter list (the readers keep all of the firmware's compass parameters), else,
//! for the few parameters a report of an older magcomp kept, a table by version (ArduPilot:
//! `DIA`/`ODI` from 3.3, `SCALE` from 4.0; PX4: `COMP`, `CAL_MAG_COMP_TYP` from 1.11, `ODIAG`
//! from 1.12, as the logs' lists show);
//! an unknown version is taken as current.
//!
//! ## ArduPilot (`AP_Compass_Backend.cpp` `correct_field`; `x` the body-frame raw field after
//! `rotate_field`, nT; `k` throttle 0…1 for `COMPASS_MOTCT = 1`, battery current in A for 2)
//!
//! ```text
//! from 3.6:        H = D · s · (x + OFS) + MOT · k
//! 3.3 to 3.5:      H = D · (x + OFS + MOT · k)
//! no DIA/ODI:      H = x + OFS + MOT · k              (before 3.3, and the 2014 3.3-dev)
//! ```
//!
//! with `D` the symmetric matrix of `DIA`/`ODI` (an all-zero diagonal is reset to 1, except in
//! 4.3), `s = COMPASS_SCALE` only when `1/1.5 ≤ s ≤ 1.5` (else 1). A changed `COMPASS_ORIENTn` of
//! an external compass turns the raw field by `R_new R_oldᵀ` first. Per-motor compensation
//! (`COMPASS_PMOT_EN = 1`, compass 1) replaces `MOT · k` by `Σ PMOTi · (u_i · V)^EXP` from the
//! motors' outputs `rcou_c{N}_us` and the battery voltage `battery_voltage_v` ([`PerMotor`]); a
//! log without those columns gets none, and the flown row's label says so.
//!
//! ## PX4 (`Magnetometer.hpp` `Correct`; `m = R_oldᵀ x` the sensor-frame raw field)
//!
//! ```text
//! c = R · S · ((m + p · COMP) − OFF)
//! R = Euler(SENS_BOARD_X/Y/Z_OFF) · rot     (the level adjustment: internal magnetometers
//!                                             always, external ones from 1.12, where
//!                                             `Magnetometer::Correct` arrived)
//! ```
//!
//! `rot` is `SENS_BOARD_ROT` for an internal magnetometer (`CAL_MAGn_ROT = −1`), `CAL_MAGn_ROT`
//! for an external one (`100`: Euler `CAL_MAGn_ROLL/PITCH/YAW`). `S` symmetric (`XSCALE`…,
//! `XODIAG` = S₀₁, `YODIAG` = S₀₂, `ZODIAG` = S₁₂); up to 1.11 diagonal only. The 1.11 log in
//! `../shared/data/ulog` shows that its external magnetometer has no level adjustment: undone
//! without it, its raw field lies on the sensor's 150 nT grid, with it it does not. `p` is the throttle
//! (`CAL_MAG_COMP_TYP = 1`) or the battery current in kA (2); type 3 (battery 1) is not logged and
//! applied as none. From 1.13 the published field is `c − b` with `b` the online bias of
//! `mag_bias_estimator`, learned while disarmed and held in flight. The flown calibration
//! includes the `b` the reader recovered ([`Loaded::with_online_bias`]); a loaded file is
//! applied with `b = 0`, because PX4 learns the bias again after a calibration is saved and a
//! file whose offsets are the sensor's leaves it nothing to learn (said in [`Loaded::notes`]).
//! Where the reader could not recover `b` (no `sensor_mag` of the device), the raw field
//! undone from `vehicle_magnetometer` keeps `−S⁻¹ b` inside it: the flown calibration is
//! reproduced exactly, a loaded file is judged with that bias left in.

use std::collections::BTreeMap;

use super::orientation;
use super::RegressorKind;
use crate::log::{Firmware, Log};
use nalgebra::{Matrix3, Vector3};

const MILLIGAUSS_NT: f64 = 100.0;
const GAUSS_NT: f64 = 1e5;
/// ArduPilot applies `COMPASS_SCALE` only inside `[1/1.5, 1.5]` (`COMPASS_MIN/MAX_SCALE_FACTOR`).
pub const ARDUPILOT_SCALE_MAX: f64 = crate::log::dataflash::SCALE_MAX;

/// The vehicle a file is loaded on: firmware, version and the parameters in force.
#[derive(Debug, Clone, Copy)]
pub struct Vehicle<'a> {
    pub firmware: Firmware,
    /// `(major, minor)`, `None` when unknown (taken as current).
    pub version: Option<(u32, u32)>,
    /// The parameters the log was recorded with; their names say which exist.
    pub parameters: &'a BTreeMap<String, f64>,
}

impl Vehicle<'_> {
    /// Whether the parameters are the log's whole list of the firmware's compass parameters
    /// (the readers keep every `COMPASS_*`, `CAL_MAG*` and `SENS_BOARD_*`), rather than the few
    /// a report of an older magcomp kept: that list names parameters the old one never did
    /// (ArduPilot `COMPASS_MOT_*`, `COMPASS_LEARN`, `COMPASS_USE`; PX4 `SENS_BOARD_X_OFF`,
    /// `CAL_MAG_COMP_TYP`).
    fn lists_parameters(&self) -> bool {
        let markers: &[&str] = match self.firmware {
            Firmware::ArduPilot => &["COMPASS_MOT_", "COMPASS_LEARN", "COMPASS_USE"],
            Firmware::Px4 => &["SENS_BOARD_X_OFF", "CAL_MAG_COMP_TYP"],
        };
        self.parameters
            .keys()
            .any(|k| markers.iter().any(|m| k.starts_with(m)))
    }

    fn at_least(&self, v: (u32, u32)) -> bool {
        self.version.map(|have| have >= v).unwrap_or(true)
    }

    /// Whether the firmware has the parameter `name`: listed, or (without the whole list) in
    /// the version's table.
    pub fn has(&self, name: &str) -> bool {
        if self.parameters.contains_key(name) {
            return true;
        }
        if self.lists_parameters() {
            return false;
        }
        match self.firmware {
            Firmware::ArduPilot => {
                if name.starts_with("COMPASS_DIA") || name.starts_with("COMPASS_ODI") {
                    self.at_least((3, 3))
                } else if name.starts_with("COMPASS_SCALE") {
                    self.at_least((4, 0))
                } else {
                    true
                }
            }
            Firmware::Px4 => {
                if name.ends_with("ODIAG") {
                    self.at_least((1, 12))
                } else if name.ends_with("COMP") || name == "CAL_MAG_COMP_TYP" {
                    self.at_least((1, 11))
                } else {
                    true
                }
            }
        }
    }
}

/// What the firmware does per sample once the file is loaded.
#[derive(Debug, Clone, PartialEq)]
enum Correction {
    ArduPilot {
        ofs_nt: Vector3<f64>,
        /// The scale applied (1 when absent or out of range).
        scale: f64,
        /// `D`, `None` when the firmware has no matrix.
        matrix: Option<Matrix3<f64>>,
        mot_nt: Vector3<f64>,
        mot_before_matrix: bool,
    },
    Px4 {
        /// `R`: sensor → body.
        r: Matrix3<f64>,
        s: Matrix3<f64>,
        off_nt: Vector3<f64>,
        /// `COMP` in nT per unit of the log's regressor (per A, or per full throttle).
        comp_nt: Vector3<f64>,
        /// `b`, the online bias subtracted after the correction (PX4 ≥ 1.13), body frame.
        online_bias_nt: Vector3<f64>,
    },
}

/// ArduPilot's per-motor compensation (`Compass_PerMotor::compensate`, compass 1 only, when
/// `COMPASS_PMOT_EN = 1`): the motor offset, added where `COMPASS_MOT · k` would be, is
///
/// ```text
/// mot = Σ_{i=1..4} PMOTi · (u_i · V)^EXP,     u_i = (pwm_i − pwm_min) / (pwm_max − pwm_min)
/// ```
///
/// (`(scale_esc_to_unity(pwm) + 1) / 2`), a motor with `u_i ≤ 0` adding nothing, `V` the battery
/// voltage, `pwm_i` the last output of the channel whose `SERVOn_FUNCTION` is motor `i` (33…36),
/// `pwm_min/max` the ESC range (`MOT_PWM_MIN/MAX`, else `RC3_MIN/MAX`). Without all four motor
/// channels the firmware has no motor map and adds nothing.
#[derive(Debug, Clone, PartialEq)]
pub struct PerMotor {
    /// `COMPASS_PMOTi_X/Y/Z` in nT (milligauss × 100) per unit of scaled output.
    pub comp_nt: [Vector3<f64>; 4],
    /// `COMPASS_PMOT_EXP`.
    pub expo: f64,
    /// The output channel (1-based) of motors 1–4.
    pub channels: [usize; 4],
    pub pwm_min_us: f64,
    pub pwm_max_us: f64,
}

impl PerMotor {
    /// The motor offset for the motors' outputs (µs) and the battery voltage (V).
    pub fn offset_nt(&self, pwm_us: [f64; 4], voltage_v: f64) -> Vector3<f64> {
        let span = self.pwm_max_us - self.pwm_min_us;
        let mut sum = Vector3::zeros();
        for (c, pwm) in self.comp_nt.iter().zip(pwm_us) {
            let u = (pwm - self.pwm_min_us) / span;
            // NaN (no output logged) and a stopped motor add nothing.
            if u > 0.0 {
                sum += c * (u * voltage_v).powf(self.expo);
            }
        }
        sum
    }

    /// The log's regressor names of the four motor outputs and the voltage.
    fn inputs(&self) -> [String; 5] {
        let ch = |i: usize| format!("rcou_c{}_us", self.channels[i]);
        [ch(0), ch(1), ch(2), ch(3), "battery_voltage_v".into()]
    }
}

/// Compass 1's per-motor compensation from the loaded parameters, `None` when the motor map is
/// incomplete (a note says so).
fn per_motor(get: &dyn Fn(&str) -> f64, notes: &mut Vec<String>) -> Option<PerMotor> {
    let channel =
        |motor: usize| (1..=32).find(|n| get(&format!("SERVO{n}_FUNCTION")) == (32 + motor) as f64);
    let Some(channels) = (1..=4).map(channel).collect::<Option<Vec<usize>>>() else {
        notes.push("per-motor compensation (COMPASS_PMOT_EN = 1) has no motor map (SERVOn_FUNCTION 33–36 for all four motors), so, as the firmware, it adds nothing".into());
        return None;
    };
    let range = |a: &str, b: &str| Some(get(a)).filter(|v| *v > 0.0).unwrap_or(get(b));
    let (lo, hi) = (
        range("MOT_PWM_MIN", "RC3_MIN"),
        range("MOT_PWM_MAX", "RC3_MAX"),
    );
    let (lo, hi) = if hi > lo { (lo, hi) } else { (1000.0, 2000.0) };
    let comp_nt = [1, 2, 3, 4].map(|i| xyz(get, &format!("COMPASS_PMOT{i}_#")) * MILLIGAUSS_NT);
    let expo = get("COMPASS_PMOT_EXP");
    notes.push(format!(
        "per-motor compensation (COMPASS_PMOT_EN = 1) replaces COMPASS_MOT: Σ PMOTi · (u_i · V)^{expo} from the outputs of channels {channels:?} (ESC range {lo}–{hi} µs) and the battery voltage"
    ));
    Some(PerMotor {
        comp_nt,
        expo,
        channels: [channels[0], channels[1], channels[2], channels[3]],
        pwm_min_us: lo,
        pwm_max_us: hi,
    })
}

/// One compass's calibration as the firmware holds it after loading a file.
#[derive(Debug, Clone, PartialEq)]
pub struct Loaded {
    pub firmware: Firmware,
    /// `x_new = rotation · x`: the log's raw body field in the frame the loaded rotation gives.
    raw_rotation: Matrix3<f64>,
    correction: Correction,
    /// The regressor the firmware multiplies (`None`: no power compensation).
    pub regressor: Option<RegressorKind>,
    /// ArduPilot compass 1's per-motor compensation, which replaces `MOT · k`.
    pub per_motor: Option<PerMotor>,
    /// Parameters of the file the firmware does not have (dropped on loading).
    pub dropped: Vec<String>,
    /// What the firmware does that the file's face value does not say, in sentences.
    pub notes: Vec<String>,
}

/// The loaded value of `name`: the file's when the firmware has it, else the vehicle's, else
/// `default`.
fn value(vehicle: &Vehicle<'_>, file: &BTreeMap<String, f64>, name: &str, default: f64) -> f64 {
    file.get(name)
        .filter(|_| vehicle.has(name))
        .or_else(|| vehicle.parameters.get(name))
        .copied()
        .unwrap_or(default)
}

fn xyz(f: impl Fn(&str) -> f64, pattern: &str) -> Vector3<f64> {
    Vector3::new(
        f(&pattern.replace('#', "X")),
        f(&pattern.replace('#', "Y")),
        f(&pattern.replace('#', "Z")),
    )
}

/// Loads `file` onto `vehicle` for compass `index` (ArduPilot 0-based compass, PX4 calibration
/// slot `n` of `CAL_MAGn_`). With an empty `file` this is the calibration the vehicle flew with.
pub fn load(vehicle: &Vehicle<'_>, file: &BTreeMap<String, f64>, index: usize) -> Loaded {
    let dropped: Vec<String> = file.keys().filter(|n| !vehicle.has(n)).cloned().collect();
    let mut loaded = match vehicle.firmware {
        Firmware::ArduPilot => load_ardupilot(vehicle, file, index),
        Firmware::Px4 => load_px4(vehicle, file, index),
    };
    if !dropped.is_empty() {
        loaded.notes.push(format!(
            "{} {} has no {}: dropped on loading",
            match vehicle.firmware {
                Firmware::ArduPilot => "ArduPilot",
                Firmware::Px4 => "PX4",
            },
            vehicle
                .version
                .map(|(a, b)| format!("{a}.{b}"))
                .unwrap_or_else(|| "(version unknown)".into()),
            dropped.join(", ")
        ));
    }
    loaded.dropped = dropped;
    loaded
}

/// ArduPilot compass `k`'s rotation `v_body = R v_chip` from a parameter lookup (identity for
/// an internal compass from 3.3 on, whose axes follow `AHRS_ORIENTATION` alone; the drivers
/// before applied `COMPASS_ORIENT` to internal compasses too).
fn ardupilot_rotation(
    get: &dyn Fn(&str) -> f64,
    sfx: &str,
    k: usize,
    has_matrix: bool,
    notes: &mut Vec<String>,
) -> Matrix3<f64> {
    let ext_name = if k == 0 {
        "COMPASS_EXTERNAL".to_string()
    } else {
        format!("COMPASS_EXTERN{}", k + 1)
    };
    if get(&ext_name) == 0.0 && has_matrix {
        return Matrix3::identity();
    }
    let orient = get(&format!("COMPASS_ORIENT{sfx}")) as i64;
    let custom = |slot: &str| {
        orientation::from_euler_deg(
            get(&format!("{slot}ROLL")),
            get(&format!("{slot}PITCH")),
            get(&format!("{slot}YAW")),
        )
    };
    match orient {
        orientation::ARDUPILOT_CUSTOM_1 => custom("CUST_ROT1_"),
        orientation::ARDUPILOT_CUSTOM_2 => custom("CUST_ROT2_"),
        orientation::ARDUPILOT_CUSTOM_OLD => orientation::from_euler_deg(
            get("COMPASS_CUS_ROLL"),
            get("COMPASS_CUS_PIT"),
            get("COMPASS_CUS_YAW"),
        ),
        v => orientation::matrix(Firmware::ArduPilot, v).unwrap_or_else(|| {
            notes.push(format!(
                "COMPASS_ORIENT{sfx} = {v} is not a rotation ArduPilot defines: taken as none"
            ));
            Matrix3::identity()
        }),
    }
}

fn load_ardupilot(vehicle: &Vehicle<'_>, file: &BTreeMap<String, f64>, k: usize) -> Loaded {
    let sfx = super::ardupilot_suffix(k);
    let mut notes = Vec::new();
    let get = |n: &str| value(vehicle, file, n, 0.0);
    let get_vehicle = |n: &str| vehicle.parameters.get(n).copied().unwrap_or(0.0);
    let has_matrix = vehicle.has(&format!("COMPASS_DIA{sfx}_X"));
    let r_new = ardupilot_rotation(&get, &sfx, k, has_matrix, &mut notes);
    let r_old = ardupilot_rotation(&get_vehicle, &sfx, k, has_matrix, &mut Vec::new());
    let ofs_nt = xyz(get, &format!("COMPASS_OFS{sfx}_#")) * MILLIGAUSS_NT;
    let matrix = has_matrix.then(|| {
        let mut dia = xyz(|n| value(vehicle, file, n, 1.0), &format!("COMPASS_DIA{sfx}_#"));
        if dia == Vector3::zeros() {
            if vehicle.version == Some((4, 3)) {
                notes.push(format!(
                    "COMPASS_DIA{sfx} is all zero and ArduPilot 4.3 does not reset it to 1: the field is multiplied by the off-diagonals alone"
                ));
            } else {
                dia = Vector3::repeat(1.0);
            }
        }
        let odi = xyz(get, &format!("COMPASS_ODI{sfx}_#"));
        Matrix3::new(dia.x, odi.x, odi.y, odi.x, dia.y, odi.z, odi.y, odi.z, dia.z)
    });
    let scale_name = format!("COMPASS_SCALE{sfx}");
    let scale = if vehicle.has(&scale_name) {
        let s = get(&scale_name);
        if (1.0 / ARDUPILOT_SCALE_MAX..=ARDUPILOT_SCALE_MAX).contains(&s) {
            s
        } else {
            if s != 0.0 {
                notes.push(format!(
                    "{scale_name} = {s} lies outside 1/1.5…1.5, so the firmware applies no scale"
                ));
            }
            1.0
        }
    } else {
        1.0
    };
    let pmot = k == 0 && get("COMPASS_PMOT_EN") == 1.0;
    let per_motor = pmot.then(|| per_motor(&get, &mut notes)).flatten();
    let regressor = match (pmot, get("COMPASS_MOTCT") as i64) {
        (true, _) => None,
        (_, 1) => Some(RegressorKind::Throttle),
        (_, 2) => Some(RegressorKind::Current),
        _ => None,
    };
    let mot_nt = xyz(get, &format!("COMPASS_MOT{sfx}_#")) * MILLIGAUSS_NT;
    let mot_before_matrix = vehicle.version.map(|v| v < (3, 6)).unwrap_or(false);
    if matrix.is_some() && mot_before_matrix && (regressor.is_some() || per_motor.is_some()) {
        notes.push("ArduPilot before 3.6 adds COMPASS_MOT before the matrix".into());
    }
    Loaded {
        firmware: Firmware::ArduPilot,
        raw_rotation: r_new * r_old.transpose(),
        correction: Correction::ArduPilot {
            ofs_nt,
            scale,
            matrix,
            mot_nt,
            mot_before_matrix,
        },
        regressor,
        per_motor,
        dropped: Vec::new(),
        notes,
    }
}

/// PX4 slot `n`'s rotation `R` (sensor → body) from a parameter lookup.
fn px4_rotation(get: &dyn Fn(&str) -> Option<f64>, n: usize, level_external: bool) -> Matrix3<f64> {
    let p = |s: &str| get(&format!("CAL_MAG{n}_{s}"));
    let rot = p("ROT").unwrap_or(-1.0);
    let internal = rot < 0.0;
    let rot_matrix = if internal {
        orientation::matrix(Firmware::Px4, get("SENS_BOARD_ROT").unwrap_or(0.0) as i64)
    } else if rot as i64 == orientation::PX4_CUSTOM {
        Some(orientation::from_euler_deg(
            p("ROLL").unwrap_or(0.0),
            p("PITCH").unwrap_or(0.0),
            p("YAW").unwrap_or(0.0),
        ))
    } else {
        orientation::matrix(Firmware::Px4, rot as i64)
    }
    .unwrap_or_else(Matrix3::identity);
    if internal || level_external {
        level_adjustment(get) * rot_matrix
    } else {
        rot_matrix
    }
}

/// PX4's board level adjustment `Euler(SENS_BOARD_X_OFF, Y_OFF, Z_OFF)` (degrees, 3-2-1).
pub fn level_adjustment(get: &dyn Fn(&str) -> Option<f64>) -> Matrix3<f64> {
    let a = |n: &str| get(n).unwrap_or(0.0);
    orientation::from_euler_deg(
        a("SENS_BOARD_X_OFF"),
        a("SENS_BOARD_Y_OFF"),
        a("SENS_BOARD_Z_OFF"),
    )
}

fn load_px4(vehicle: &Vehicle<'_>, file: &BTreeMap<String, f64>, n: usize) -> Loaded {
    let mut notes = Vec::new();
    let pre = format!("CAL_MAG{n}_");
    let loaded_opt = |name: &str| {
        file.get(name)
            .filter(|_| vehicle.has(name))
            .or_else(|| vehicle.parameters.get(name))
            .copied()
    };
    let get = |name: &str| loaded_opt(name).unwrap_or(0.0);
    let level_external = vehicle.at_least((1, 12));
    let r_old = px4_rotation(&|s| vehicle.parameters.get(s).copied(), n, level_external);
    let r = px4_rotation(&loaded_opt, n, level_external);
    let diag = xyz(|s| value(vehicle, file, s, 1.0), &format!("{pre}#SCALE"));
    let od = if vehicle.has(&format!("{pre}XODIAG")) {
        Vector3::new(
            get(&format!("{pre}XODIAG")),
            get(&format!("{pre}YODIAG")),
            get(&format!("{pre}ZODIAG")),
        )
    } else {
        Vector3::zeros()
    };
    let s = Matrix3::new(diag.x, od.x, od.y, od.x, diag.y, od.z, od.y, od.z, diag.z);
    let off_nt = xyz(get, &format!("{pre}#OFF")) * GAUSS_NT;
    let comp_g = if vehicle.has(&format!("{pre}XCOMP")) {
        xyz(get, &format!("{pre}#COMP"))
    } else {
        Vector3::zeros()
    };
    let typ = if vehicle.has("CAL_MAG_COMP_TYP") {
        get("CAL_MAG_COMP_TYP") as i64
    } else {
        0
    };
    if !file.is_empty() && vehicle.at_least((1, 13)) {
        notes.push("PX4 1.13 and later learn the online bias again after a calibration is loaded (mag_bias_estimator, while disarmed): the file is applied without one".into());
    }
    let (regressor, comp_nt) = match typ {
        // Throttle: COMP in gauss per full throttle.
        1 => (Some(RegressorKind::Throttle), comp_g * GAUSS_NT),
        // Current: COMP in gauss per kA, the current in kA (`current_a · 0.001`).
        2 => (Some(RegressorKind::Current), comp_g * GAUSS_NT * 1e-3),
        3 => {
            notes.push("CAL_MAG_COMP_TYP = 3 uses battery 1's current, which the log does not give: applied as no power compensation".into());
            (None, Vector3::zeros())
        }
        _ => (None, Vector3::zeros()),
    };
    Loaded {
        firmware: Firmware::Px4,
        raw_rotation: r_old.transpose(),
        correction: Correction::Px4 {
            r,
            s,
            off_nt,
            comp_nt,
            online_bias_nt: Vector3::zeros(),
        },
        regressor,
        per_motor: None,
        dropped: Vec::new(),
        notes,
    }
}

impl Loaded {
    /// The corrected field of one raw body-frame sample `x` (the reader's raw field, nT) with
    /// the regressor's value `k` (ignored without power compensation).
    #[inline]
    pub fn apply(&self, x_body_nt: &Vector3<f64>, k: f64) -> Vector3<f64> {
        let k = if self.regressor.is_some() { k } else { 0.0 };
        let motor = match &self.correction {
            Correction::ArduPilot { mot_nt, .. } => mot_nt * k,
            Correction::Px4 { .. } => Vector3::zeros(),
        };
        self.apply_motor(x_body_nt, k, &motor)
    }

    /// [`Loaded::apply`] with ArduPilot's motor offset given (the per-motor compensation's,
    /// [`PerMotor::offset_nt`]) instead of `MOT · k`; PX4 uses `k` as in `apply`.
    #[inline]
    pub fn apply_motor(
        &self,
        x_body_nt: &Vector3<f64>,
        k: f64,
        motor_nt: &Vector3<f64>,
    ) -> Vector3<f64> {
        let x = self.raw_rotation * x_body_nt;
        let k = if self.regressor.is_some() { k } else { 0.0 };
        match &self.correction {
            Correction::ArduPilot {
                ofs_nt,
                scale,
                matrix,
                mot_before_matrix,
                ..
            } => {
                let v = (x + ofs_nt) * *scale;
                match matrix {
                    None => v + motor_nt,
                    Some(d) if *mot_before_matrix => d * (v + motor_nt),
                    Some(d) => d * v + motor_nt,
                }
            }
            Correction::Px4 {
                r,
                s,
                off_nt,
                comp_nt,
                online_bias_nt,
            } => r * (s * (x + comp_nt * k - off_nt)) - online_bias_nt,
        }
    }

    /// The same calibration with PX4's online bias `b` (body frame, nT) subtracted after the
    /// correction, as the vehicle flew from 1.13 on (`vehicle_magnetometer = Correct − b`);
    /// ArduPilot has none, and is returned unchanged.
    pub fn with_online_bias(mut self, b_nt: Vector3<f64>) -> Loaded {
        if let Correction::Px4 { online_bias_nt, .. } = &mut self.correction {
            *online_bias_nt = b_nt;
        }
        self
    }

    /// The log's column of the regressor the firmware multiplies, when it has one.
    pub fn regressor_values<'a>(&self, log: &'a Log) -> Option<&'a [f64]> {
        let kind = self.regressor?;
        log.regressors
            .iter()
            .find(|r| r.name == kind.name() && r.values.len() == log.len())
            .map(|r| r.values.as_slice())
    }
}

/// A loaded calibration with the log's regressor column, to apply sample by sample.
pub struct Bound<'a> {
    pub loaded: Loaded,
    values: Option<&'a [f64]>,
    /// The per-motor compensation's columns: motors 1–4's outputs, the battery voltage.
    motors: Option<[&'a [f64]; 5]>,
}

impl<'a> Bound<'a> {
    pub fn new(loaded: Loaded, log: &'a Log) -> Bound<'a> {
        let values = loaded.regressor_values(log);
        let column = |name: &str| {
            log.regressors
                .iter()
                .find(|r| r.name == name && r.values.len() == log.len())
                .map(|r| r.values.as_slice())
        };
        let motors = loaded.per_motor.as_ref().and_then(|p| {
            let [a, b, c, d, v] = p.inputs().map(|n| column(&n));
            Some([a?, b?, c?, d?, v?])
        });
        Bound {
            loaded,
            values,
            motors,
        }
    }

    /// Whether the firmware's power compensation has its regressor in the log (per-motor
    /// compensation: the four motor outputs and the battery voltage).
    pub fn regressor_missing(&self) -> bool {
        (self.loaded.regressor.is_some() && self.values.is_none())
            || (self.loaded.per_motor.is_some() && self.motors.is_none())
    }

    /// The corrected field of the log's raw sample `k`.
    #[inline]
    pub fn apply(&self, k: usize, raw_nt: &Vector3<f64>) -> Vector3<f64> {
        let r = self.values.map(|v| v[k]).unwrap_or(0.0);
        match (&self.loaded.per_motor, &self.motors) {
            (Some(p), Some(m)) => {
                let motor = p.offset_nt([m[0][k], m[1][k], m[2][k], m[3][k]], m[4][k]);
                self.loaded.apply_motor(raw_nt, r, &motor)
            }
            _ => self.loaded.apply(raw_nt, r),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn map(pairs: &[(&str, f64)]) -> BTreeMap<String, f64> {
        pairs.iter().map(|(n, v)| (n.to_string(), *v)).collect()
    }

    #[test]
    fn a_parameter_the_log_does_not_list_is_dropped() {
        let vehicle_params = map(&[("COMPASS_OFS_X", 10.0), ("COMPASS_MOT_X", 0.0)]);
        let v = Vehicle {
            firmware: Firmware::ArduPilot,
            version: Some((3, 3)),
            parameters: &vehicle_params,
        };
        let file = map(&[("COMPASS_OFS_X", 20.0), ("COMPASS_DIA_X", 1.5)]);
        let l = load(&v, &file, 0);
        assert_eq!(l.dropped, vec!["COMPASS_DIA_X".to_string()]);
        let x = Vector3::new(1000.0, 0.0, 0.0);
        assert_eq!(l.apply(&x, 0.0), Vector3::new(3000.0, 0.0, 0.0));
    }

    #[test]
    fn the_online_bias_is_subtracted_after_the_px4_correction_only() {
        let p = map(&[
            ("CAL_MAG0_ID", 1.0),
            ("CAL_MAG0_ROT", -1.0),
            ("CAL_MAG0_XOFF", 0.1),
            ("CAL_MAG0_YOFF", 0.0),
            ("CAL_MAG0_ZOFF", 0.0),
            ("CAL_MAG0_XSCALE", 2.0),
            ("SENS_BOARD_X_OFF", 0.0),
        ]);
        let v = Vehicle {
            firmware: Firmware::Px4,
            version: Some((1, 14)),
            parameters: &p,
        };
        let b = Vector3::new(100.0, -200.0, 300.0);
        let x = Vector3::new(30000.0, 0.0, 0.0);
        // Correct(x) = 2 · (30000 − 10000) on x, then − b.
        let flown = load(&v, &BTreeMap::new(), 0).with_online_bias(b);
        assert_eq!(
            flown.apply(&x, 0.0),
            Vector3::new(40000.0 - 100.0, 200.0, -300.0)
        );
        let file = map(&[("CAL_MAG0_XOFF", 0.2)]);
        let loaded = load(&v, &file, 0);
        assert_eq!(loaded.apply(&x, 0.0), Vector3::new(20000.0, 0.0, 0.0));
        assert!(loaded.notes.iter().any(|n| n.contains("online bias")));
        let ap = map(&[("COMPASS_OFS_X", 10.0), ("COMPASS_MOT_X", 0.0)]);
        let a = Vehicle {
            firmware: Firmware::ArduPilot,
            version: Some((4, 3)),
            parameters: &ap,
        };
        let l = load(&a, &BTreeMap::new(), 0);
        assert_eq!(l.clone().with_online_bias(b), l);
    }
}
