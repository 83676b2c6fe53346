//! The one font of every figure, embedded in the binary: plotters' `ab_glyph` text path reads
//! no system font (no fontconfig, no freetype), so it must be registered before any text.

use std::sync::OnceLock;

use plotters::style::FontStyle;

use crate::PlotError;

/// The family name the figures ask for.
pub(crate) const FAMILY: &str = "sans-serif";

/// Registers DejaVu Sans as [`FAMILY`] once per process (bold and italic fall back to it).
pub(crate) fn ensure() -> Result<(), PlotError> {
    static DONE: OnceLock<bool> = OnceLock::new();
    let ok = *DONE.get_or_init(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, dejavu::sans::regular()).is_ok()
    });
    if ok { Ok(()) } else { Err(PlotError::Font) }
}
