//! `oats-draw`: the one drawing kit of every OATS chart (the report's five, `oats plan --svg`,
//! `oats predict --svg`), written as plain SVG text. Its main type is [`Frame`]: a data range
//! mapped onto a pixel box, with axes (round-numbered ticks, their units), a legend inside the
//! frame and a scale bar for maps; [`polyline`] and [`dots`] draw series into it, and
//! [`escape`] is applied to every text and attribute value a caller passes.
//!
//! Hand-written rather than `plotters`: its SVG backend writes no `class` or `data-*`
//! attributes (the tests read charts by them), has no contours, and rounds to integer pixels;
//! a few small charts need a few hundred lines here, the output stays readable (and testable)
//! text, and the build gains no font or image dependencies.

use std::fmt::Write as _;

/// `text` as XML character data or an attribute value: a title holding a path with `&` or
/// `<` must not make the SVG one no viewer opens.
pub fn escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// Ticks at 1, 2 or 5 × 10^k that cover `[lo, hi]`, about `n` of them.
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo || n == 0 {
        return vec![lo];
    }
    let raw = (hi - lo) / n as f64;
    let magnitude = 10f64.powf(raw.log10().floor());
    let ticks = |step: f64| {
        let (first, last) = ((lo / step).ceil() as i64, (hi / step).floor() as i64);
        (first..=last).map(|i| i as f64 * step).collect::<Vec<_>>()
    };
    // Of the round steps near the raw one, the one whose tick count is nearest `n` (the
    // finer one on a tie).
    [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| ticks(m * magnitude))
        .min_by_key(|t| t.len().abs_diff(n))
        .unwrap_or_default()
}

/// A tick's label: no more decimals than the step needs.
fn label(v: f64, step: f64) -> String {
    let decimals = if step >= 1.0 {
        0
    } else {
        (-step.log10()).ceil() as usize
    };
    format!("{v:.decimals$}")
}

/// How an axis labels its ticks.
#[derive(Clone, Copy)]
pub enum Scale {
    /// Ticks at round steps, labelled with their values.
    Linear,
    /// The values are log10 of the quantity: ticks at the powers of ten, labelled as such.
    Log10,
}

/// A plotting area: the data range and the pixel box it fills.
pub struct Frame {
    /// Data range on the x axis: (min, max), in the data's units.
    pub x: (f64, f64),
    /// Data range on the y axis: (min, max), in the data's units.
    pub y: (f64, f64),
    /// Pixel box: left, top, right, bottom.
    pub px: (f64, f64, f64, f64),
}

impl Frame {
    /// Pixel x of data value `x` (left edge at `x.0`).
    pub fn px(&self, x: f64) -> f64 {
        let (l, _, r, _) = self.px;
        l + (x - self.x.0) / (self.x.1 - self.x.0).max(1e-12) * (r - l)
    }

    /// Pixel y of data value `y` (SVG's y grows downwards: `y.0` is at the bottom edge).
    pub fn py(&self, y: f64) -> f64 {
        let (_, t, _, b) = self.px;
        b - (y - self.y.0) / (self.y.1 - self.y.0).max(1e-12) * (b - t)
    }

    /// The frame, light grid lines at the ticks, tick labels, and the axis titles (units in
    /// them, e.g. "t (s)").
    pub fn axes(&self, s: &mut String, xlabel: &str, ylabel: &str, xscale: Scale) {
        let (l, t, r, b) = self.px;
        let _ = write!(
            s,
            r##"<rect class="frame" x="{l:.1}" y="{t:.1}" width="{:.1}" height="{:.1}" fill="none" stroke="#000"/>"##,
            r - l,
            b - t
        );
        let xt = match xscale {
            Scale::Linear => nice_ticks(self.x.0, self.x.1, 6),
            Scale::Log10 => (self.x.0.ceil() as i64..=self.x.1.floor() as i64)
                .map(|e| e as f64)
                .collect(),
        };
        let xstep = xt.windows(2).map(|w| w[1] - w[0]).next().unwrap_or(1.0);
        for v in &xt {
            let x = self.px(*v);
            let text = match xscale {
                Scale::Linear => label(*v, xstep),
                Scale::Log10 => power_of_ten(*v),
            };
            let _ = write!(
                s,
                r##"<line x1="{x:.1}" y1="{t:.1}" x2="{x:.1}" y2="{b:.1}" stroke="#eee"/><line class="tick" x1="{x:.1}" y1="{b:.1}" x2="{x:.1}" y2="{:.1}" stroke="#000"/><text x="{x:.1}" y="{:.1}" text-anchor="middle">{text}</text>"##,
                b + 4.0,
                b + 16.0
            );
        }
        let yt = nice_ticks(self.y.0, self.y.1, 5);
        let ystep = yt.windows(2).map(|w| w[1] - w[0]).next().unwrap_or(1.0);
        for v in &yt {
            let y = self.py(*v);
            let _ = write!(
                s,
                r##"<line x1="{l:.1}" y1="{y:.1}" x2="{r:.1}" y2="{y:.1}" stroke="#eee"/><line class="tick" x1="{:.1}" y1="{y:.1}" x2="{l:.1}" y2="{y:.1}" stroke="#000"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
                l - 4.0,
                l - 6.0,
                y + 4.0,
                label(*v, ystep)
            );
        }
        let _ = write!(
            s,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">{}</text><text transform="translate({:.1},{:.1}) rotate(-90)" text-anchor="middle">{}</text>"#,
            (l + r) / 2.0,
            b + 34.0,
            escape(xlabel),
            l - 40.0,
            (t + b) / 2.0,
            escape(ylabel)
        );
    }

