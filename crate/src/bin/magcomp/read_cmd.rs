//! The reader flags shared by `fit`, `apply` and `inspect`, and the `inspect` command.
//!
//! [`ReadArgs`] is flattened into each subcommand that reads a log; [`ReadArgs::to_options`]
//! turns it into the crate's [`ReadOptions`]. [`run_inspect`] prints what a file contains and how
//! it would be read, as text or (with `--json`) as the [`Inspection`] JSON.

use std::path::PathBuf;

use magcomp::error::{Error, ErrorKind, Result};
use magcomp::log::{
    self, AngleUnit, Convention, Format, Inspection, MagUnit, QuatOrder, ReadOptions, TimeUnit,
};

/// Flags that override the readers' guesses.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct ReadArgs {
    /// File format: csv (any delimited text), ulg, bin or h5. Guessed from the content and name.
    #[arg(long, value_name = "csv|ulg|bin")]
    pub format: Option<String>,
    /// Delimited text: the field separator: ',', ';', '|', 'tab' or 'space' (runs of whitespace).
    #[arg(long)]
    pub delimiter: Option<String>,
    /// Delimited text: the first non-comment line is a header.
    #[arg(long, conflicts_with = "no_header")]
    pub header: bool,
    /// Delimited text: there is no header line.
    #[arg(long)]
    pub no_header: bool,
    /// Map a role to a column, e.g. --map mag_x=Bx --map yaw='#7'; repeatable. Roles: time,
    /// time_utc, mag_x/y/z, alpha/beta/gamma, roll/pitch/yaw, qw/qx/qy/qz, ref_n/e/d, ref_e/n/u,
    /// lat, lon, height, current, throttle, year, doy, date. COLUMN is a header name, #N
    /// (1-based) or none.
    #[arg(long = "map", value_name = "ROLE=COLUMN")]
    pub map: Vec<String>,
    /// Magnetometer unit in the file: nt, ut, mg, g or t (guessed from the median |B|).
    #[arg(long)]
    pub mag_unit: Option<String>,
    /// Euler angle unit in the file: deg or rad (guessed from names and ranges).
    #[arg(long)]
    pub angle_unit: Option<String>,
    /// Unit of a numeric time column: s, ms, us, ns or unix.
    #[arg(long)]
    pub time_unit: Option<String>,
    /// Delimited text: unit of the latitude and longitude columns, deg or rad (from the names,
    /// else radians when every value lies within ±π/2 and ±π).
    #[arg(long)]
    pub position_unit: Option<String>,
    /// Attitude convention of delimited text: paper (alpha/beta/gamma, ENU), aerospace
    /// (roll/pitch/yaw, NED, FRD) or quaternion (body → NED).
    #[arg(long, value_name = "paper|aerospace|quaternion")]
    pub convention: Option<String>,
    /// Quaternion component order when the names do not say: wxyz or xyzw.
    #[arg(long)]
    pub quat_order: Option<String>,
    /// The magnetometer, e.g. vehicle_magnetometer, sensor_mag:1, MAG2, MAG:1, or 1; in delimited
    /// text with several triples the stem (FLUXB) or the 0-based number (`inspect` lists them).
    /// `fit`: `all` fits every magnetometer, each with its own model and verdict (the default
    /// for binary logs); `export`: the compasses of such a report to write (`MAG,MAG:1`).
    #[arg(long)]
    pub mag_instance: Option<String>,
    /// Binary logs: the attitude estimate, e.g. vehicle_attitude, ATT, AHR2, NKQ1, XKQ.
    #[arg(long)]
    pub attitude_source: Option<String>,
    /// Keep only samples with T0 <= t <= T1 (seconds on the log's clock), e.g. --window 30,90.
    #[arg(long, value_name = "T0,T1", allow_hyphen_values = true)]
    pub window: Option<String>,
    /// The longest attitude gap interpolation may bridge, seconds (default 0.5 or 10 intervals).
    #[arg(long)]
    pub max_gap_s: Option<f64>,
    /// The field intensity expected at the site, nT, for the magnetometer unit guess only.
    #[arg(long)]
    pub expected_intensity_nt: Option<f64>,
    /// Binary logs: keep the onboard calibration instead of undoing it.
    #[arg(long)]
    pub keep_onboard_calibration: bool,
}

