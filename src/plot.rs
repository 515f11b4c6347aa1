//! Plots as SVG text, through `plotters`' SVG backend alone: no system fonts or
//! libraries (text goes into the SVG as `<text>` for the viewer to draw).

use plotters::prelude::*;

use crate::allan::{AllanPoint, NoiseFit};
use crate::units::rad_s_to_deg_h;

/// Size of the Allan plot, px.
pub const SIZE_PX: (u32, u32) = (800, 560);

fn err(e: impl std::fmt::Display) -> String {
    format!("plot: {e}")
}

/// A line of the Allan plot's fit: its legend, colour, stroke width (px), points.
type FitLine = (String, RGBColor, u32, Vec<(f64, f64)>);

/// The fitted total and each fitted term's line, as (label, colour, width, points),
/// over the range the fit used (the shortest cluster times are left out of it: a
/// pulse counter's quantisation is not white there), each term only where it is
/// inside the axes.
fn fit_lines(f: &NoiseFit, x0: f64, x1: f64, ymin: f64) -> Vec<FitLine> {
    let f0 = x0.max(crate::allan::FIT_MIN_TAU_S);
    let taus: Vec<f64> = (0..=200).map(|i| f0 * (x1 / f0).powf(i as f64 / 200.0)).collect();
    let total = taus.iter().map(|&t| (t, rad_s_to_deg_h(f.adev_at(t)))).collect();
    let mut lines = vec![("fit (sum of the terms)".to_string(), BLACK, 2, total)];
    let colours = [
        RGBColor(150, 150, 150),
        RGBColor(200, 60, 40),
        RGBColor(120, 80, 160),
        RGBColor(30, 140, 70),
        RGBColor(210, 140, 0),
    ];
    for (t, c) in f.terms.iter().zip(colours) {
        if t.value.is_nan() || t.value <= 0.0 {
            continue;
        }
        let (term, v) = (t.term, t.value);
        let (unit, k) = term.display_unit();
        let label = format!("{} {:.3e} {unit} (slope {})", term.name(), v * k, term.slope());
        let line = taus
            .iter()
            .map(|&x| (x, rad_s_to_deg_h(v * term.basis(x).sqrt())))
            .filter(|p| p.1 >= ymin)
            .collect();
        lines.push((label, c, 1, line));
    }
    lines
}

/// The Allan deviation on log–log axes (°/h against s), with its p = 0.9 intervals,
/// the fitted total, and each fitted term as its slope line.
pub fn allan_svg(
    points: &[AllanPoint],
    fit: Option<&NoiseFit>,
    title: &str,
) -> Result<String, String> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, SIZE_PX).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        if points.is_empty() {
            return Err("plot: no Allan deviation points".into());
        }
        let x0 = points[0].tau_s;
        let x1 = points.last().expect("points").tau_s;
        let ys: Vec<f64> = points
            .iter()
            .flat_map(|p| [rad_s_to_deg_h(p.lo_rad_s), rad_s_to_deg_h(p.hi_rad_s)])
            .filter(|y| *y > 0.0 && y.is_finite())
            .collect();
        let ymin = ys.iter().copied().fold(f64::INFINITY, f64::min) / 2.0;
        let ymax = ys.iter().copied().fold(0.0, f64::max) * 2.0;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 20))
            .margin(16)
            .x_label_area_size(44)
            .y_label_area_size(70)
            .build_cartesian_2d((x0 / 1.5..x1 * 1.5).log_scale(), (ymin..ymax).log_scale())
            .map_err(err)?;
        chart
            .configure_mesh()
            .x_desc("cluster time τ, s")
            .y_desc("Allan deviation σ(τ), °/h")
            .y_label_formatter(&|y| format!("{y:.0e}"))
            .x_label_formatter(&|x| format!("{x:.0e}"))
            .draw()
            .map_err(err)?;
        let blue = RGBColor(31, 90, 180);
        // The intervals, then the points.
        chart
            .draw_series(points.iter().map(|p| {
                PathElement::new(
                    vec![
                        (p.tau_s, rad_s_to_deg_h(p.lo_rad_s)),
                        (p.tau_s, rad_s_to_deg_h(p.hi_rad_s)),
                    ],
                    blue.mix(0.5),
                )
            }))
            .map_err(err)?;
        chart
            .draw_series(
                points.iter().map(|p| {
                    Circle::new((p.tau_s, rad_s_to_deg_h(p.adev_rad_s)), 3, blue.filled())
                }),
            )
            .map_err(err)?
            .label("overlapping Allan deviation, p = 0.9 intervals (ν = K − 1)")
            .legend(move |(x, y)| Circle::new((x + 10, y), 3, blue.filled()));
        for (label, col, width, line) in fit.map(|f| fit_lines(f, x0, x1, ymin)).unwrap_or_default()
        {
            chart
                .draw_series(LineSeries::new(line, col.stroke_width(width)))
                .map_err(err)?
                .label(label)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], col.stroke_width(width))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .position(SeriesLabelPosition::UpperRight)
            .draw()
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    Ok(out)
}

