//! The dataset as CSV (read by the sklearn cross-check script): a version line, a metadata
//! line, a header, one row per [`Sample`].
//!
//! ```text
//! # atoc-dataset 1
//! # meta {"version":1,"generator":{…},"nmpc":{…},"ddr":{…},"cpu_factor":1.0,"notes":""}
//! group,generator,split,horizon,step,x_m,…,solve_time_s,iterations,converged
//! 0,random,train,10,0,0.1234,…
//! ```
//!
//! Floats are written with Rust's `{}` (the shortest string that parses back to the same
//! bits) and the metadata with serde_json (round-trip floats), so `read_csv(write_csv(d)) ==
//! d` exactly. The reader is strict: any deviation is an [`AllocatorError::Csv`] naming the
//! 1-based line, never a panic. A trailing `\r` (CRLF files) is accepted.

use std::io::{BufRead, Write};

use crate::dataset::{DATASET_VERSION, Dataset, DatasetMeta, Generator, Sample, Split};
use crate::error::AllocatorError;

/// Prefix of line 1, followed by the format version.
pub const VERSION_PREFIX: &str = "# atoc-dataset ";
/// Prefix of line 2, followed by the metadata JSON.
pub const META_PREFIX: &str = "# meta ";

/// The column names of line 3, in order.
pub const COLUMNS: [&str; 30] = [
    "group",
    "generator",
    "split",
    "horizon",
    "step",
    "x_m",
    "y_m",
    "theta_rad",
    "i_r_a",
    "omega_r_radps",
    "e_r_rad",
    "i_l_a",
    "omega_l_radps",
    "e_l_rad",
    "x_t_m",
    "y_t_m",
    "theta_t_rad",
    "v_t_mps",
    "omega_t_radps",
    "e_d_sq_m2",
    "e_a",
    "f_omega_r_radps",
    "f_omega_l_radps",
    "f_v_t_mps",
    "f_omega_t_radps",
    "omega_dr_radps",
    "omega_dl_radps",
    "solve_time_s",
    "iterations",
    "converged",
];

/// The float columns of a sample, in column order (state, target, features, inputs, time).
fn floats(s: &Sample) -> impl Iterator<Item = f64> + '_ {
    s.state
        .iter()
        .chain(&s.target)
        .chain(&s.features)
        .copied()
        .chain([s.omega_dr_radps, s.omega_dl_radps, s.solve_time_s])
}

/// Writes `ds` in the format above. A non-finite value is refused (`Invalid`): the reader
/// would reject it.
pub fn write_csv(ds: &Dataset, w: &mut impl Write) -> Result<(), AllocatorError> {
    let meta = serde_json::to_string(&ds.meta)
        .map_err(|e| AllocatorError::invalid("meta", e.to_string()))?;
    writeln!(w, "{VERSION_PREFIX}{DATASET_VERSION}")?;
    writeln!(w, "{META_PREFIX}{meta}")?;
    writeln!(w, "{}", COLUMNS.join(","))?;
    let mut line = String::new();
    for (i, s) in ds.samples.iter().enumerate() {
        use std::fmt::Write as _;
        line.clear();
        let _ = write!(
            line,
            "{},{},{},{},{}",
            s.group,
            s.generator.as_str(),
            s.split.as_str(),
            s.horizon,
            s.step
        );
        for v in floats(s) {
            if !v.is_finite() {
                return Err(AllocatorError::invalid(
                    "sample",
                    format!("sample {i} has a non-finite value {v}"),
                ));
            }
            let _ = write!(line, ",{v}");
        }
        let _ = write!(line, ",{},{}", s.iterations, u8::from(s.converged));
        writeln!(w, "{line}")?;
    }
    Ok(())
}

fn csv_err(line: usize, reason: impl Into<String>) -> AllocatorError {
    AllocatorError::Csv {
        line,
        reason: reason.into(),
    }
}

/// Numbered lines (from 1), CR stripped, invalid UTF-8 as a dataset error.
fn numbered_lines(
    r: impl BufRead,
) -> impl Iterator<Item = Result<(usize, String), AllocatorError>> {
    r.lines().enumerate().map(|(i, l)| {
        let no = i + 1;
        match l {
            Ok(mut s) => {
                if s.ends_with('\r') {
                    s.pop();
                }
                Ok((no, s))
            }
            Err(e) if e.kind() == std::io::ErrorKind::InvalidData => {
                Err(csv_err(no, "not valid UTF-8"))
            }
            Err(e) => Err(AllocatorError::Io(e)),
        }
    })
}

fn next_line(
    lines: &mut impl Iterator<Item = Result<(usize, String), AllocatorError>>,
    what: &str,
    expected_no: usize,
) -> Result<(usize, String), AllocatorError> {
    lines
        .next()
        .unwrap_or_else(|| Err(csv_err(expected_no, format!("missing {what}"))))
}