fn bad(flag: &str, value: &str, allowed: &str) -> Error {
    Error::invalid(format!(
        "--{flag} {value}: not understood; use one of {allowed}"
    ))
}

impl ReadArgs {
    /// The crate's options for these flags.
    pub fn to_options(&self) -> Result<ReadOptions> {
        let mut o = ReadOptions::default();
        if let Some(f) = &self.format {
            o.format = Some(match f.to_ascii_lowercase().as_str() {
                "csv" | "txt" | "tsv" | "text" | "delimited" => Format::Delimited,
                "ulg" | "ulog" | "px4" => Format::Ulog,
                "bin" | "dataflash" | "ardupilot" => Format::Dataflash,
                "h5" | "hdf5" => Format::Hdf5,
                _ => return Err(bad("format", f, "csv, ulg, bin, h5")),
            });
        }
        if let Some(d) = &self.delimiter {
            o.delimiter = Some(match d.as_str() {
                "tab" | "\\t" | "\t" => '\t',
                "space" | "whitespace" | " " => ' ',
                "comma" => ',',
                "semicolon" => ';',
                "pipe" => '|',
                s if s.chars().count() == 1 => s.chars().next().unwrap_or(','),
                _ => return Err(bad("delimiter", d, "',', ';', '|', tab, space")),
            });
        }
        if self.header {
            o.header = Some(true);
        }
        if self.no_header {
            o.header = Some(false);
        }
        for m in &self.map {
            let (role, col) = m.split_once('=').ok_or_else(|| {
                Error::invalid(format!("--map {m}: write ROLE=COLUMN, e.g. --map mag_x=Bx"))
            })?;
            o.columns
                .insert(role.trim().to_string(), col.trim().to_string());
        }
        if let Some(u) = &self.mag_unit {
            o.mag_unit =
                Some(MagUnit::parse(u).ok_or_else(|| bad("mag-unit", u, "nt, ut, mg, g, t"))?);
        }
        if let Some(u) = &self.angle_unit {
            o.angle_unit =
                Some(AngleUnit::parse(u).ok_or_else(|| bad("angle-unit", u, "deg, rad"))?);
        }
        if let Some(u) = &self.position_unit {
            o.position_unit =
                Some(AngleUnit::parse(u).ok_or_else(|| bad("position-unit", u, "deg, rad"))?);
        }
        if let Some(u) = &self.time_unit {
            o.time_unit =
                Some(TimeUnit::parse(u).ok_or_else(|| bad("time-unit", u, "s, ms, us, ns, unix"))?);
        }
        if let Some(c) = &self.convention {
            o.convention = Some(match c.to_ascii_lowercase().as_str() {
                "paper" | "enu" => Convention::Paper,
                "aerospace" | "ned" | "euler" => Convention::Aerospace,
                "quaternion" | "quat" | "q" => Convention::Quaternion,
                _ => return Err(bad("convention", c, "paper, aerospace, quaternion")),
            });
        }
        if let Some(q) = &self.quat_order {
            o.quat_order = Some(match q.to_ascii_lowercase().as_str() {
                "wxyz" => QuatOrder::Wxyz,
                "xyzw" => QuatOrder::Xyzw,
                _ => return Err(bad("quat-order", q, "wxyz, xyzw")),
            });
        }
        o.mag_instance = self.mag_instance.clone();
        o.attitude_source = self.attitude_source.clone();
        if let Some(w) = &self.window {
            let parts: Vec<&str> = w.split(',').collect();
            let nums: Vec<f64> = parts
                .iter()
                .filter_map(|p| p.trim().parse::<f64>().ok())
                .collect();
            if parts.len() != 2 || nums.len() != 2 || !(nums[0] <= nums[1]) {
                return Err(Error::invalid(format!(
                    "--window {w}: write two times in seconds, T0,T1 with T0 <= T1, e.g. --window 30,90"
                )));
            }
            o.window_s = Some([nums[0], nums[1]]);
        }
        if let Some(g) = self.max_gap_s {
            if !(g > 0.0) {
                return Err(Error::invalid(format!(
                    "--max-gap-s {g}: give a positive number of seconds"
                )));
            }
            o.max_gap_s = Some(g);
        }
        o.reference_intensity_nt = self.expected_intensity_nt;
        o.keep_onboard_calibration = self.keep_onboard_calibration;
        Ok(o)
    }
}