    /// A legend inside the frame's top right corner: a swatch and a name per entry.
    pub fn legend(&self, s: &mut String, entries: &[(&str, &str)]) {
        if entries.is_empty() {
            return;
        }
        let (_, t, r, _) = self.px;
        let width = 24.0 + 7.0 * entries.iter().map(|e| e.0.len()).max().unwrap_or(0) as f64;
        let (x, y) = (r - width - 8.0, t + 8.0);
        let _ = write!(
            s,
            r##"<g class="legend"><rect x="{x:.1}" y="{y:.1}" width="{width:.1}" height="{:.1}" fill="#fff" fill-opacity="0.9" stroke="#999"/>"##,
            8.0 + 15.0 * entries.len() as f64
        );
        for (i, (name, colour)) in entries.iter().enumerate() {
            let row = y + 13.0 + 15.0 * i as f64;
            let _ = write!(
                s,
                r#"<line x1="{:.1}" y1="{:.1}" x2="{:.1}" y2="{:.1}" stroke="{colour}" stroke-width="3"/><text x="{:.1}" y="{:.1}">{}</text>"#,
                x + 5.0,
                row - 4.0,
                x + 17.0,
                row - 4.0,
                x + 21.0,
                row,
                escape(name)
            );
        }
        s.push_str("</g>");
    }

    /// A scale bar in the frame's top left corner: a round length in metres, about a fifth of
    /// the frame's width.
    pub fn scale_bar(&self, s: &mut String) {
        let (l, t, r, _) = self.px;
        let metres_per_px = (self.x.1 - self.x.0) / (r - l);
        let length = round_down(metres_per_px * (r - l) / 5.0);
        let width = length / metres_per_px;
        let (x, y) = (l + 12.0, t + 24.0);
        let _ = write!(
            s,
            r##"<g class="scale"><line x1="{x:.1}" y1="{y:.1}" x2="{:.1}" y2="{y:.1}" stroke="#000" stroke-width="3"/><text x="{:.1}" y="{:.1}" text-anchor="middle">{} m</text></g>"##,
            x + width,
            x + width / 2.0,
            y - 5.0,
            label(length, length)
        );
    }
}

/// The opening of an SVG document `w` × `h` pixels on a white ground (close it with
/// `</svg>`).
pub fn open_svg(s: &mut String, w: f64, h: f64) {
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w}" height="{h}" viewBox="0 0 {w} {h}" font-family="sans-serif" font-size="12">"#
    );
    let _ = writeln!(s, r##"<rect width="100%" height="100%" fill="#ffffff"/>"##);
}

/// A line through the pixel points `pts`, of `class` (escaped), if it has two points or more.
pub fn polyline(s: &mut String, pts: &[(f64, f64)], colour: &str, class: &str) {
    if pts.len() < 2 {
        return;
    }
    let p: Vec<String> = pts.iter().map(|(x, y)| format!("{x:.1},{y:.1}")).collect();
    let _ = writeln!(
        s,
        r#"<polyline class="{}" fill="none" stroke="{}" stroke-width="1.5" points="{}"/>"#,
        escape(class),
        escape(colour),
        p.join(" ")
    );
}

