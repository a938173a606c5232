//! `magcomp`: the command-line interface to the crate.
//!
//! Subcommands: `simulate` (a synthetic log with known truth), `fit` (estimate `A_sm` and `H_p`
//! from a log and write the report), `apply` (compensate a log with a saved model), `igrf` (the
//! reference field at a place and time), `inspect` (what a log contains) and `export` (a report as
//! firmware parameters). Every error ends the
//! program with a non-zero exit code and one line on stderr.

mod export_cmd;
mod igrf_cmd;
mod read_cmd;
mod summary;
mod survey_summary;

use clap::{Parser, Subcommand};
use magcomp::error::{Error, ErrorKind, Result};
use magcomp::pipeline::{self, FitRequest, FitSettings, SimulateRequest};
use std::io::Write as _;
use std::path::PathBuf;

#[derive(Parser)]
#[command(
    name = "magcomp",
    version,
    about = "Vector compensation of vehicle magnetic interference (Zhang, Pang & Wan 2016)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Write a simulated log (canonical CSV) to stdout, with its truth as JSON.
    Simulate(SimulateArgs),
    /// Fit a compensation model to one or more logs of one vehicle and print a summary.
    Fit(FitArgs),
    /// Compensate a log with a saved model; writes CSV to stdout.
    Apply(ApplyArgs),
    /// Print the IGRF-14 field at a place and time.
    Igrf(igrf_cmd::IgrfArgs),
    /// List what a log contains and how it would be read.
    Inspect(read_cmd::InspectArgs),
    /// Write a fitted report as ArduPilot (.param) or PX4 (.params) parameters.
    Export(export_cmd::ExportArgs),
}

#[derive(clap::Args)]
struct SimulateArgs {
    /// random, paper, yaw_only, yaw_tilt, headings, or survey (an airborne survey: calibration
    /// box and lines with three scalar magnetometers, a fluxgate and an INS; see --survey-format).
    #[arg(long, default_value = "random")]
    trajectory: String,
    /// For --trajectory survey: xyz (Geosoft XYZ, SGL's names), csv or hdf5 (MagNav.jl's names;
    /// hdf5 writes binary, so redirect it to a file).
    #[arg(long, default_value = "xyz")]
    survey_format: String,
    /// For --trajectory survey: add the anti-collision strobe's current (column cur_strb /
    /// CUR_STRB, A) and its known interference on mag_4_uc and mag_5_uc (truth in --truth).
    #[arg(long)]
    survey_currents: bool,
    #[arg(long, default_value_t = 1000)]
    samples: usize,
    #[arg(long, default_value_t = 1)]
    seed: u64,
    #[arg(long)]
    rate_hz: Option<f64>,
    /// Magnetometer noise per axis, nT (default 5).
    #[arg(long)]
    mag_noise_nt: Option<f64>,
    /// Attitude noise per axis, degrees (default 0.01).
    #[arg(long)]
    attitude_noise_deg: Option<f64>,
    /// Tilt amplitude of yaw_tilt and headings, degrees (default 10).
    #[arg(long)]
    tilt_deg: Option<f64>,
    /// Soft-iron matrix A_s as nine numbers, row-major: a11,a12,a13,a21,…,a33.
    #[arg(long, value_parser = parse_numbers::<9>, allow_hyphen_values = true)]
    a_s: Option<Numbers>,
    /// Misalignment α0,β0,γ0 of the paper's eq. 2, degrees.
    #[arg(long, value_parser = parse_numbers::<3>, allow_hyphen_values = true)]
    misalignment_deg: Option<Numbers>,
    /// Hard iron x,y,z, nT.
    #[arg(long, value_parser = parse_numbers::<3>, allow_hyphen_values = true)]
    h_p_nt: Option<Numbers>,
    /// Reference field E,N,U, nT (default: IGRF-14 at Changsha, 2015.0).
    #[arg(long, value_parser = parse_numbers::<3>, allow_hyphen_values = true)]
    reference_enu: Option<Numbers>,
    /// Attitude columns: paper (alpha/beta/gamma, ENU reference), aerospace or quaternion.
    #[arg(long, default_value = "paper")]
    convention: String,
    /// Leave out the per-sample reference columns.
    #[arg(long)]
    no_reference_columns: bool,
    /// Write the truth (A_sm, H_p, A_s, angles, reference, scenario) to this JSON file.
    #[arg(long)]
    truth: Option<PathBuf>,
    /// The magnetometer sees the attitude this many seconds later.
    #[arg(long, allow_hyphen_values = true)]
    time_lag_s: Option<f64>,
    /// Battery-current interference x,y,z, nT per A (adds a battery_current_a column).
    #[arg(long, value_parser = parse_numbers::<3>, allow_hyphen_values = true)]
    current_k_nt_per_a: Option<Numbers>,
    /// Fraction of samples with a spike (0–1).
    #[arg(long)]
    spike_fraction: Option<f64>,
    /// Size of the spikes, nT.
    #[arg(long)]
    spike_nt: Option<f64>,
    /// A crash START,DURATION in seconds: the vehicle tumbles while the attitude freezes.
    #[arg(long, value_parser = parse_numbers::<2>)]
    crash_s: Option<Numbers>,
}

