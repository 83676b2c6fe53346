//! The figures of one run (thesis Chapter 8), each drawn by a [`Figure`] on any backend.

mod allocation;
mod errors;
mod paths;
mod solve_times;
pub(crate) mod style;
mod wheels;

use std::path::{Path, PathBuf};

pub use allocation::AllocationFigure;
pub use errors::ErrorsFigure;
pub use paths::PathsFigure;
pub use solve_times::SolveTimesFigure;
pub use wheels::WheelsFigure;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::PlotError;
use crate::output::{DrawResult, Figure, write_figure};
use crate::series::FigureConfig;
use crate::trace::ChaseTrace;

/// One figure of a run.
pub enum RunFigure<'a> {
    Paths(PathsFigure<'a>),
    Errors(ErrorsFigure<'a>),
    Wheels(WheelsFigure<'a>),
    Allocation(AllocationFigure<'a>),
    SolveTimes(SolveTimesFigure<'a>),
}

impl Figure for RunFigure<'_> {
    fn stem(&self) -> String {
        match self {
            RunFigure::Paths(f) => f.stem(),
            RunFigure::Errors(f) => f.stem(),
            RunFigure::Wheels(f) => f.stem(),
            RunFigure::Allocation(f) => f.stem(),
            RunFigure::SolveTimes(f) => f.stem(),
        }
    }

    fn size(&self) -> (u32, u32) {
        match self {
            RunFigure::Paths(f) => f.size(),
            RunFigure::Errors(f) => f.size(),
            RunFigure::Wheels(f) => f.size(),
            RunFigure::Allocation(f) => f.size(),
            RunFigure::SolveTimes(f) => f.size(),
        }
    }

    fn draw<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> DrawResult<DB> {
        match self {
            RunFigure::Paths(f) => f.draw(area),
            RunFigure::Errors(f) => f.draw(area),
            RunFigure::Wheels(f) => f.draw(area),
            RunFigure::Allocation(f) => f.draw(area),
            RunFigure::SolveTimes(f) => f.draw(area),
        }
    }
}

/// The paths, then per robot (in id order) its errors, wheels, horizon and solve times.
pub fn run_figures<'a>(trace: &'a ChaseTrace, cfg: &'a FigureConfig) -> Vec<RunFigure<'a>> {
    let mut figs = vec![RunFigure::Paths(PathsFigure { trace })];
    for robot in trace.robots.keys() {
        let robot = robot.as_str();
        figs.push(RunFigure::Errors(ErrorsFigure { trace, robot, cfg }));
        figs.push(RunFigure::Wheels(WheelsFigure { trace, robot, cfg }));
        figs.push(RunFigure::Allocation(AllocationFigure { trace, robot }));
        figs.push(RunFigure::SolveTimes(SolveTimesFigure { trace, robot }));
    }
    figs
}

/// Writes every figure of the run into `dir` (created if missing) as PNG and SVG; returns the
/// files written, PNG then SVG per figure.
pub fn write_run_figures(
    trace: &ChaseTrace,
    cfg: &FigureConfig,
    dir: &Path,
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(|source| PlotError::Io {
        path: dir.to_owned(),
        source,
    })?;
    let mut out = Vec::new();
    for f in run_figures(trace, cfg) {
        out.extend(write_figure(dir, &f)?);
    }
    Ok(out)
}
