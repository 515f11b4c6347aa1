//! Plots as SVG text, through `plotters`' SVG backend alone: no system fonts or
//! libraries (text goes into the SVG as `<text>` for the viewer to draw).

use plotters::prelude::*;

use crate::allan::{AllanPoint, NoiseFit};
use crate::units::rad_s_to_deg_h;

/// Size of every plot, px.
pub const SIZE: (u32, u32) = (800, 560);

fn err(e: impl std::fmt::Display) -> String {
    format!("plot: {e}")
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
        let root = SVGBackend::with_string(&mut out, SIZE).into_drawing_area();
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
        if let Some(f) = fit {
            // Over the range the fit used (the shortest cluster times are left out
            // of it: a pulse counter's quantisation is not white there).
            let f0 = x0.max(crate::allan::FIT_MIN_TAU_S);
            let taus: Vec<f64> = (0..=200).map(|i| f0 * (x1 / f0).powf(i as f64 / 200.0)).collect();
            chart
                .draw_series(LineSeries::new(
                    taus.iter().map(|&t| (t, rad_s_to_deg_h(f.adev_at(t)))),
                    BLACK.stroke_width(2),
                ))
                .map_err(err)?
                .label("fit (sum of the terms)")
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], BLACK.stroke_width(2))
                });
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
                let term = t.term;
                let v = t.value;
                let (unit, k) = term.display_unit();
                let label =
                    format!("{} {:.3e} {unit} (slope {})", term.name(), v * k, term.slope());
                // Only where the term's line is inside the axes.
                chart
                    .draw_series(LineSeries::new(
                        taus.iter()
                            .map(move |&x| (x, rad_s_to_deg_h(v * term.basis(x).sqrt())))
                            .filter(move |p| p.1 >= ymin),
                        c.stroke_width(1),
                    ))
                    .map_err(err)?
                    .label(label)
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
            }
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