/// The version line and the metadata line.
fn read_head(
    lines: &mut impl Iterator<Item = Result<(usize, String), AllocatorError>>,
) -> Result<DatasetMeta, AllocatorError> {
    let (no, l) = next_line(lines, "version line", 1)?;
    let found = l
        .strip_prefix(VERSION_PREFIX)
        .ok_or_else(|| csv_err(no, format!("expected `{VERSION_PREFIX}<version>`")))?;
    let found: u32 = found
        .parse()
        .map_err(|_| csv_err(no, format!("bad version `{found}`")))?;
    if found != DATASET_VERSION {
        return Err(AllocatorError::UnsupportedVersion {
            what: "dataset",
            found,
            supported: DATASET_VERSION,
        });
    }

    let (no, l) = next_line(lines, "metadata line", 2)?;
    let json = l
        .strip_prefix(META_PREFIX)
        .ok_or_else(|| csv_err(no, format!("expected `{META_PREFIX}<json>`")))?;
    let meta: DatasetMeta =
        serde_json::from_str(json).map_err(|e| csv_err(no, format!("metadata: {e}")))?;
    if meta.version != DATASET_VERSION {
        return Err(csv_err(
            no,
            format!(
                "metadata version {} differs from the file's {DATASET_VERSION}",
                meta.version
            ),
        ));
    }
    Ok(meta)
}

/// Only the metadata of a dataset file (two lines read): to decide whether it can be reused
/// without parsing its samples.
pub fn read_csv_meta(r: impl BufRead) -> Result<DatasetMeta, AllocatorError> {
    read_head(&mut numbered_lines(r))
}

/// Reads a dataset written by [`write_csv`] (strict; see the module docs).
pub fn read_csv(r: impl BufRead) -> Result<Dataset, AllocatorError> {
    let mut lines = numbered_lines(r);
    let meta = read_head(&mut lines)?;

    let (no, l) = next_line(&mut lines, "header", 3)?;
    if l != COLUMNS.join(",") {
        return Err(csv_err(no, "header differs from the expected columns"));
    }

    let mut samples = Vec::new();
    for item in lines {
        let (no, l) = item?;
        samples.push(parse_row(&l).map_err(|reason| csv_err(no, reason))?);
    }
    Ok(Dataset { meta, samples })
}

fn parse_row(l: &str) -> Result<Sample, String> {
    let fields: Vec<&str> = l.split(',').collect();
    if fields.len() != COLUMNS.len() {
        return Err(format!(
            "{} columns, expected {}",
            fields.len(),
            COLUMNS.len()
        ));
    }
    let int = |i: usize| -> Result<u64, String> {
        fields[i]
            .parse::<u64>()
            .map_err(|_| format!("{}: `{}` is not an unsigned integer", COLUMNS[i], fields[i]))
    };
    let u32_at = |i: usize| -> Result<u32, String> {
        u32::try_from(int(i)?).map_err(|_| format!("{}: `{}` out of range", COLUMNS[i], fields[i]))
    };
    let float = |i: usize| -> Result<f64, String> {
        match fields[i].parse::<f64>() {
            Ok(v) if v.is_finite() => Ok(v),
            _ => Err(format!(
                "{}: `{}` is not a finite number",
                COLUMNS[i], fields[i]
            )),
        }
    };
    let generator = match fields[1] {
        "random" => Generator::Random,
        "educated" => Generator::Educated,
        "closed_loop" => Generator::ClosedLoop,
        g => return Err(format!("generator: unknown `{g}`")),
    };
    let split = match fields[2] {
        "train" => Split::Train,
        "validation" => Split::Validation,
        s => return Err(format!("split: unknown `{s}`")),
    };
    let horizon =
        u16::try_from(int(3)?).map_err(|_| format!("horizon: `{}` out of range", fields[3]))?;
    let mut fl = [0.0; 23];
    for (k, v) in fl.iter_mut().enumerate() {
        *v = float(5 + k)?;
    }
    let converged = match fields[29] {
        "0" => false,
        "1" => true,
        c => return Err(format!("converged: `{c}` is not 0 or 1")),
    };
    let mut state = [0.0; 9];
    state.copy_from_slice(&fl[..9]);
    let mut target = [0.0; 5];
    target.copy_from_slice(&fl[9..14]);
    let mut features = [0.0; 6];
    features.copy_from_slice(&fl[14..20]);
    Ok(Sample {
        group: u32_at(0)?,
        generator,
        split,
        horizon,
        step: u32_at(4)?,
        state,
        target,
        features,
        omega_dr_radps: fl[20],
        omega_dl_radps: fl[21],
        solve_time_s: fl[22],
        iterations: u32_at(28)?,
        converged,
    })
}
