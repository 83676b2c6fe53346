//! What can go wrong while drawing or writing a figure.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum PlotError {
    #[error("writing {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// plotters refused to draw (the backend's error, as text: it is generic over backends).
    #[error("drawing {figure}: {message}")]
    Draw { figure: String, message: String },
    #[error("encoding {path} as PNG: {source}")]
    Png {
        path: PathBuf,
        source: png::EncodingError,
    },
    #[error("the embedded font could not be loaded")]
    Font,
}
