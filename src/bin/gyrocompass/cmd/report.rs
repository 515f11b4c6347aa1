//! `gyrocompass report`: a printable, self-contained HTML record of a measurement,
//! from its capture (replayed strictly, so the record is what the unit sent), or of
//! a survey, from its journal.

use std::path::PathBuf;

use clap::Args as ClapArgs;

use gyrocompass::report::{xml_escape as esc, Measurement};
use gyrocompass::sequencer::DwellTrace;
use gyrocompass::units::AngleUnit;

use crate::exit::*;
use crate::output::print_stdout;

/// Arguments of `gyrocompass report`.
#[derive(ClapArgs)]
pub struct Args {
    /// A capture of a measurement (`measure --record FILE`) or a survey journal.
    pub file: PathBuf,
    /// Write the HTML record here (one self-contained file that prints on A4).
    #[arg(long, value_name = "OUT.html")]
    pub html: PathBuf,
    /// Replace an existing --html file (never the input itself).
    #[arg(long)]
    pub force: bool,
}

/// Write the page at `--html`: a new file, or an existing one with `--force`,
/// never the input, a device written into and not replaced.
fn write_page(a: &Args, page: &str) -> anyhow::Result<()> {
    gyrocompass::files::write_output(
        &a.html,
        page.as_bytes(),
        a.force,
        &[("the report's input", &a.file)],
    )
    .map_err(|e| file_fail(Class::Output, "--html ", e))
}

/// Run it.
pub fn run(a: Args) -> anyhow::Result<()> {
    // Nothing is read or run before the page's path is known to take it.
    gyrocompass::files::check_output(&a.html, a.force, &[("the report's input", &a.file)])
        .map_err(|e| usage(format!("--html {e}")))?;
    // A capture starts with its magic line; anything else is read as a journal.
    // A pipe (`<(zcat run.capture.gz)`) can only be a capture: it is read once.
    use gyrocompass::files::{open, Accept};
    let mut input =
        open(&a.file, Accept::RegularOrPipe).map_err(|e| fail(Class::Capture, e.to_string()))?;
    let cap = if input.is_pipe() {
        gyrocompass::capture::Capture::read_input(&a.file, input).map_err(capture_err)?
    } else {
        let mut head = [0u8; 64];
        let n = std::io::Read::read(&mut input, &mut head)
            .map_err(|e| fail(Class::Capture, format!("{}: {e}", a.file.display())))?;
        if !head[..n].starts_with(gyrocompass::capture::MAGIC.as_bytes()) {
            return survey_record(&a);
        }
        drop(input);
        gyrocompass::capture::Capture::read(&a.file).map_err(capture_err)?
    };
    // The recorded measurement, against its capture (as `replay` does).
    let mut done = super::replay::recorded_measurement(&a.file, &cap)?;
    // The measurement's own start, not the replay's.
    if let Some(d) = cap.get("date") {
        done.m.started_utc = d.to_string();
    }
    let html = html(&done.m, &done.traces, &cap, &a.file)?;
    write_page(&a, &html)?;
    print_stdout(&format!(
        "{}: the record of {} {} at {}",
        a.html.display(),
        done.m.device.model,
        done.m.device.serial,
        done.m.started_utc
    ));
    Ok(())
}

/// The record of a survey, from its journal.
fn survey_record(a: &Args) -> anyhow::Result<()> {
    use gyrocompass::survey;
    let j =
        survey::read_journal(&a.file, false).map_err(|e| fail(Class::Capture, e.to_string()))?;
    if j.entries.is_empty() {
        return Err(usage(format!(
            "{}: neither a capture nor a survey journal with entries",
            a.file.display()
        )));
    }
    let st = survey::stats(&j.entries);
    let svg = gyrocompass::plot::survey_svg(&j.entries, &st).map_err(|e| fail(Class::Output, e))?;
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"/>\n");
    h.push_str(&format!("<title>Survey record: {}</title>\n", esc(&a.file.display().to_string())));
    h.push_str(STYLE);
    h.push_str("</head><body>\n<h1>Survey record</h1>\n");
    let sim = j.entries.iter().any(|e| e.measurement.device.simulated);
    h.push_str(&format!(
        "<p class=\"sub\">{} stations · {} measurements · {} failed{}</p>\n",
        st.len(),
        j.entries.len(),
        j.failures.len(),
        if sim { " · <b>SIMULATED UNIT</b>" } else { "" }
    ));
    h.push_str(&stations_table(&st));
    h.push_str(&lines_table(&st));
    h.push_str(&measurements_table(&j));
    h.push_str("<h2 class=\"newpage\">Plots</h2>\n<div class=\"plot\">\n");
    h.push_str(&svg);
    h.push_str("\n</div>\n<h2>Provenance</h2>\n<table>\n");
    h.push_str(&row(&["journal".into(), esc(&a.file.display().to_string())]));
    let mut programs: Vec<String> = j
        .entries
        .iter()
        .map(|e| match &e.measurement.program {
            p if p.name.is_empty() => {
                "(not recorded: a version before 0.1.0's program field)".to_string()
            }
            p => format!("{} {}", p.name, p.version),
        })
        .collect();
    programs.sort();
    programs.dedup();
    h.push_str(&row(&["measured by".into(), esc(&programs.join(", "))]));
    h.push_str(&row(&["lines not trusted".into(), j.bad_lines.len().to_string()]));
    close_page(&mut h);
    write_page(a, &h)?;
    print_stdout(&format!(
        "{}: the record of {} stations from {}",
        a.html.display(),
        st.len(),
        a.file.display()
    ));
    Ok(())
}