#[derive(clap::Args)]
struct FitArgs {
    /// The logs: .csv/.txt/.tsv, .ulg or .bin. Several logs of one vehicle share one model,
    /// each with its own reference and lag.
    #[arg(required = true)]
    files: Vec<PathBuf>,
    #[command(flatten)]
    read: read_cmd::ReadArgs,
    #[command(flatten)]
    reference: igrf_cmd::ReferenceArgs,
    /// Attitude noise assumed when judging excitation, degrees (default 0.1).
    #[arg(long)]
    attitude_sigma_deg: Option<f64>,
    /// auto (the data choose), offsets, scale, symmetric or full.
    #[arg(long, default_value = "auto")]
    model: String,
    /// An interference regressor (battery_current_a, throttle, or any regressor the log carries;
    /// repeatable), or `none`. Default: battery current and throttle when present.
    #[arg(long = "regressor")]
    regressors: Vec<String>,
    /// The attitude is taken at t + lag: auto (estimated within ±0.5 s, and compared with 0),
    /// or a fixed number of seconds (0 turns it off).
    #[arg(long, default_value = "auto", allow_hyphen_values = true)]
    time_lag: String,
    /// Turn the reference about the down axis: off, auto (offered as a candidate), or degrees.
    #[arg(long, default_value = "off", allow_hyphen_values = true)]
    reference_yaw: String,
    /// Plain least squares: no robust weights, nothing excluded.
    #[arg(long)]
    no_robust: bool,
    /// Print where the time went (reading, parsing and reference, estimator, scoring pass) to
    /// standard error.
    #[arg(long)]
    timings: bool,
    /// Write the report JSON here.
    #[arg(long)]
    out: Option<PathBuf>,
    #[command(flatten)]
    survey: survey_summary::SurveyArgs,
}

#[derive(clap::Args)]
struct ApplyArgs {
    /// A report written by `magcomp fit --out` (or JSON with a_sm and h_p).
    #[arg(long)]
    model: PathBuf,
    /// The log to compensate.
    file: PathBuf,
    /// For a Geosoft XYZ log: also write the compensated data in the input's own layout (its
    /// header lines, `Line` records, column order and number formats, the added columns at the
    /// end of each row) to this file. The CSV still goes to standard output.
    #[arg(long)]
    xyz_out: Option<PathBuf>,
    #[command(flatten)]
    read: read_cmd::ReadArgs,
    #[command(flatten)]
    reference: igrf_cmd::ReferenceArgs,
}

/// A comma-separated list of numbers given on the command line (a newtype, so clap treats the
/// list as one value rather than as repeated values).
#[derive(Clone, Debug)]
struct Numbers(Vec<f64>);