/// Colours of successive dwells.
const DWELL_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 90, 180),
    RGBColor(200, 60, 40),
    RGBColor(30, 140, 70),
    RGBColor(120, 80, 160),
    RGBColor(210, 140, 0),
    RGBColor(90, 90, 90),
];

fn span(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, x| (a.0.min(x), a.1.max(x)));
    if !lo.is_finite() {
        return (-1.0, 1.0);
    }
    let pad = ((hi - lo) * 0.08).max(1e-9);
    (lo - pad, hi + pad)
}

/// A measurement on one page: the gyro rate per second in every dwell with the
/// rate the fit takes from it, the two accelerometers with their dwell means (the
/// tilt), and the a posteriori budget as bars (1σ, arcmin).
pub fn measurement_svg(
    m: &crate::report::Measurement,
    traces: &[crate::sequencer::DwellTrace],
) -> Result<String, String> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (800, 1000)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root
            .titled(
                &format!(
                    "{} {} — azimuth {:.4}° ± {:.2}′ (p = 0.9)",
                    m.device.model,
                    m.device.serial,
                    m.azimuth.deg,
                    m.azimuth.p90_deg.unwrap_or(f64::NAN) * 60.0
                ),
                ("sans-serif", 20),
            )
            .map_err(err)?;
        let panels = root.split_evenly((3, 1));
        let t_all = || traces.iter().flat_map(|t| t.t_s.iter().copied());
        let (t0, t1) = span(t_all());
        gyro_panel(&panels[0], traces, (t0, t1))?;
        accel_panel(&panels[1], m, traces, (t0, t1))?;
        budget_panel(&panels[2], m)?;
        root.present().map_err(err)?;
    }
    Ok(out)
}

/// A panel of a page.
type Panel<'a> = DrawingArea<SVGBackend<'a>, plotters::coord::Shift>;

/// The gyro rate per second of each dwell, and the mean the fit takes from it.
fn gyro_panel(
    area: &Panel,
    traces: &[crate::sequencer::DwellTrace],
    (t0, t1): (f64, f64),
) -> Result<(), String> {
    // 1. The gyro.
    let (r0, r1) = span(traces.iter().flat_map(|t| t.rate_deg_h.iter().copied()));
    let mut c = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .caption("gyro rate per second, each dwell, and the mean the fit takes", ("sans-serif", 15))
        .build_cartesian_2d(t0..t1, r0..r1)
        .map_err(err)?;
    c.configure_mesh().x_desc("device time, s").y_desc("rate, °/h").draw().map_err(err)?;
    for (i, t) in traces.iter().enumerate() {
        let col = DWELL_COLOURS[i % DWELL_COLOURS.len()];
        c.draw_series(
            t.t_s
                .iter()
                .zip(&t.rate_deg_h)
                .map(|(x, y)| Circle::new((*x, *y), 2, col.mix(0.6).filled())),
        )
        .map_err(err)?
        .label(format!("{} @{} {:+.3} °/h", t.label, t.position, t.mean_rate_deg_h))
        .legend(move |(x, y)| Circle::new((x + 10, y), 3, col.filled()));
        if let (Some(a), Some(b)) = (t.t_s.first(), t.t_s.last()) {
            c.draw_series(LineSeries::new(
                vec![(*a, t.mean_rate_deg_h), (*b, t.mean_rate_deg_h)],
                BLACK.stroke_width(2),
            ))
            .map_err(err)?;
        }
    }
    c.configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::UpperRight)
        .draw()
        .map_err(err)?;
    Ok(())
}

/// The accelerometers and their dwell means.
fn accel_panel(
    area: &Panel,
    m: &crate::report::Measurement,
    traces: &[crate::sequencer::DwellTrace],
    (t0, t1): (f64, f64),
) -> Result<(), String> {
    // 2. The accelerometers.
    let (a0, a1) =
        span(traces.iter().flat_map(|t| t.accel_a_g.iter().chain(&t.accel_b_g).copied()));
    let mut c = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .caption(
            format!(
                "accelerometers A (solid) and B (hollow), and their dwell means; pitch {:+.4}°, roll {:+.4}°",
                m.pitch.deg, m.roll.deg
            ),
            ("sans-serif", 15),
        )
        .build_cartesian_2d(t0..t1, a0..a1)
        .map_err(err)?;
    c.configure_mesh()
        .x_desc("device time, s")
        .y_desc("specific force, g₀")
        .y_label_formatter(&|y| format!("{y:.4}"))
        .draw()
        .map_err(err)?;
    for (i, t) in traces.iter().enumerate() {
        let col = DWELL_COLOURS[i % DWELL_COLOURS.len()];
        c.draw_series(
            t.t_s.iter().zip(&t.accel_a_g).map(|(x, y)| Circle::new((*x, *y), 1, col.filled())),
        )
        .map_err(err)?;
        c.draw_series(
            t.t_s
                .iter()
                .zip(&t.accel_b_g)
                .map(|(x, y)| Circle::new((*x, *y), 2, col.stroke_width(1))),
        )
        .map_err(err)?;
        if let (Some(a), Some(b)) = (t.t_s.first(), t.t_s.last()) {
            for y in [t.mean_accel_g.0, t.mean_accel_g.1] {
                c.draw_series(LineSeries::new(vec![(*a, y), (*b, y)], BLACK.stroke_width(2)))
                    .map_err(err)?;
            }
        }
    }
    Ok(())
}