/// The survey record's stations: statistics, grid, instrument constant.
fn stations_table(st: &[gyrocompass::survey::StationStats]) -> String {
    let mut h = String::new();
    h.push_str("<h2>Stations</h2>\n<table><tr><th>station</th><th>n</th><th>true azimuth</th><th>s.e. (1σ)</th><th>grid azimuth</th><th>grid, convergence</th><th>E, N (m)</th><th>instrument constant</th></tr>\n");
    for s in st {
        let g = s.grid.as_ref();
        h.push_str(&row(&[
            esc(&s.station),
            format!(
                "{}{}",
                s.n,
                if s.outliers.is_empty() {
                    String::new()
                } else {
                    format!(" (outliers: {:?})", s.outliers)
                }
            ),
            format!("{:.4}°", s.mean_azimuth_deg),
            format!("{:.2}′", s.se_deg * 60.0),
            s.mean_grid_azimuth_deg.map_or("–".into(), |v| format!("{v:.4}°")),
            g.map_or("–".into(), |g| {
                format!("{} zone {}, {:+.5}°", g.grid.name(), g.zone, g.convergence_deg)
            }),
            g.map_or("–".into(), |g| format!("{:.3}, {:.3}", g.easting_m, g.northing_m)),
            s.instrument_constant_deg.map_or("–".into(), |c| format!("{:+.2}′", c * 60.0)),
        ]));
    }
    h.push_str("</table>\n");
    h
}

/// The lines between stations, where any were measured.
fn lines_table(st: &[gyrocompass::survey::StationStats]) -> String {
    let mut h = String::new();
    if st.iter().any(|s| !s.lines.is_empty()) {
        h.push_str("<h2>Lines</h2>\n<table><tr><th>from</th><th>to</th><th>true azimuth</th><th>grid azimuth</th><th>1σ</th></tr>\n");
        for s in st {
            for l in &s.lines {
                h.push_str(&row(&[
                    esc(&s.station),
                    esc(&l.to),
                    format!("{:.4}°", l.azimuth_deg),
                    l.grid_azimuth_deg.map_or("–".into(), |v| format!("{v:.4}°")),
                    format!("{:.2}′", l.sigma_deg * 60.0),
                ]));
            }
        }
        h.push_str("</table>\n");
    }
    h
}

/// Every measurement and every failure of the journal.
fn measurements_table(j: &gyrocompass::survey::Journal) -> String {
    let mut h = String::new();
    h.push_str("<h2>Measurements</h2>\n<table><tr><th>station</th><th>repeat</th><th>started</th><th>azimuth</th><th>p = 0.9</th><th>checks</th><th>unit</th></tr>\n");
    for e in &j.entries {
        let m = &e.measurement;
        h.push_str(&row(&[
            esc(&e.station),
            e.repeat.to_string(),
            esc(&m.started_utc),
            format!("{:.4}°", m.azimuth.deg),
            m.azimuth.p90_deg.map_or("–".into(), |p| format!("± {:.2}′", p * 60.0)),
            if m.quality.checks.iter().all(|c| c.passed) {
                "<span class=\"ok\">pass</span>".into()
            } else {
                "<span class=\"bad\">FAIL</span>".into()
            },
            format!("{} {}", esc(&m.device.model), m.device.serial),
        ]));
    }
    for f in &j.failures {
        h.push_str(&row(&[
            esc(&f.station),
            f.repeat.to_string(),
            esc(&f.time_utc),
            "–".into(),
            "–".into(),
            format!("<span class=\"bad\">failed</span>: {}", esc(&f.error)),
            String::new(),
        ]));
    }
    h.push_str("</table>\n");
    h
}