/// Parses exactly `N` comma-separated numbers.
fn parse_numbers<const N: usize>(s: &str) -> std::result::Result<Numbers, String> {
    let values: std::result::Result<Vec<f64>, _> =
        s.split(',').map(|v| v.trim().parse::<f64>()).collect();
    match values {
        Ok(v) if v.len() == N && v.iter().all(|x| x.is_finite()) => Ok(Numbers(v)),
        Ok(v) => Err(format!(
            "expected {N} comma-separated numbers, got {}",
            v.len()
        )),
        Err(e) => Err(format!("'{s}' is not a list of {N} numbers: {e}")),
    }
}

fn read_file(path: &PathBuf) -> Result<Vec<u8>> {
    std::fs::read(path).map_err(|e| {
        Error::new(
            ErrorKind::Io,
            format!("cannot read {}: {e}", path.display()),
        )
    })
}

fn write_file(path: &PathBuf, text: &str) -> Result<()> {
    std::fs::write(path, text).map_err(|e| {
        Error::new(
            ErrorKind::Io,
            format!("cannot write {}: {e}", path.display()),
        )
    })
}

fn write_stdout(text: &str) -> Result<()> {
    write_stdout_bytes(text.as_bytes())
}

fn write_stdout_bytes(bytes: &[u8]) -> Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(bytes).and_then(|_| out.flush()) {
        // A reader that stops early (`magcomp apply … | head`) is not an error.
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        other => {
            other.map_err(|e| Error::new(ErrorKind::Io, format!("cannot write to stdout: {e}")))
        }
    }
}