/// A dot at each pixel point of `pts`, in one group of `class` (escaped).
pub fn dots(s: &mut String, pts: &[(f64, f64)], colour: &str, class: &str) {
    let _ = writeln!(
        s,
        r#"<g class="{}" fill="{}">"#,
        escape(class),
        escape(colour)
    );
    for (x, y) in pts {
        let _ = writeln!(s, r#"<circle cx="{x:.1}" cy="{y:.1}" r="1.6"/>"#);
    }
    let _ = writeln!(s, "</g>");
}

/// The largest 1, 2 or 5 × 10^k not above `v` (> 0).
fn round_down(v: f64) -> f64 {
    let magnitude = 10f64.powf(v.log10().floor());
    [5.0, 2.0, 1.0]
        .iter()
        .map(|m| m * magnitude)
        .find(|c| *c <= v)
        .unwrap_or(magnitude)
}

/// 10^e as a label: 1, 10, 100, 1k, …
fn power_of_ten(e: f64) -> String {
    match e as i64 {
        e if e < 3 => format!("{}", 10i64.pow(e.max(0) as u32)),
        e if e < 6 => format!("{}k", 10i64.pow((e - 3) as u32)),
        e => format!("1e{e}"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_is_escaped_for_xml() {
        assert_eq!(
            escape(r#"a & <b> "c" 'd'"#),
            "a &amp; &lt;b&gt; &quot;c&quot; &apos;d&apos;"
        );
        assert_eq!(escape("t (s)"), "t (s)");
    }

    #[test]
    fn a_chart_whose_every_text_holds_xml_characters_still_parses() {
        let nasty = r#"a&b <c> "d" 'e'"#;
        let f = Frame {
            x: (0.0, 1.0),
            y: (0.0, 1.0),
            px: (60.0, 20.0, 300.0, 200.0),
        };
        let mut s = String::new();
        open_svg(&mut s, 320.0, 240.0);
        let _ = write!(s, "<text>{}</text>", escape(nasty));
        f.axes(&mut s, nasty, nasty, Scale::Linear);
        f.legend(&mut s, &[(nasty, "#00f")]);
        polyline(&mut s, &[(60.0, 200.0), (300.0, 20.0)], "#00f", nasty);
        dots(&mut s, &[(100.0, 100.0)], "#f00", nasty);
        s.push_str("</svg>");
        let doc = roxmltree::Document::parse(&s).unwrap_or_else(|e| panic!("{e}: {s}"));
        let texts: Vec<&str> = doc
            .descendants()
            .filter(|n| n.has_tag_name("text"))
            .filter_map(|n| n.text())
            .collect();
        assert!(
            texts.iter().filter(|t| **t == nasty).count() >= 4,
            "{texts:?}"
        );
        let line = doc
            .descendants()
            .find(|n| n.has_tag_name("polyline"))
            .unwrap();
        assert_eq!(line.attribute("class"), Some(nasty));
    }

    #[test]
    fn ticks_are_round_and_inside_the_range() {
        assert_eq!(
            nice_ticks(0.0, 120.0, 6),
            [0.0, 20.0, 40.0, 60.0, 80.0, 100.0, 120.0]
        );
        assert_eq!(nice_ticks(0.0, 20.51, 5), [0.0, 5.0, 10.0, 15.0, 20.0]);
        let t = nice_ticks(-3.3, 7.9, 5);
        assert!(t.iter().all(|v| *v >= -3.3 && *v <= 7.9), "{t:?}");
        assert_eq!(t, [-2.0, 0.0, 2.0, 4.0, 6.0]);
        assert_eq!(nice_ticks(0.0, 0.03, 3), [0.0, 0.01, 0.02, 0.03]);
        assert_eq!(nice_ticks(5.0, 5.0, 4), [5.0]);
    }

    #[test]
    fn labels_have_the_decimals_their_step_needs() {
        assert_eq!(label(20.0, 20.0), "20");
        assert_eq!(label(0.25, 0.05), "0.25");
        assert_eq!(power_of_ten(0.0), "1");
        assert_eq!(power_of_ten(2.0), "100");
        assert_eq!(power_of_ten(4.0), "10k");
        assert_eq!(round_down(16.3), 10.0);
        assert_eq!(round_down(27.0), 20.0);
        assert_eq!(round_down(0.7), 0.5);
    }

    #[test]
    fn the_frame_maps_the_range_onto_its_box() {
        let f = Frame {
            x: (0.0, 10.0),
            y: (0.0, 5.0),
            px: (50.0, 20.0, 150.0, 120.0),
        };
        assert_eq!((f.px(0.0), f.px(10.0)), (50.0, 150.0));
        assert_eq!((f.py(0.0), f.py(5.0)), (120.0, 20.0));
        let mut s = String::new();
        f.axes(&mut s, "t (s)", "z (m)", Scale::Linear);
        f.legend(&mut s, &[("altitude", "#00f")]);
        assert!(s.contains(">t (s)<") && s.contains(">z (m)<") && s.contains("class=\"legend\""));
        assert!(s.matches("class=\"tick\"").count() >= 6);
    }
}