/// The provenance table's last row (who made the page, when) and the page's end.
fn close_page(h: &mut String) {
    h.push_str(&row(&[
        "report by".into(),
        format!(
            "gyrocompass {} at {}",
            env!("CARGO_PKG_VERSION"),
            esc(&gyrocompass::report::utc_now())
        ),
    ]));
    h.push_str("</table>\n</body></html>\n");
}

fn row(cells: &[String]) -> String {
    format!("<tr>{}</tr>", cells.iter().map(|c| format!("<td>{c}</td>")).collect::<String>())
}

/// The whole page.
pub fn html(
    m: &Measurement,
    traces: &[DwellTrace],
    cap: &gyrocompass::capture::Capture,
    file: &std::path::Path,
) -> anyhow::Result<String> {
    let svg = gyrocompass::plot::measurement_svg(m, traces).map_err(|e| fail(Class::Output, e))?;
    let units = [AngleUnit::Deg, AngleUnit::Dms, AngleUnit::Mil6000];
    let az: Vec<String> = units.iter().map(|u| esc(&u.format_azimuth(m.azimuth.deg))).collect();
    let p90 = m.azimuth.p90_deg.unwrap_or(f64::NAN);
    let mut h = String::new();
    h.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"/>\n");
    h.push_str(&format!(
        "<title>Measurement record: {} {}, {}</title>\n",
        esc(&m.device.model),
        m.device.serial,
        esc(&m.started_utc)
    ));
    h.push_str(STYLE);
    h.push_str("</head><body>\n");
    h.push_str(&format!(
        "<h1>Azimuth measurement record</h1>\n<p class=\"sub\">{} serial {} · firmware {} · started {}{}</p>\n",
        esc(&m.device.model),
        m.device.serial,
        esc(&m.device.firmware),
        esc(&m.started_utc),
        if m.device.simulated { " · <b>SIMULATED UNIT</b>" } else { "" }
    ));
    h.push_str(&result_table(m, &az, p90));
    if !m.warnings.is_empty() {
        h.push_str("<h2>Warnings</h2>\n<ul>\n");
        for w in &m.warnings {
            h.push_str(&format!("<li>{}</li>\n", esc(w)));
        }
        h.push_str("</ul>\n");
    }
    h.push_str(&checks_table(m));
    h.push_str(&error_budget_table(m));
    h.push_str(&dwells_table(m));
    h.push_str("<h2 class=\"newpage\">Plots</h2>\n<div class=\"plot\">\n");
    // The SVG inline: the page needs nothing beside it.
    h.push_str(svg.trim_start_matches("<?xml version=\"1.0\" encoding=\"UTF-8\"?>"));
    h.push_str("\n</div>\n");
    h.push_str("<h2>Provenance</h2>\n<table>\n");
    h.push_str(&row(&["capture".into(), esc(&file.display().to_string())]));
    for (k, v) in &cap.header {
        h.push_str(&row(&[esc(k), format!("<code>{}</code>", esc(v))]));
    }
    h.push_str(&row(&[
        "verified".into(),
        "this record was made by replaying the capture strictly: every request the program made matched the recording, and every reply is the unit's".into(),
    ]));
    close_page(&mut h);
    Ok(h)
}

/// The result: the azimuth in three units, its bar, pitch, roll, latitude, method.
fn result_table(m: &Measurement, az: &[String], p90: f64) -> String {
    let mut h = String::new();
    let passed = m.quality.checks.iter().all(|c| c.passed);
    h.push_str("<h2>Result</h2>\n<table class=\"result\">\n");
    h.push_str(&row(&[
        "true azimuth of the reference axis".into(),
        format!("<b>{}</b>", az.join(" &#160; ")),
    ]));
    h.push_str(&row(&[
        "error bar".into(),
        format!(
            "± {} (1σ) &#160; ± {} (p = 0.9, two-sided)",
            esc(&AngleUnit::Deg.format_error(m.azimuth.sigma_deg)),
            esc(&AngleUnit::Deg.format_error(p90))
        ),
    ]));
    h.push_str(&row(&[
        "pitch".into(),
        format!("{:+.4}° ± {:.1}″ (1σ)", m.pitch.deg, m.pitch.sigma_deg * 3600.0),
    ]));
    h.push_str(&row(&[
        "roll".into(),
        format!("{:+.4}° ± {:.1}″ (1σ)", m.roll.deg, m.roll.sigma_deg * 3600.0),
    ]));
    h.push_str(&row(&[
        "latitude".into(),
        format!("{}° ({})", m.latitude_deg, esc(&m.latitude_source)),
    ]));
    h.push_str(&row(&[
        "method".into(),
        format!(
            "scheme {}, {} formula, profile {}; {:.0} s of device time",
            esc(&m.scheme),
            esc(&m.method),
            esc(&m.profile),
            m.duration_s
        ),
    ]));
    h.push_str(&row(&[
        "self-checks".into(),
        if passed {
            "<span class=\"ok\">all passed</span>".into()
        } else {
            "<span class=\"bad\">FAILED</span>".into()
        },
    ]));
    h.push_str("</table>\n");
    h
}

