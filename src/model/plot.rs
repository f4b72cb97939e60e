//! The loss plot of a training run (plotters, drawn into a buffer and written as PNG by the
//! `image` crate the project already uses, so that plotters needs no image encoder of its own).

use super::ModelError;
use super::losses::EpochLosses;
use plotters::prelude::*;
use std::path::Path;

/// The font the plot's text is drawn with (Hack, MIT; see `assets/fonts/`).
static FONT: &[u8] = include_bytes!("../../assets/fonts/Hack-Regular.ttf");

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        // The font is compiled in; failure here would be a broken build, not bad input.
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// A plotted line: its legend, colour and value per epoch.
type Series = (&'static str, RGBColor, Box<dyn Fn(&EpochLosses) -> f32>);

/// Draws training and held-out total loss, and the three training terms, against the epoch.
pub fn plot_losses(path: &Path, losses: &[EpochLosses]) -> Result<(), ModelError> {
    register_font();
    let (w, h) = (900u32, 540u32);
    let mut buf = vec![0u8; (w * h * 3) as usize];
    let bad = |e: String| ModelError::File { path: path.to_path_buf(), why: format!("plot: {e}") };
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| bad(e.to_string()))?;
        let series: [Series; 5] = [
            ("train total", RGBColor(20, 20, 20), Box::new(|e| e.train[0])),
            ("held-out total", RGBColor(200, 30, 30), Box::new(|e| e.valid[0])),
            ("train contact BCE", RGBColor(30, 90, 200), Box::new(|e| e.train[1])),
            ("train class CE", RGBColor(30, 160, 80), Box::new(|e| e.train[2])),
            ("train KL x 0.1", RGBColor(150, 80, 180), Box::new(|e| 0.1 * e.train[3])),
        ];
        let ymax = losses
            .iter()
            .flat_map(|e| series.iter().map(move |(_, _, f)| f(e)))
            .filter(|v| v.is_finite())
            .fold(0.1f32, f32::max);
        let xmax = losses.last().map(|e| e.epoch).unwrap_or(1).max(2) as f32;
        let mut chart = ChartBuilder::on(&root)
            .caption("POSA cVAE training loss", ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(40)
            .y_label_area_size(56)
            .build_cartesian_2d(1f32..xmax, 0f32..ymax * 1.05)
            .map_err(|e| bad(e.to_string()))?;
        chart
            .configure_mesh()
            .x_desc("epoch")
            .y_desc("loss")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| bad(e.to_string()))?;
        for (name, color, f) in &series {
            let pts: Vec<(f32, f32)> = losses
                .iter()
                .map(|e| (e.epoch as f32, f(e)))
                .filter(|(_, v)| v.is_finite())
                .collect();
            let c = *color;
            chart
                .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                .map_err(|e| bad(e.to_string()))?
                .label(*name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .label_font(("sans-serif", 14))
            .draw()
            .map_err(|e| bad(e.to_string()))?;
        root.present().map_err(|e| bad(e.to_string()))?;
    }
    let img = image::RgbImage::from_raw(w, h, buf).ok_or_else(|| bad("buffer size".into()))?;
    let mut png = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| bad(e.to_string()))?;
    crate::atomic::write_atomic(path, &png).map_err(ModelError::from)
}