/// `magcomp inspect FILE [--json]`.
#[derive(clap::Args, Debug, Clone)]
pub struct InspectArgs {
    /// The log: .csv/.txt/.tsv, .ulg or .bin.
    pub file: PathBuf,
    /// Print the inspection as JSON.
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub read: ReadArgs,
}

/// Run `magcomp inspect`.
pub fn run_inspect(args: &InspectArgs) -> Result<()> {
    let options = args.read.to_options()?;
    let bytes = std::fs::read(&args.file).map_err(|e| {
        Error::new(
            ErrorKind::Io,
            format!("cannot read {}: {e}", args.file.display()),
        )
    })?;
    let name = args
        .file
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| args.file.display().to_string());
    let parsed = magcomp::pipeline::inspect(&bytes, &name, &options)?;
    let text = if args.json {
        #[derive(serde::Serialize)]
        struct Out<'a> {
            inspection: &'a Inspection,
            warnings: &'a [magcomp::Warning],
        }
        serde_json::to_string_pretty(&Out {
            inspection: &parsed.value,
            warnings: &parsed.warnings,
        })
        .map_err(|e| Error::invalid(format!("cannot write JSON: {e}")))?
            + "\n"
    } else {
        render_text(&parsed.value, &parsed.warnings)
    };
    use std::io::Write as _;
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|_| out.flush())
        .map_err(|e| Error::new(ErrorKind::Io, format!("cannot write to stdout: {e}")))
}

fn opt(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "-".to_string(),
    }
}