/// Every self-check, its value, limits and statistic.
fn checks_table(m: &Measurement) -> String {
    let mut h = String::new();
    h.push_str("<h2>Self-checks</h2>\n<table><tr><th>check</th><th>value</th><th>allowed</th><th>statistic</th><th></th></tr>\n");
    for c in &m.quality.checks {
        let range = match (c.min, c.max) {
            (Some(a), Some(b)) => format!("{a:.4} … {b:.4}"),
            (None, Some(b)) => format!("≤ {b:.4}"),
            (Some(a), None) => format!("≥ {a:.4}"),
            _ => String::new(),
        };
        h.push_str(&row(&[
            esc(&c.name),
            format!("{:.4}", c.value),
            range,
            esc(&c.statistic),
            if c.passed {
                "<span class=\"ok\">pass</span>".into()
            } else {
                "<span class=\"bad\">FAIL</span>".into()
            },
        ]));
    }
    h.push_str("</table>\n");
    h
}

/// The error budget, a posteriori beside a priori.
fn error_budget_table(m: &Measurement) -> String {
    let mut h = String::new();
    h.push_str("<h2>Error budget</h2>\n<table><tr><th>term</th><th>a posteriori, 1σ</th><th>a priori, 1σ</th></tr>\n");
    for t in &m.budget.terms {
        let pri =
            m.budget_a_priori.term(t.name).map_or(String::new(), |v| format!("{:.2}′", v * 60.0));
        h.push_str(&row(&[esc(t.name.name()), format!("{:.2}′", t.sigma_deg * 60.0), pri]));
    }
    h.push_str(&row(&[
        "<b>total (RSS)</b>".into(),
        format!("<b>{:.2}′</b>", m.budget.sigma_deg * 60.0),
        format!("{:.2}′", m.budget_a_priori.sigma_deg * 60.0),
    ]));
    h.push_str(&row(&[
        "<b>p = 0.9 (1.645σ)</b>".into(),
        format!("<b>{:.2}′</b>", m.budget.p90_deg * 60.0),
        format!("{:.2}′", m.budget_a_priori.p90_deg * 60.0),
    ]));
    h.push_str("</table>\n");
    h
}

/// The dwells as measured.
fn dwells_table(m: &Measurement) -> String {
    let mut h = String::new();
    h.push_str("<h2>Dwells</h2>\n<table><tr><th>phase</th><th>position</th><th>encoder</th><th>start, s</th><th>length, s</th><th>samples</th><th>rate, °/h</th><th>repeats</th></tr>\n");
    for p in &m.phases {
        h.push_str(&row(&[
            esc(&p.name),
            p.position.to_string(),
            format!("{:.4}°", p.encoder_deg),
            format!("{:.1}", p.start_s),
            format!("{:.1}", p.duration_s),
            p.samples.to_string(),
            format!("{:+.4}", p.rate_deg_h),
            p.repeats.to_string(),
        ]));
    }
    h.push_str("</table>\n");
    h
}

const STYLE: &str = r#"<style>
@page { size: A4; margin: 14mm; }
body { font-family: "DejaVu Sans", "Liberation Sans", Arial, sans-serif; font-size: 10.5pt; color: #111; max-width: 182mm; margin: 0 auto; }
h1 { font-size: 17pt; margin: 0 0 2pt 0; }
h2 { font-size: 12.5pt; border-bottom: 1px solid #999; margin: 14pt 0 5pt 0; }
p.sub { color: #444; margin: 0 0 8pt 0; }
table { border-collapse: collapse; width: 100%; }
td, th { border: 1px solid #bbb; padding: 2pt 5pt; text-align: left; vertical-align: top; }
th { background: #eee; }
table.result td:first-child { width: 38%; color: #333; }
.ok { color: #176b2c; font-weight: bold; }
.bad { color: #b00; font-weight: bold; }
code { font-size: 8.5pt; word-break: break-all; }
.plot svg { width: 100%; height: auto; }
@media print { .newpage { break-before: page; } }
</style>
"#;
