//! Plots of probability curves (plotters), PNG or SVG by file extension.

use crate::model::Curve;
use anyhow::{anyhow, bail};
use plotters::prelude::*;
use std::io::Write;
use std::path::Path;

/// Checks that the plot can be written: a .png or .svg name that the
/// output policy allows and that is none of `inputs`.
pub fn check_plot_path(path: &Path, inputs: &[&Path]) -> anyhow::Result<()> {
    match path.extension().and_then(|e| e.to_str()) {
        Some("png" | "svg") => {}
        _ => bail!("plot file {} must end in .png or .svg", path.display()),
    }
    super::check_output_path(path, "plot", inputs)
}

/// Registers the bundled font (DejaVu Sans, assets/fonts) as plotters'
/// "sans-serif", once. Without the `fonts` feature plots carry no text.
pub fn register_fonts() {
    #[cfg(feature = "fonts")]
    {
        static ONCE: std::sync::Once = std::sync::Once::new();
        ONCE.call_once(|| {
            let font: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
            // The bundled file is a valid font; a failure would only lose text.
            let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, font);
        });
    }
}

/// Draws one line per lane count, like the model paper's figure, and
/// writes it atomically.
pub fn plot_curve(c: &Curve, path: &Path) -> anyhow::Result<()> {
    register_fonts();
    let svg = path.extension().and_then(|e| e.to_str()) == Some("svg");
    write_plot(
        path,
        (900, 560),
        svg,
        |area| draw(c, area),
        |area| draw(c, area),
    )
}

/// Renders a plot of `size` pixels in memory, SVG or PNG, and writes it to
/// `path` under the output policy: through the handle of a temporary file
/// that no one else can name in advance, then renamed into place. A
/// drawing or disk error comes back as one plain sentence with its cause.
pub fn write_plot(
    path: &Path,
    size: (u32, u32),
    svg: bool,
    draw_svg: impl FnOnce(DrawingArea<SVGBackend<'_>, plotters::coord::Shift>) -> anyhow::Result<()>,
    draw_png: impl FnOnce(DrawingArea<BitMapBackend<'_>, plotters::coord::Shift>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let bytes = if svg {
        let mut text = String::new();
        draw_svg(SVGBackend::with_string(&mut text, size).into_drawing_area())
            .map_err(|e| anyhow!("cannot draw the plot {}: {e:#}", path.display()))?;
        Encoded::Svg(text.into_bytes())
    } else {
        let len = size.0 as usize * size.1 as usize * 3;
        let mut rgb = vec![0u8; len];
        draw_png(BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area())
            .map_err(|e| anyhow!("cannot draw the plot {}: {e:#}", path.display()))?;
        Encoded::Rgb(rgb, size)
    };
    let output = crate::output::Output::prepare(path, &[])
        .map_err(|e| anyhow!("cannot write plot: {e}", e = crate::error::Chain(&e)))?;
    output
        .write_with(|f| match &bytes {
            Encoded::Svg(b) => f.write_all(b),
            Encoded::Rgb(rgb, (w, h)) => {
                use image::ImageEncoder;
                // What plotters' file backend does (image's PNG encoder on a
                // buffered file), so the bytes are the same as before.
                let mut out = std::io::BufWriter::new(&mut *f);
                image::codecs::png::PngEncoder::new(&mut out)
                    .write_image(rgb, *w, *h, image::ColorType::Rgb8)
                    .map_err(|e| match e {
                        image::ImageError::IoError(io) => io,
                        e => std::io::Error::other(e.to_string()),
                    })?;
                out.flush()
            }
        })
        // "cannot write PATH: cause", each once.
        .map_err(|e| anyhow!("{}", crate::error::Chain(&e)))
}

/// A rendered plot, ready to be written.
enum Encoded {
    Svg(Vec<u8>),
    Rgb(Vec<u8>, (u32, u32)),
}

fn draw<DB: DrawingBackend>(
    c: &Curve,
    area: DrawingArea<DB, plotters::coord::Shift>,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let err = |e: DrawingAreaErrorKind<DB::ErrorType>| anyhow!("{e}");
    area.fill(&WHITE).map_err(err)?;
    let x_max = c.distance(c.len().saturating_sub(1)).max(1e-9);
    let mut chart = ChartBuilder::on(&area)
        .caption(
            "Probability of reaching the target lane",
            ("sans-serif", 22),
        )
        .margin(16)
        .x_label_area_size(44)
        .y_label_area_size(56)
        .build_cartesian_2d(0.0..x_max, 0.0..1.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc("distance d (m)")
        .y_desc("P(success)")
        .draw()
        .map_err(err)?;
    for (j, curve) in c.by_lanes.iter().enumerate() {
        let color = Palette99::pick(j).to_rgba();
        chart
            .draw_series(LineSeries::new(
                curve.iter().enumerate().map(|(k, &p)| (c.distance(k), p)),
                color.stroke_width(2),
            ))
            .map_err(err)?
            .label(format!("{} lanes", j + 2))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
            });
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerRight)
        .draw()
        .map_err(err)?;
    area.present().map_err(err)?;
    Ok(())
}