/// The a posteriori budget as bars.
fn budget_panel(area: &Panel, m: &crate::report::Measurement) -> Result<(), String> {
    // 3. The budget.
    let terms: Vec<(&str, f64)> =
        m.budget.terms.iter().map(|t| (t.name.name(), t.sigma_deg * 60.0)).collect();
    let n = terms.len() as f64 + 1.0;
    let top = m.budget.sigma_deg * 60.0 * 1.15;
    let mut c = ChartBuilder::on(area)
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(150)
        .caption(
            "a posteriori budget, 1σ of each term, arcmin (total: root-sum-square)",
            ("sans-serif", 15),
        )
        .build_cartesian_2d(0.0..top.max(1e-6), 0.0..n)
        .map_err(err)?;
    let names: Vec<String> = std::iter::once("total (RSS)".to_string())
        .chain(terms.iter().map(|t| t.0.to_string()))
        .collect();
    c.configure_mesh()
        .disable_y_mesh()
        .y_labels(names.len() * 2 + 1)
        .y_label_formatter(&|y| {
            let k = (n - y - 0.5).round();
            if (n - y - 0.5 - k).abs() < 0.05 && k >= 0.0 && (k as usize) < names.len() {
                names[k as usize].clone()
            } else {
                String::new()
            }
        })
        .x_desc("arcmin, 1σ")
        .draw()
        .map_err(err)?;
    let bars = std::iter::once(("total", m.budget.sigma_deg * 60.0)).chain(terms.iter().copied());
    c.draw_series(bars.enumerate().map(|(k, (_, v))| {
        let y = n - k as f64 - 0.5;
        let col = if k == 0 { BLACK } else { DWELL_COLOURS[0] };
        Rectangle::new(
            [(0.0, y - 0.35), (v, y + 0.35)],
            col.mix(if k == 0 { 0.7 } else { 0.8 }).filled(),
        )
    }))
    .map_err(err)?;
    Ok(())
}

/// Each station's repeats as their difference from its mean, with the mean's
/// ± standard error as a band.
fn repeats_panel(
    area: &Panel,
    entries: &[crate::survey::Entry],
    stats: &[crate::survey::StationStats],
) -> Result<(), String> {
    let d = |a: f64, b: f64| ((a - b + 540.0).rem_euclid(360.0) - 180.0) * 60.0;
    let mut pts = vec![];
    for (i, s) in stats.iter().enumerate() {
        for e in entries.iter().filter(|e| e.station == s.station) {
            let dev = d(e.measurement.azimuth.deg, s.mean_azimuth_deg);
            let sig = e.measurement.azimuth.sigma_deg * 60.0;
            pts.push((i, dev, sig, s.outliers.contains(&e.repeat)));
        }
    }
    let lim = pts.iter().map(|p| p.1.abs() + p.2).fold(1.0, f64::max) * 1.15;
    let n = stats.len().max(1) as f64;
    let names: Vec<String> = stats.iter().map(|s| s.station.clone()).collect();
    let mut c = ChartBuilder::on(area)
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .caption(
            "repeats minus the station mean, ±1σ reported; band: the mean ± s.e. (outliers hollow)",
            ("sans-serif", 14),
        )
        .build_cartesian_2d(-0.5..n - 0.5, -lim..lim)
        .map_err(err)?;
    c.configure_mesh()
        .x_labels(stats.len().max(1))
        .x_label_formatter(&|x| {
            let k = x.round();
            if (x - k).abs() < 0.01 && k >= 0.0 && (k as usize) < names.len() {
                names[k as usize].clone()
            } else {
                String::new()
            }
        })
        .y_desc("arcmin")
        .draw()
        .map_err(err)?;
    let blue = DWELL_COLOURS[0];
    for (i, s) in stats.iter().enumerate() {
        let se = s.se_deg * 60.0;
        let x = i as f64;
        c.draw_series(std::iter::once(Rectangle::new(
            [(x - 0.3, -se), (x + 0.3, se)],
            blue.mix(0.15).filled(),
        )))
        .map_err(err)?;
    }
    let k = |i: usize, j: usize| i as f64 + (j as f64 - 2.0) * 0.06;
    let mut count = vec![0usize; stats.len()];
    for (i, dev, sig, outlier) in &pts {
        let j = count[*i];
        count[*i] += 1;
        let x = k(*i, j);
        c.draw_series(std::iter::once(PathElement::new(
            vec![(x, dev - sig), (x, dev + sig)],
            BLACK.mix(0.6),
        )))
        .map_err(err)?;
        let col = if *outlier { DWELL_COLOURS[1] } else { blue };
        let style = if *outlier { col.stroke_width(2) } else { col.filled() };
        c.draw_series(std::iter::once(Circle::new((x, *dev), 4, style))).map_err(err)?;
    }
    Ok(())
}

