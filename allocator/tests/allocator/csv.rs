//! The dataset's CSV format (`csv` module): round trip, refusals, and a reader that never
//! panics.

use atoc_allocator::csv::{COLUMNS, read_csv, write_csv};
use atoc_allocator::generate::generate;
use atoc_allocator::{AllocatorError, Dataset};
use proptest::prelude::*;

use crate::common::{ctx, small_cfg, trajectory, wall_clock};

fn small_dataset() -> Dataset {
    let traj = trajectory();
    let clock = wall_clock();
    let mut ds = generate(&small_cfg(), &ctx(&traj, &clock, 2)).unwrap();
    ds.meta.notes = "machine \"x\", line\nbreak, comma; ünïcode".into();
    // Awkward floats: negative zero, subnormal, extremes.
    ds.samples[0].state[5] = -0.0;
    ds.samples[0].state[8] = 5e-324;
    ds.samples[1].state[5] = f64::MAX;
    ds.samples[1].state[8] = -1.0 / 3.0;
    ds.samples[2].solve_time_s = 1.234_567_890_123_456_7e-7;
    ds
}

fn to_text(ds: &Dataset) -> String {
    let mut buf = Vec::new();
    write_csv(ds, &mut buf).unwrap();
    String::from_utf8(buf).unwrap()
}

#[test]
fn csv_round_trip_is_bit_exact() {
    let ds = small_dataset();
    let text = to_text(&ds);
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(lines[0], "# atoc-dataset 1");
    assert!(lines[1].starts_with("# meta {"));
    assert_eq!(lines[2], COLUMNS.join(","));
    assert_eq!(lines.len(), 3 + ds.samples.len());
    assert!(lines[3..].iter().all(|l| l.split(',').count() == 30));
    let back = read_csv(text.as_bytes()).unwrap();
    assert_eq!(back, ds);
    assert_eq!(back.samples[0].state[5].to_bits(), (-0.0f64).to_bits());
    // CRLF line endings read the same.
    let crlf = text.replace('\n', "\r\n");
    assert_eq!(read_csv(crlf.as_bytes()).unwrap(), ds);
    // An empty dataset round-trips too.
    let empty = Dataset {
        samples: vec![],
        ..ds.clone()
    };
    assert_eq!(read_csv(to_text(&empty).as_bytes()).unwrap(), empty);
}

#[test]
fn csv_writer_refuses_non_finite() {
    let mut ds = small_dataset();
    ds.samples[3].omega_dl_radps = f64::NAN;
    let mut buf = Vec::new();
    assert!(matches!(
        write_csv(&ds, &mut buf),
        Err(AllocatorError::Invalid { .. })
    ));
}

fn csv_line_err(text: &str) -> usize {
    match read_csv(text.as_bytes()) {
        Err(AllocatorError::Csv { line, .. }) => line,
        other => panic!("expected a Csv error, got {other:?}"),
    }
}

#[test]
fn csv_rejects_malformed_input() {
    let text = to_text(&small_dataset());
    let lines: Vec<String> = text.lines().map(String::from).collect();
    let with = |i: usize, l: &str| {
        let mut v = lines.clone();
        v[i] = l.to_string();
        v.join("\n") + "\n"
    };
    // Version.
    assert!(matches!(
        read_csv(with(0, "# atoc-dataset 2").as_bytes()),
        Err(AllocatorError::UnsupportedVersion {
            found: 2,
            supported: 1,
            ..
        })
    ));
    assert_eq!(csv_line_err(&with(0, "# atoc-dataset x")), 1);
    assert_eq!(csv_line_err(&with(0, "atoc-dataset 1")), 1);
    // Metadata.
    assert_eq!(csv_line_err(&with(1, "# meta {}")), 2);
    assert_eq!(
        csv_line_err(&with(
            1,
            &lines[1].replace("\"version\":1", "\"version\":3")
        )),
        2
    );
    assert_eq!(csv_line_err(&with(1, &lines[1][2..])), 2);
    assert_eq!(
        csv_line_err(&with(
            1,
            &format!("{},\"extra\":1}}", &lines[1][..lines[1].len() - 1])
        )),
        2
    );
    // Header.
    assert_eq!(csv_line_err(&with(2, &lines[2].replace("x_m", "x"))), 3);
    assert_eq!(csv_line_err(&with(2, &(lines[2].clone() + ",more"))), 3);
    // Rows.
    let row = &lines[5];
    let cols: Vec<&str> = row.split(',').collect();
    let set = |c: usize, v: &str| {
        let mut cs = cols.clone();
        cs[c] = v;
        with(5, &cs.join(","))
    };
    assert_eq!(csv_line_err(&with(5, &(row.clone() + ",1"))), 6);
    assert_eq!(csv_line_err(&with(5, &cols[..29].join(","))), 6);
    assert_eq!(csv_line_err(&with(5, "")), 6);
    assert_eq!(csv_line_err(&set(7, "abc")), 6);
    assert_eq!(csv_line_err(&set(7, "NaN")), 6);
    assert_eq!(csv_line_err(&set(7, "inf")), 6);
    assert_eq!(csv_line_err(&set(7, "")), 6);
    assert_eq!(csv_line_err(&set(0, "-1")), 6);
    assert_eq!(csv_line_err(&set(0, "4294967296")), 6);
    assert_eq!(csv_line_err(&set(1, "Random")), 6);
    assert_eq!(csv_line_err(&set(2, "test")), 6);
    assert_eq!(csv_line_err(&set(3, "70000")), 6);
    assert_eq!(csv_line_err(&set(28, "1.5")), 6);
    assert_eq!(csv_line_err(&set(29, "2")), 6);
    assert_eq!(csv_line_err(&set(29, "true")), 6);
    // Truncated files.
    assert_eq!(csv_line_err(""), 1);
    assert_eq!(csv_line_err(&(lines[0].clone() + "\n")), 2);
    assert_eq!(csv_line_err(&lines[..2].join("\n")), 3);
    let cut = &text[..text.len() - 40];
    assert_eq!(csv_line_err(cut), lines.len());
    // Not UTF-8.
    let mut bytes = text.clone().into_bytes();
    let at = bytes.len() - 10;
    bytes[at] = 0xff;
    assert!(
        matches!(read_csv(&bytes[..]), Err(AllocatorError::Csv { line, .. }) if line == lines.len())
    );
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn csv_reader_never_panics_on_bytes(bytes in proptest::collection::vec(any::<u8>(), 0..400)) {
        let _ = read_csv(&bytes[..]);
        let mut with_head = b"# atoc-dataset 1\n".to_vec();
        with_head.extend(&bytes);
        let _ = read_csv(&with_head[..]);
    }

    #[test]
    fn csv_reader_never_panics_on_mutations(
        edits in proptest::collection::vec((any::<prop::sample::Index>(), any::<u8>()), 1..8),
        cut in any::<prop::sample::Index>(),
    ) {
        let text = mutation_base();
        let mut bytes = text.as_bytes().to_vec();
        for (at, b) in edits {
            let i = at.index(bytes.len());
            bytes[i] = b;
        }
        let _ = read_csv(&bytes[..]);
        let _ = read_csv(&bytes[..cut.index(bytes.len())]);
    }
}

/// A small, valid CSV (a handful of rows) for the mutation property.
fn mutation_base() -> &'static str {
    static BASE: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    BASE.get_or_init(|| {
        let mut ds = small_dataset();
        ds.samples.truncate(4);
        to_text(&ds)
    })
}
