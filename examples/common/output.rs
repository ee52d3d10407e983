//! Output shared by the benchmark drivers: CSV tables, legacy-VTK particle snapshots
//! (ParaView, VisIt) and PNG line plots (plotters, text in the embedded DejaVu font).

#![allow(dead_code)]

use std::fmt::Write as _;
use std::fs;
use std::io;
use std::path::Path;

use lhmm::sph::{gradient::shear_rate, ParticleKind, Sph};
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

/// Kinetic energy of the fluid Σ ½ mᵢ |vᵢ|².
pub fn kinetic_energy(sph: &Sph<'_>) -> f64 {
    (0..sph.len())
        .filter(|&i| sph.kind(i) == ParticleKind::Fluid)
        .map(|i| 0.5 * sph.masses()[i] * sph.velocities()[i].length_squared())
        .sum()
}

/// Registers the embedded font; call once before plotting.
pub fn init_plots() {
    register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular())
        .map_err(|_| "font")
        .expect("register the embedded DejaVu Sans font");
}

/// Writes `rows` under a `header` line as CSV.
pub fn write_csv(path: &Path, header: &str, rows: &[Vec<f64>]) -> io::Result<()> {
    let mut s = String::with_capacity(32 * rows.len() + header.len() + 1);
    s.push_str(header);
    s.push('\n');
    for r in rows {
        let line: Vec<String> = r.iter().map(|x| format!("{x:.10e}")).collect();
        s.push_str(&line.join(","));
        s.push('\n');
    }
    fs::write(path, s)
}

/// Writes all particles of `sph` as a legacy-VTK POLYDATA file: points (z = 0), and per
/// point the kind (0 fluid, 1 wall), velocity, density, pressure, shear rate and the
/// polymer shear stress τ_xy.
pub fn write_vtk(path: &Path, sph: &Sph<'_>, title: &str) -> io::Result<()> {
    let n = sph.len();
    let mut s = String::with_capacity(200 * n);
    let _ = writeln!(
        s,
        "# vtk DataFile Version 3.0\n{title}\nASCII\nDATASET POLYDATA"
    );
    let _ = writeln!(s, "POINTS {n} double");
    for x in sph.positions() {
        let _ = writeln!(s, "{:.9e} {:.9e} 0", x.x, x.y);
    }
    let _ = writeln!(s, "VERTICES {n} {}", 2 * n);
    for i in 0..n {
        let _ = writeln!(s, "1 {i}");
    }
    let _ = writeln!(
        s,
        "POINT_DATA {n}\nSCALARS kind int 1\nLOOKUP_TABLE default"
    );
    for i in 0..n {
        let k = if sph.kind(i) == ParticleKind::Fluid {
            0
        } else {
            1
        };
        let _ = writeln!(s, "{k}");
    }
    let _ = writeln!(s, "VECTORS velocity double");
    for v in sph.velocities() {
        let _ = writeln!(s, "{:.9e} {:.9e} 0", v.x, v.y);
    }
    let shear: Vec<f64> = sph.velocity_gradients().iter().map(shear_rate).collect();
    let tau_xy: Vec<f64> = (0..n).map(|i| sph.extra_stress(i).xy).collect();
    let scalars: [(&str, &[f64]); 4] = [
        ("density", sph.densities()),
        ("pressure", sph.pressures()),
        ("shear_rate", &shear),
        ("tau_p_xy", &tau_xy),
    ];
    for (name, values) in scalars {
        let _ = writeln!(s, "SCALARS {name} double 1\nLOOKUP_TABLE default");
        for x in values {
            let _ = writeln!(s, "{x:.9e}");
        }
    }
    fs::write(path, s)
}

/// One model's kinetic-energy history: (file tag, legend name, (t, E) samples).
pub type EnergySeries<'a> = (&'a str, &'a str, &'a [(f64, f64)]);

/// Writes the kinetic-energy history E(t) of each model as `energy_<tag>.csv` and all of
/// them in one `kinetic_energy.png` (the paper's Fig. 1(d)).
pub fn write_energy(out: &Path, models: &[EnergySeries<'_>]) -> io::Result<()> {
    for (tag, _, energy) in models {
        let rows: Vec<Vec<f64>> = energy.iter().map(|&(t, e)| vec![t, e]).collect();
        write_csv(
            &out.join(format!("energy_{tag}.csv")),
            "t,kinetic_energy",
            &rows,
        )?;
    }
    let curves = models
        .iter()
        .enumerate()
        .map(|(k, (_, name, energy))| Curve {
            label: name.to_string(),
            points: energy.to_vec(),
            colour: PALETTE[k % PALETTE.len()],
            dashed: false,
        })
        .collect();
    plot_panels(
        &out.join("kinetic_energy.png"),
        &[("kinetic energy".to_string(), "t", "E_kin", curves)],
    )
    .map_err(|e| io::Error::other(e.to_string()))
}

/// One curve of a line plot: legend label, points, colour, dashed (reference) or not.
pub struct Curve {
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub colour: RGBColor,
    pub dashed: bool,
}

/// Palette for models / snapshots.
pub const PALETTE: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(214, 39, 40),
    RGBColor(44, 160, 44),
    RGBColor(148, 103, 189),
    RGBColor(255, 127, 14),
    RGBColor(90, 90, 90),
];

/// A PNG with one or more panels side by side, each a set of curves.
pub fn plot_panels(
    path: &Path,
    panels: &[(String, &str, &str, Vec<Curve>)],
) -> Result<(), Box<dyn std::error::Error>> {
    let width = 620 * panels.len().max(1) as u32;
    let root = BitMapBackend::new(path, (width, 520)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, panels.len().max(1)));
    for ((title, xlabel, ylabel, curves), area) in panels.iter().zip(areas.iter()) {
        let (mut x0, mut x1, mut y0, mut y1) =
            (f64::INFINITY, -f64::INFINITY, f64::INFINITY, -f64::INFINITY);
        for c in curves {
            for &(x, y) in &c.points {
                x0 = x0.min(x);
                x1 = x1.max(x);
                y0 = y0.min(y);
                y1 = y1.max(y);
            }
        }
        if x0.partial_cmp(&x1) != Some(std::cmp::Ordering::Less) {
            x1 = x0 + 1.0;
        }
        if y0.partial_cmp(&y1) != Some(std::cmp::Ordering::Less) {
            y1 = y0 + 1.0;
        }
        let pad = 0.05 * (y1 - y0);
        let mut chart = ChartBuilder::on(area)
            .caption(title.as_str(), ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(42)
            .y_label_area_size(62)
            .build_cartesian_2d(x0..x1, (y0 - pad)..(y1 + pad))?;
        chart
            .configure_mesh()
            .x_desc(*xlabel)
            .y_desc(*ylabel)
            .label_style(("sans-serif", 14))
            .draw()?;
        for c in curves {
            let style = c.colour.stroke_width(2);
            if c.dashed {
                let pts: Vec<(f64, f64)> = c.points.clone();
                chart
                    .draw_series(DashedLineSeries::new(pts, 6, 4, style))?
                    .label(c.label.as_str())
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style));
            } else {
                chart
                    .draw_series(LineSeries::new(c.points.clone(), style))?
                    .label(c.label.as_str())
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 18, y)], style));
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()?;
    }
    root.present()?;
    Ok(())
}