/// The lines in plan view, from their stations along their azimuths.
fn plan_panel(area: &Panel, stats: &[crate::survey::StationStats]) -> Result<(), String> {
    // Plan view: the stations with a grid point at their E/N; if none has one,
    // every station in a row, true azimuths.
    let any_grid = stats.iter().any(|s| s.grid.is_some());
    let shown: Vec<&crate::survey::StationStats> =
        stats.iter().filter(|s| !any_grid || s.grid.is_some()).collect();
    let pos: Vec<(f64, f64)> = shown
        .iter()
        .enumerate()
        .map(|(i, s)| {
            s.grid.as_ref().map_or((i as f64 * 100.0, 0.0), |g| (g.easting_m, g.northing_m))
        })
        .collect();
    let (e0, e1) = span(pos.iter().map(|p| p.0));
    let (n0, n1) = span(pos.iter().map(|p| p.1));
    let ext = (e1 - e0).max(n1 - n0).max(100.0);
    let (ce, cn) = (0.5 * (e0 + e1), 0.5 * (n0 + n1));
    let half = ext * 0.75;
    let mut c = ChartBuilder::on(area)
        .margin(14)
        .x_label_area_size(40)
        .y_label_area_size(80)
        .caption(
            if any_grid {
                "lines in plan view: grid azimuths (stations without a grid point are left out)"
            } else {
                "lines: true azimuths (no station has a grid point; stations in a row)"
            },
            ("sans-serif", 14),
        )
        .build_cartesian_2d(ce - half..ce + half, cn - half * 0.6..cn + half * 0.6)
        .map_err(err)?;
    c.configure_mesh()
        .x_desc("easting, m")
        .y_desc("northing, m")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .y_label_formatter(&|y| format!("{y:.0}"))
        .draw()
        .map_err(err)?;
    let len = ext * 0.25;
    for (s, p) in shown.iter().zip(&pos) {
        c.draw_series(std::iter::once(Circle::new(*p, 5, BLACK.filled()))).map_err(err)?;
        c.draw_series(std::iter::once(Text::new(
            s.station.clone(),
            (p.0 + len * 0.05, p.1 - len * 0.08),
            ("sans-serif", 13),
        )))
        .map_err(err)?;
        for (j, l) in s.lines.iter().enumerate() {
            let az = l.grid_azimuth_deg.unwrap_or(l.azimuth_deg).to_radians();
            let end = (p.0 + len * az.sin(), p.1 + len * az.cos());
            let col = DWELL_COLOURS[(j + 1) % DWELL_COLOURS.len()];
            c.draw_series(std::iter::once(PathElement::new(vec![*p, end], col.stroke_width(2))))
                .map_err(err)?;
            c.draw_series(std::iter::once(Text::new(
                format!(
                    "→{} {:.4}° ±{:.2}′",
                    l.to,
                    l.grid_azimuth_deg.unwrap_or(l.azimuth_deg),
                    l.sigma_deg * 60.0
                ),
                end,
                ("sans-serif", 12).into_font().color(&col),
            )))
            .map_err(err)?;
        }
    }
    Ok(())
}

/// A survey: each station's repeats as their difference from the station mean
/// (arcmin) with their reported 1σ, the mean's ± standard error as a band; and the
/// lines in plan view, each drawn from its station along its grid azimuth (true
/// where the station has no grid point) and labelled with the azimuth and its 1σ.
pub fn survey_svg(
    entries: &[crate::survey::Entry],
    stats: &[crate::survey::StationStats],
) -> Result<String, String> {
    let mut out = String::new();
    {
        let root = SVGBackend::with_string(&mut out, (800, 1000)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let root = root
            .titled("survey: repeats, station means and line azimuths", ("sans-serif", 20))
            .map_err(err)?;
        let (top, bottom) = root.split_vertically(480);
        repeats_panel(&top, entries, stats)?;
        plan_panel(&bottom, stats)?;
        root.present().map_err(err)?;
    }
    Ok(out)
}
