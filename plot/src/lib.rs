//! Figures of an atoc run and of the GP validation, drawn with `plotters` as PNG and SVG.
//!
//! - [`ChaseTrace`] ([`trace`]): the run's truth, wheel commands, decisions and clock, built
//!   from its `(key, message)` pairs (a recording, or the bus of `atoc run`);
//! - [`series`]: the figures' data as pure functions of the trace (position and heading error
//!   as world-sim scores them, commands against their bounds, horizons, solve times);
//! - [`figures`]: the thesis's Chapter 8 figures ([`write_run_figures`]); [`scatter`]: the
//!   predicted-versus-true plots of the GP validation (Figs. 7.7–7.10);
//! - [`output`]: one drawing, two files (`<stem>.png`, `<stem>.svg`).
//!
//! A run's files: `paths` (Fig. 8.1a), then per robot `errors_<robot>` (Fig. 8.3),
//! `wheels_<robot>` (Fig. 8.2), `horizon_<robot>` (N* and placement, Fig. 8.8) and
//! `solve_times_<robot>` (Fig. 8.9).
//!
//! Text is rendered by plotters' `ab_glyph` path with DejaVu Sans embedded in the binary
//! (the `dejavu` crate): no system font library and no font file at run time. The only I/O is
//! writing the figure files.

mod error;
pub mod figures;
mod font;
pub mod output;
pub mod scatter;
pub mod series;
pub mod trace;

pub use error::PlotError;
pub use figures::{RunFigure, run_figures, write_run_figures};
pub use output::{Figure, write_figure};
pub use scatter::{Panel, write_scatter};
pub use series::{FigureConfig, WheelBounds};
pub use trace::ChaseTrace;