fn file_name(path: &std::path::Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

fn json<T: serde::Serialize>(value: &T) -> Result<String> {
    serde_json::to_string_pretty(value)
        .map_err(|e| Error::invalid(format!("cannot write JSON: {e}")))
}

fn simulate(a: &SimulateArgs) -> Result<()> {
    if a.trajectory == "survey" {
        return simulate_survey(a);
    }
    let m3 = |v: &Numbers| [v.0[0], v.0[1], v.0[2]];
    let req = SimulateRequest {
        trajectory: Some(a.trajectory.clone()),
        samples: Some(a.samples),
        seed: Some(a.seed),
        rate_hz: a.rate_hz,
        mag_noise_nt: a.mag_noise_nt,
        attitude_noise_deg: a.attitude_noise_deg,
        tilt_deg: a.tilt_deg,
        a_s: a
            .a_s
            .as_ref()
            .map(|Numbers(v)| [[v[0], v[1], v[2]], [v[3], v[4], v[5]], [v[6], v[7], v[8]]]),
        misalignment_deg: a.misalignment_deg.as_ref().map(m3),
        h_p_nt: a.h_p_nt.as_ref().map(m3),
        reference_enu_nt: a.reference_enu.as_ref().map(m3),
        convention: Some(a.convention.clone()),
        reference_columns: Some(!a.no_reference_columns),
        time_lag_s: a.time_lag_s,
        current_k_nt_per_a: a.current_k_nt_per_a.as_ref().map(m3),
        spike_fraction: a.spike_fraction,
        spike_nt: a.spike_nt,
        crash_s: a.crash_s.as_ref().map(|Numbers(v)| [v[0], v[1]]),
    };
    let sim = pipeline::simulate(&req)?;
    if let Some(path) = &a.truth {
        write_file(path, &json(&sim.truth)?)?;
    }
    write_stdout(&sim.csv)
}

/// `magcomp simulate --trajectory survey`: the simulated survey flight and its truth.
fn simulate_survey(a: &SimulateArgs) -> Result<()> {
    use magcomp::simulate_survey::{simulate_survey, CurrentTruth, SurveyFormat, SurveyScenario};
    let format = match a.survey_format.as_str() {
        "xyz" => Some(SurveyFormat::GeosoftXyz),
        "csv" => Some(SurveyFormat::Csv),
        "hdf5" | "h5" => None,
        other => {
            return Err(Error::invalid(format!(
                "unknown --survey-format '{other}'; choose xyz, csv or hdf5"
            )))
        }
    };
    let sim = simulate_survey(&SurveyScenario {
        seed: a.seed,
        currents: match a.survey_currents {
            true => vec![CurrentTruth::strobe()],
            false => Vec::new(),
        },
        ..SurveyScenario::default()
    });
    if let Some(path) = &a.truth {
        write_file(path, &json(&sim.truth_json())?)?;
    }
    match format {
        Some(format) => write_stdout(&sim.to_text(format)),
        None => write_stdout_bytes(&sim.to_hdf5()?),
    }
}

/// `magcomp fit --scalar …`: the vector fit of each fluxgate it can run and the Tolles–Lawson
/// fit of each scalar, in one report.
fn fit_survey(
    a: &FitArgs,
    req: &FitRequest,
    survey: &magcomp::pipeline::survey::SurveyRequest,
) -> Result<()> {
    let [path] = &a.files[..] else {
        return Err(Error::invalid(
            "a survey fit (--scalar) takes one file; fit each flight on its own",
        ));
    };
    let bytes = read_file(path)?;
    let outcome = magcomp::pipeline::survey::fit_survey(
        &bytes,
        &file_name(path),
        req,
        survey,
        &mut |_, _| {},
    )?;
    if let Some(out) = &a.out {
        write_file(out, &json(&outcome.report_json()?)?)?;
    }
    let mut text = String::new();
    if let Some(v) = &outcome.vector {
        text.push_str(&summary::summary(&v.report));
    }
    let skipped = outcome.tl_only.as_ref().map(|r| r.vector_fit.as_str());
    text.push_str(&survey_summary::summary(outcome.tolles_lawson(), skipped));
    write_stdout(&text)
}

fn fit(a: &FitArgs) -> Result<()> {
    let clock = std::time::Instant::now();
    let req = FitRequest {
        read: a.read.to_options()?,
        reference: a.reference.to_spec()?,
        fit: FitSettings {
            attitude_sigma_deg: a.attitude_sigma_deg,
            model: Some(a.model.clone()),
            regressors: (!a.regressors.is_empty()).then(|| a.regressors.clone()),
            time_lag: Some(a.time_lag.clone()),
            reference_yaw: Some(a.reference_yaw.clone()),
            robust: Some(!a.no_robust),
        },
        plot_buckets: Some(16),
        inputs: Vec::new(),
    };
    if let Some(survey) = a.survey.request()? {
        return fit_survey(a, &req, &survey);
    }
    // Each file is parsed as it is read (delimited text in chunks, never held whole), so the
    // peak memory is about that of the parsed logs.
    let mut loaded = Vec::with_capacity(a.files.len());
    for path in &a.files {
        let file = std::fs::File::open(path).map_err(|e| {
            Error::new(
                ErrorKind::Io,
                format!("cannot read {}: {e}", path.display()),
            )
        })?;
        loaded.push(pipeline::compasses::load_compasses_from(
            file,
            &file_name(path),
            &req,
        )?);
    }
    let read_s = clock.elapsed().as_secs_f64();
    // Stage boundaries from the pipeline's progress: the estimator reports up to 0.8 of the
    // fitting stage, the scoring pass the rest.
    let (mut fitting_s, mut scoring_s) = (None, None);
    let mut outcome = pipeline::compasses::fit_compasses(loaded, &req, &mut |stage, f| {
        let now = clock.elapsed().as_secs_f64();
        if stage == "fitting" {
            fitting_s.get_or_insert(now);
            if f >= pipeline::SCORING_PROGRESS {
                scoring_s.get_or_insert(now);
            }
        }
    })?;
    let fitted_s = clock.elapsed().as_secs_f64();
    // The report remembers where each log was read, so that `magcomp export` can measure the
    // file on it wherever the report is kept.
    for (input, path) in outcome.report.inputs.iter_mut().zip(&a.files) {
        input.path = std::fs::canonicalize(path)
            .ok()
            .map(|p| p.display().to_string());
    }
    if let Some(path) = &a.out {
        write_file(path, &json(&outcome.report)?)?;
    }
    write_stdout(&summary::summary(&outcome.report))?;
    if a.timings {
        let fitting = fitting_s.unwrap_or(fitted_s);
        let scoring = scoring_s.unwrap_or(fitted_s);
        let ms = |a: f64, b: f64| 1e3 * (b - a).max(0.0);
        eprintln!(
            "magcomp: timings: read, parse and reference {:.0} ms, estimator {:.0} ms, scoring pass {:.0} ms, report and summary {:.0} ms; total {:.0} ms ({} threads)",
            1e3 * read_s,
            ms(fitting.max(read_s), scoring),
            ms(scoring, fitted_s),
            ms(fitted_s, clock.elapsed().as_secs_f64()),
            1e3 * clock.elapsed().as_secs_f64(),
            magcomp::parallel::threads()
        );
    }
    Ok(())
}

fn apply(a: &ApplyArgs) -> Result<()> {
    let model = String::from_utf8(read_file(&a.model)?)
        .map_err(|_| Error::invalid(format!("{} is not a text (JSON) file", a.model.display())))?;
    let bytes = read_file(&a.file)?;
    let req = FitRequest {
        read: a.read.to_options()?,
        reference: a.reference.to_spec()?,
        ..FitRequest::default()
    };
    let outcome =
        if magcomp::pipeline::survey::entries_from_json(&model).is_ok_and(|e| !e.is_empty()) {
            magcomp::pipeline::survey::apply_survey(&bytes, &file_name(&a.file), &model, &req)?
        } else {
            pipeline::apply_bytes(&bytes, &file_name(&a.file), &model, &req)?
        };
    for w in &outcome.warnings {
        eprintln!("magcomp: warning: {w}");
    }
    if let Some(m) = &outcome.metrics {
        eprintln!(
            "magcomp: vector RMS error {:.1} nT before, {:.2} nT after; magnitude RMS {:.1} nT before, {:.2} nT after",
            m.before.vector_rms, m.after.vector_rms, m.before.magnitude.rms, m.after.magnitude.rms
        );
    }
    if let Some(path) = &a.xyz_out {
        let xyz = outcome.xyz.as_deref().ok_or_else(|| {
            Error::invalid(format!(
                "--xyz-out {}: {} is not Geosoft XYZ (a `/` line naming the columns, \
                 whitespace-separated values); leave out --xyz-out and use the CSV",
                path.display(),
                a.file.display()
            ))
        })?;
        write_file(path, xyz)?;
    }
    write_stdout(&outcome.csv)
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Simulate(a) => simulate(&a),
        Command::Fit(a) => fit(&a),
        Command::Apply(a) => apply(&a),
        Command::Igrf(a) => igrf_cmd::run(&a),
        Command::Inspect(a) => read_cmd::run_inspect(&a),
        Command::Export(a) => export_cmd::run(&a),
    }
}

fn main() {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        // Help and version go out as clap writes them; argument errors become one line.
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            // clap's message runs over several lines (the problem, the arguments, usage, a tip);
            // everything before the usage block is the problem.
            let text = e.to_string();
            let problem: Vec<&str> = text
                .lines()
                .take_while(|l| !l.starts_with("Usage:"))
                .map(str::trim)
                .filter(|l| !l.is_empty() && !l.starts_with("tip:"))
                .collect();
            let problem = problem.join(" ");
            let problem = problem.trim_start_matches("error: ");
            eprintln!("magcomp: error: {problem} (see `magcomp --help`)");
            std::process::exit(2);
        }
    };
    if let Err(e) = run(cli) {
        let line = e.message.replace('\n', " ");
        eprintln!("magcomp: error: {line}");
        std::process::exit(match e.kind {
            ErrorKind::Io => 3,
            _ => 1,
        });
    }
}