/// The human-readable inspection.
pub fn render_text(ins: &Inspection, warnings: &[magcomp::Warning]) -> String {
    let mut s = String::new();
    let mut line = |t: String| {
        s.push_str(&t);
        s.push('\n');
    };
    line(format!(
        "{}: {}, {} bytes",
        ins.file_name,
        ins.format.name(),
        ins.size_bytes
    ));
    if let Some(span) = ins.time_span_s {
        line(format!(
            "time span {:.3} .. {:.3} s (duration {:.3} s)",
            span[0],
            span[1],
            span[1] - span[0]
        ));
    }
    if let Some(u) = &ins.utc_start {
        line(format!("UTC start {u}"));
    }
    if let Some(p) = &ins.position {
        line(format!(
            "position {:.6}°, {:.6}°, {:.1} m ({} fixes)",
            p.lat_deg, p.lon_deg, p.height_m, p.samples
        ));
    }
    if let Some(l) = &ins.layout {
        line(format!(
            "dialect: {} delimiter, {}, {} columns{}",
            l.dialect.delimiter.describe(),
            match l.dialect.header_line {
                Some(h) => format!("header on line {}", h + 1),
                None => "no header".into(),
            },
            l.columns.len(),
            if l.dialect.decimal_comma {
                ", decimal comma"
            } else {
                ""
            }
        ));
        line("mapping guess:".into());
        for a in &l.mapping.assignments {
            line(format!(
                "  {:<9} <- {:<24} confidence {:.2}  ({})",
                a.role.name(),
                a.column_name,
                a.confidence,
                a.reason
            ));
        }
        if let Some(c) = l.mapping.convention {
            line(format!("  attitude convention: {c:?}").to_lowercase());
        }
        if !l.mapping.unused_columns.is_empty() {
            line(format!(
                "  unused columns: {}",
                l.mapping.unused_columns.join(", ")
            ));
        }
    }
    if !ins.streams.is_empty() {
        line("streams:".into());
        for st in &ins.streams {
            let fields = if st.fields.len() > 12 {
                format!(
                    "{}, … ({} fields)",
                    st.fields[..12].join(", "),
                    st.fields.len()
                )
            } else {
                st.fields.join(", ")
            };
            line(format!(
                "  {:<28} {:>8} msgs  {:>8} Hz  {:>10} .. {:<10} s  [{}]",
                st.name,
                st.count,
                opt(st.rate_hz, 2),
                opt(st.first_s, 3),
                opt(st.last_s, 3),
                fields
            ));
        }
    }
    for (title, list) in [
        ("magnetometers", &ins.magnetometers),
        ("attitude sources", &ins.attitude_sources),
    ] {
        if list.is_empty() {
            continue;
        }
        line(format!("{title}:"));
        for src in list {
            line(format!(
                "  {} {:<24} {:>8} samples {:>8} Hz  {}",
                if src.selected { "*" } else { " " },
                src.id,
                src.samples,
                opt(src.rate_hz, 2),
                src.description
            ));
        }
    }
    if let Some(u) = &ins.units {
        line("units:".into());
        for (quantity, choice) in [
            ("magnetometer", &u.mag_unit),
            ("angles", &u.angle_unit),
            ("time", &u.time_unit),
            ("position", &u.position_unit),
        ] {
            let Some(c) = choice else { continue };
            let source = match c.source {
                log::units::UnitSource::Given => "given".to_string(),
                log::units::UnitSource::Named => "from the names".to_string(),
                log::units::UnitSource::Guessed => {
                    format!("guessed, confidence {:.2}", c.confidence)
                }
                log::units::UnitSource::Fixed => "fixed".to_string(),
            };
            line(format!(
                "  {quantity:<12} {:<8} {source} ({})",
                c.symbol, c.evidence
            ));
        }
    }
    if !ins.parameters.is_empty() {
        let p: Vec<String> = ins
            .parameters
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect();
        line(format!("calibration parameters: {}", p.join(", ")));
    }
    match (&ins.log, &ins.log_error) {
        (Some(l), _) => {
            line(format!(
                "a fit would use {} samples at {} Hz over {} s",
                l.samples,
                opt(l.rate_hz, 2),
                l.time_span_s
                    .map(|t| format!("{:.3}..{:.3}", t[0], t[1]))
                    .unwrap_or_else(|| "-".into())
            ));
            line(format!(
                "measured field in NED (attitude applied): median |B| {:.0} nT, inclination {:.1}°, \
                 declination {:.1}°, std N/E/D {:.0}/{:.0}/{:.0} nT",
                l.median_intensity_nt,
                l.median_inclination_deg,
                l.median_declination_deg,
                l.ned_std_nt[0],
                l.ned_std_nt[1],
                l.ned_std_nt[2]
            ));
            line(format!(
                "reference in file: {}; position: {}; UTC: {}{}",
                if l.has_reference { "yes" } else { "no" },
                if l.has_position { "yes" } else { "no" },
                if l.has_utc { "yes" } else { "no" },
                if l.regressors.is_empty() {
                    String::new()
                } else {
                    format!("; regressors: {}", l.regressors.join(", "))
                }
            ));
            line("how it was read:".into());
            for p in &l.provenance {
                line(format!("  - {p}"));
            }
        }
        (None, Some(e)) => line(format!("a fit could not read this file: {e}")),
        _ => {}
    }
    if let Some(c) = &ins.onboard_calibrated_log {
        line(format!(
            "with the onboard calibration kept: median |B| {:.0} nT, inclination {:.1}°, declination {:.1}°",
            c.median_intensity_nt, c.median_inclination_deg, c.median_declination_deg
        ));
    }
    if let Some(e) = &ins.igrf {
        line(format!(
            "IGRF-14 at {}: |B| {:.0} nT, inclination {:.1}°, declination {:.1}°",
            e.at, e.intensity_nt, e.inclination_deg, e.declination_deg
        ));
    }
    for n in &ins.notes {
        line(format!("NOTE: {n}"));
    }
    for w in warnings {
        line(format!("warning: {w}"));
    }
    s
}
