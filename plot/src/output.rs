//! One figure, two files: the same drawing code runs on plotters' SVG backend and on its RGB
//! bitmap backend, whose buffer is encoded as PNG here.

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{PlotError, font};

/// The error of drawing on backend `DB`.
pub type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Something that draws itself on any plotters backend.
pub trait Figure {
    /// File name without extension (e.g. `paths`).
    fn stem(&self) -> String;
    /// Pixel size of the PNG (and the SVG's canvas).
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB>;
}

/// The figure as an SVG document.
pub fn svg_string(fig: &impl Figure) -> Result<String, PlotError> {
    font::ensure()?;
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, fig.size()).into_drawing_area();
        fig.draw(&root).map_err(|e| draw_error(fig, e))?;
        root.present().map_err(|e| draw_error(fig, e))?;
    }
    Ok(text)
}

/// The figure as RGB pixels, row by row (`3 · w · h` bytes).
pub fn rgb_pixels(fig: &impl Figure) -> Result<Vec<u8>, PlotError> {
    font::ensure()?;
    let (w, h) = fig.size();
    let mut buf = vec![0u8; 3 * w as usize * h as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
        fig.draw(&root).map_err(|e| draw_error(fig, e))?;
        root.present().map_err(|e| draw_error(fig, e))?;
    }
    Ok(buf)
}

/// Writes `<stem>.png` and `<stem>.svg` into `dir` (which must exist); returns both paths.
pub fn write_figure(dir: &Path, fig: &impl Figure) -> Result<[PathBuf; 2], PlotError> {
    let stem = fig.stem();
    let svg_path = dir.join(format!("{stem}.svg"));
    let svg = svg_string(fig)?;
    std::fs::write(&svg_path, svg).map_err(|source| PlotError::Io {
        path: svg_path.clone(),
        source,
    })?;
    let png_path = dir.join(format!("{stem}.png"));
    write_png(&png_path, fig.size(), &rgb_pixels(fig)?)?;
    Ok([png_path, svg_path])
}

fn write_png(path: &Path, (w, h): (u32, u32), rgb: &[u8]) -> Result<(), PlotError> {
    let io = |source| PlotError::Io {
        path: path.to_owned(),
        source,
    };
    let png = |source| PlotError::Png {
        path: path.to_owned(),
        source,
    };
    let file = std::fs::File::create(path).map_err(io)?;
    let mut enc = png::Encoder::new(std::io::BufWriter::new(file), w, h);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    // Plots are mostly flat colour: the strong setting makes them ~20 times smaller.
    enc.set_compression(png::Compression::High);
    let mut writer = enc.write_header().map_err(png)?;
    writer.write_image_data(rgb).map_err(png)?;
    writer.finish().map_err(png)
}

fn draw_error<E: std::error::Error + Send + Sync>(
    fig: &impl Figure,
    e: DrawingAreaErrorKind<E>,
) -> PlotError {
    PlotError::Draw {
        figure: fig.stem(),
        message: e.to_string(),
    }
}
