//! The scatter SVG: well-formed, one circle per finite point inside the viewBox and its
//! panel, NaN points counted, empty panels drawn, text escaped.

use atoc_allocator::svg::{Panel, escape_xml, scatter_svg};

/// Checks that tags nest and close (a minimal XML well-formedness check: no comments, CDATA
/// or processing instructions are emitted) and that every `&` starts an entity. Returns the
/// element names in document order.
fn check_well_formed(svg: &str) -> Vec<String> {
    let mut stack: Vec<String> = Vec::new();
    let mut names = Vec::new();
    let mut rest = svg;
    while let Some(start) = rest.find('<') {
        let text = &rest[..start];
        check_text(text);
        let end = rest[start..].find('>').expect("unclosed tag") + start;
        let tag = &rest[start + 1..end];
        assert!(!tag.contains('<'), "'<' inside a tag: {tag}");
        if let Some(name) = tag.strip_prefix('/') {
            assert_eq!(
                stack.pop().as_deref(),
                Some(name.trim()),
                "mismatched </{name}>"
            );
        } else {
            let name: String = tag
                .chars()
                .take_while(|c| !c.is_whitespace() && *c != '/')
                .collect();
            assert!(!name.is_empty(), "empty tag name");
            check_attrs(tag);
            names.push(name.clone());
            if !tag.ends_with('/') {
                stack.push(name);
            }
        }
        rest = &rest[end + 1..];
    }
    check_text(rest);
    assert!(stack.is_empty(), "unclosed: {stack:?}");
    assert_eq!(names.first().map(String::as_str), Some("svg"));
    names
}

fn check_text(text: &str) {
    assert!(!text.contains('>'), "raw '>' in text: {text}");
    for (i, _) in text.match_indices('&') {
        let ent = &text[i..];
        assert!(
            ["&amp;", "&lt;", "&gt;", "&quot;", "&apos;"]
                .iter()
                .any(|e| ent.starts_with(e)),
            "bare '&' in {text}"
        );
    }
}

/// Attribute values are double-quoted and contain no quote.
fn check_attrs(tag: &str) {
    assert_eq!(tag.matches('"').count() % 2, 0, "unbalanced quotes: {tag}");
    for v in tag.split('"').skip(1).step_by(2) {
        check_text(v);
    }
}

/// Numeric value of `name="…"` in every tag named `tag`.
fn attr_values(svg: &str, tag: &str, name: &str) -> Vec<f64> {
    let open = format!("<{tag} ");
    let key = format!(" {name}=\"");
    svg.match_indices(&open)
        .map(|(i, _)| {
            let t = &svg[i..i + svg[i..].find('>').unwrap()];
            let j = t.find(&key).unwrap_or_else(|| panic!("no {name} in {t}")) + key.len();
            t[j..j + t[j..].find('"').unwrap()].parse().unwrap()
        })
        .collect()
}

fn view_box(svg: &str) -> [f64; 4] {
    let i = svg.find("viewBox=\"").unwrap() + 9;
    let v: Vec<f64> = svg[i..i + svg[i..].find('"').unwrap()]
        .split(' ')
        .map(|s| s.parse().unwrap())
        .collect();
    [v[0], v[1], v[2], v[3]]
}

fn line(n: usize, slope: f64, offset: f64) -> Vec<(f64, f64)> {
    (0..n)
        .map(|i| {
            let t = i as f64 / n as f64;
            (t, slope * t + offset + 0.01 * (i as f64).sin())
        })
        .collect()
}

#[test]
fn panels_are_well_formed_with_one_circle_per_point_inside_the_view_box() {
    let a = line(50, 1.0, 0.0);
    let b: Vec<(f64, f64)> = line(30, 2.0, -5.0)
        .iter()
        .map(|&(t, y)| (1e-3 * t, 1e-3 * y))
        .collect();
    let c = line(7, -3.0, 100.0);
    let panels = [
        Panel {
            title: "ω_dr",
            unit: "rad/s",
            points: &a,
        },
        Panel {
            title: "T",
            unit: "ms",
            points: &b,
        },
        Panel {
            title: "far",
            unit: "-",
            points: &c,
        },
    ];
    let svg = scatter_svg("N = 10", &panels);
    let names = check_well_formed(&svg);
    assert_eq!(names.iter().filter(|n| *n == "circle").count(), 50 + 30 + 7);

    let [x0, y0, w, h] = view_box(&svg);
    assert_eq!((x0, y0), (0.0, 0.0));
    let (cx, cy) = (
        attr_values(&svg, "circle", "cx"),
        attr_values(&svg, "circle", "cy"),
    );
    assert!(cx.iter().all(|&x| x > 0.0 && x < w), "{cx:?}");
    assert!(cy.iter().all(|&y| y > 0.0 && y < h), "{cy:?}");
    // Panels side by side: the points of panel k lie in the k-th third of the width.
    let (ranges, mut at) = ([50usize, 30, 7], 0);
    for (k, n) in ranges.into_iter().enumerate() {
        let third = w / 3.0;
        assert!(
            cx[at..at + n]
                .iter()
                .all(|&x| x > k as f64 * third && x < (k + 1) as f64 * third)
        );
        at += n;
    }
    // Every text and line is inside the view box too.
    for tag in ["text", "rect"] {
        assert!(
            attr_values(&svg, tag, "x")
                .iter()
                .all(|&x| (0.0..=w).contains(&x))
        );
        assert!(
            attr_values(&svg, tag, "y")
                .iter()
                .all(|&y| (0.0..=h).contains(&y))
        );
    }
    for a in ["x1", "x2"] {
        assert!(
            attr_values(&svg, "line", a)
                .iter()
                .all(|&x| (0.0..=w).contains(&x))
        );
    }
    for a in ["y1", "y2"] {
        assert!(
            attr_values(&svg, "line", a)
                .iter()
                .all(|&y| (0.0..=h).contains(&y))
        );
    }
    assert!(svg.contains("true [rad/s]") && svg.contains("predicted [ms]"));
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
}

