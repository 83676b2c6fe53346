//! The GP validation's scatter plots.

use atoc_plot::{Panel, write_scatter};

use crate::common::{png_size, svg_texts, temp_dir};

#[test]
fn panels_are_written_with_titles_axes_and_skips() {
    let dir = temp_dir("scatter");
    let good: Vec<(f64, f64)> = (0..50).map(|i| (i as f64, i as f64 + 0.5)).collect();
    let bad = [
        (1.0, 1.0),
        (f64::NAN, 1.0),
        (2.0, f64::INFINITY),
        (1e300, 1.0),
        (2.0, 2.5),
    ];
    let panels = [
        Panel {
            title: "ω_dr (N = 10)",
            unit: "rad/s",
            points: &good,
        },
        Panel {
            title: "T (N = 10)",
            unit: "s",
            points: &bad,
        },
        Panel {
            title: "empty",
            unit: "s",
            points: &[],
        },
    ];
    assert_eq!(panels[1].plotted(), [(1.0, 1.0), (2.0, 2.5)]);
    assert_eq!(panels[1].skipped(), 3);
    let [png, svg] =
        write_scatter(&dir, "validation_N10", "GP validation, N = 10", &panels).unwrap();
    assert_eq!(png, dir.join("validation_N10.png"));
    assert_eq!(png_size(&png), (3 * 440, 500));
    let texts = svg_texts(&svg);
    for want in [
        "GP validation, N = 10",
        "ω_dr (N = 10)",
        "T (N = 10)",
        "true [rad/s]",
        "predicted [s]",
        "3 points skipped (non-finite or too large)",
        "no data",
    ] {
        assert!(texts.iter().any(|t| t == want), "no {want:?} in {texts:?}");
    }
    // One dot per plotted point: 50 + 2.
    let text = std::fs::read_to_string(&svg).unwrap();
    let doc = roxmltree::Document::parse(&text).unwrap();
    let dots = doc
        .descendants()
        .filter(|n| n.has_tag_name("circle"))
        .count();
    assert_eq!(dots, 52);
    assert!(!text.contains("NaN") && !text.contains("inf"));
    let _ = std::fs::remove_dir_all(&dir);
}