#[test]
fn points_on_y_equals_x_lie_on_the_drawn_diagonal() {
    let pts: Vec<(f64, f64)> = (0..=10).map(|i| (i as f64, i as f64)).collect();
    let svg = scatter_svg(
        "diag",
        &[Panel {
            title: "p",
            unit: "u",
            points: &pts,
        }],
    );
    // The dashed y = x line is the only one with a dash pattern.
    let i = svg.find("stroke-dasharray").unwrap();
    let t = &svg[svg[..i].rfind("<line").unwrap()..i];
    let get = |k: &str| -> f64 {
        let j = t.find(&format!("{k}=\"")).unwrap() + k.len() + 2;
        t[j..j + t[j..].find('"').unwrap()].parse().unwrap()
    };
    let (x1, y1, x2, y2) = (get("x1"), get("y1"), get("x2"), get("y2"));
    let cx = attr_values(&svg, "circle", "cx");
    let cy = attr_values(&svg, "circle", "cy");
    for (x, y) in cx.iter().zip(&cy) {
        // Distance from the segment's line, in pixels (coordinates are printed to 0.01).
        let cross = (x2 - x1) * (y - y1) - (y2 - y1) * (x - x1);
        let d = cross.abs() / (x2 - x1).hypot(y2 - y1);
        assert!(d < 0.05, "({x}, {y}) is {d} px off the diagonal");
    }
    // The diagonal goes up to the right (SVG y grows downwards).
    assert!(x2 > x1 && y2 < y1);
}

#[test]
fn non_finite_points_are_skipped_and_counted() {
    let pts = [
        (0.0, 0.0),
        (f64::NAN, 1.0),
        (1.0, f64::INFINITY),
        (2.0, 2.5),
        (f64::NEG_INFINITY, f64::NAN),
    ];
    let svg = scatter_svg(
        "t",
        &[Panel {
            title: "p",
            unit: "u",
            points: &pts,
        }],
    );
    check_well_formed(&svg);
    assert_eq!(svg.matches("<circle").count(), 2);
    assert!(
        svg.contains("<desc>p: 2 points plotted, 3 skipped"),
        "{svg}"
    );
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
}

#[test]
fn empty_and_constant_panels_are_drawn() {
    let constant = [(0.0, 0.0); 4];
    let svg = scatter_svg(
        "t",
        &[
            Panel {
                title: "empty",
                unit: "u",
                points: &[],
            },
            Panel {
                title: "zero",
                unit: "u",
                points: &constant,
            },
            Panel {
                title: "big",
                unit: "u",
                points: &[(1e300, -1e300), (f64::MAX, 0.0)],
            },
        ],
    );
    check_well_formed(&svg);
    assert!(svg.contains("<desc>empty: 0 points plotted, 0 skipped"));
    assert!(svg.contains("no data"));
    assert!(svg.contains("<desc>zero: 4 points plotted, 0 skipped"));
    // Finite but unplottable (the range overflows): skipped, not drawn as NaN.
    assert!(
        svg.contains("<desc>big: 0 points plotted, 2 skipped"),
        "{svg}"
    );
    assert_eq!(svg.matches("<circle").count(), 4);
    assert!(!svg.contains("NaN") && !svg.contains("inf"));
    // No panel at all: just the title.
    let none = scatter_svg("only a title", &[]);
    check_well_formed(&none);
    assert!(none.contains("only a title") && !none.contains("<circle"));
}

#[test]
fn text_is_escaped() {
    let title = r#"N<10 & "T" > 'x'"#;
    let svg = scatter_svg(
        title,
        &[Panel {
            title: "a<b",
            unit: "s&ms",
            points: &[(1.0, 2.0)],
        }],
    );
    check_well_formed(&svg);
    assert!(svg.contains("N&lt;10 &amp; &quot;T&quot; &gt; &apos;x&apos;"));
    assert!(svg.contains("a&lt;b") && svg.contains("[s&amp;ms]"));
    assert!(!svg.contains(title));
    assert_eq!(escape_xml("\u{1}ok\n"), " ok\n");
}
