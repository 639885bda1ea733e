//! Drawing a [`Figure`] with plotters, as SVG text or a PNG image.
//!
//! Each panel is a chart with its legend beside it (never over the data);
//! the panels share the horizontal axis, which only the lowest one
//! captions. A series is a line in its palette colour; when several runs
//! are overlaid each run also has its marker, drawn along its lines and
//! in the legend. Text is laid out, and in a PNG drawn, with the bundled
//! font ([`super::font`]), so nothing depends on the system's fonts. A PNG
//! is drawn at twice its size and averaged down, which smooths its lines
//! (plotters draws them without anti-aliasing).

use plotters::coord::Shift;
use plotters::element::{DynElement, IntoDynElement};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::figure::{Figure, Panel};
use super::font::FAMILY;

/// Line colours (Tableau 10), used in turn.
const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// Markers along a line, per run, in turn.
#[derive(Clone, Copy)]
enum Marker {
    Circle,
    Triangle,
    Square,
    Cross,
}

const MARKERS: [Marker; 4] = [
    Marker::Circle,
    Marker::Triangle,
    Marker::Square,
    Marker::Cross,
];

/// Markers drawn along each line of an overlaid run.
const MARKS_PER_LINE: usize = 12;

/// The largest image drawn at twice its size (pixels of the PNG).
const SUPERSAMPLED_UP_TO: u64 = 16_000_000;

/// How a backend is drawn on: lengths in pixels of a figure drawn at 1×
/// scaled by `.0`; with `.1` each line segment on its own — plotters
/// joins a wide bitmap line's segments with unbounded miters, which spike
/// at sharp turns (an SVG viewer joins them itself).
#[derive(Clone, Copy)]
struct Scale(u32, bool);

impl Scale {
    fn px(self, n: u32) -> u32 {
        n * self.0
    }
    fn i(self, n: i32) -> i32 {
        n * self.0 as i32
    }
    fn font(self, size: u32) -> TextStyle<'static> {
        TextStyle::from((FAMILY, f64::from(self.px(size))).into_font())
    }
}

/// The figure as an SVG document of `size` pixels.
pub fn svg(figure: &Figure, size: (u32, u32)) -> Result<String, String> {
    let mut text = String::new();
    {
        let root = SVGBackend::with_string(&mut text, size).into_drawing_area();
        draw(&root, figure, Scale(1, false)).map_err(|e| e.to_string())?;
    }
    Ok(text)
}

/// The figure as a PNG image of `size` pixels (8-bit RGB).
pub fn png(figure: &Figure, size: (u32, u32)) -> Result<Vec<u8>, String> {
    let (w, h) = size;
    let scale = if u64::from(w) * u64::from(h) <= SUPERSAMPLED_UP_TO {
        2
    } else {
        1
    };
    let (sw, sh) = (w * scale, h * scale);
    let mut drawn = vec![0u8; sw as usize * sh as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut drawn, (sw, sh)).into_drawing_area();
        draw(&root, figure, Scale(scale, true)).map_err(|e| e.to_string())?;
    }
    let pixels = average_down(&drawn, (w, h), scale);
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, w, h);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    let mut writer = encoder.write_header().map_err(|e| e.to_string())?;
    writer
        .write_image_data(&pixels)
        .map_err(|e| e.to_string())?;
    writer.finish().map_err(|e| e.to_string())?;
    Ok(bytes)
}

/// The RGB image `drawn` at `scale` × `size`, averaged over each
/// `scale` × `scale` block to `size`.
fn average_down(drawn: &[u8], (w, h): (u32, u32), scale: u32) -> Vec<u8> {
    if scale == 1 {
        return drawn.to_vec();
    }
    let (w, h, s) = (w as usize, h as usize, scale as usize);
    let row = w * s * 3;
    let mut out = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            for c in 0..3 {
                let mut sum = 0u32;
                for dy in 0..s {
                    for dx in 0..s {
                        sum += u32::from(drawn[(y * s + dy) * row + (x * s + dx) * 3 + c]);
                    }
                }
                out[(y * w + x) * 3 + c] = ((sum + (s * s / 2) as u32) / (s * s) as u32) as u8;
            }
        }
    }
    out
}

type DrawResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

fn draw<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    figure: &Figure,
    scale: Scale,
) -> DrawResult<DB> {
    root.fill(&WHITE)?;
    let framed = root.margin(scale.px(10), scale.px(4), scale.px(4), scale.px(8));
    let body = framed.titled(&figure.title, scale.font(22))?;
    let (width, _) = body.dim_in_pixel();
    let legend_width = legend_width(&body, figure, scale)?.min(width * 2 / 5);
    let rows = body.split_evenly((figure.panels.len().max(1), 1));
    let last = figure.panels.len().saturating_sub(1);
    for (i, (panel, row)) in figure.panels.iter().zip(&rows).enumerate() {
        let (chart_area, legend_area) = row.split_horizontally(width - legend_width);
        let x_label = if i == last {
            figure.x_label.as_str()
        } else {
            ""
        };
        draw_panel(&chart_area, figure, panel, x_label, scale)?;
        draw_legend(&legend_area, panel, figure.runs > 1, scale)?;
    }
    root.present()
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    figure: &Figure,
    panel: &Panel,
    x_label: &str,
    scale: Scale,
) -> DrawResult<DB> {
    let (x0, x1) = figure.x_range;
    let (y0, y1) = panel.y_range;
    let mut chart = ChartBuilder::on(area)
        .margin(scale.px(12))
        .x_label_area_size(scale.px(44))
        .y_label_area_size(scale.px(84))
        .build_cartesian_2d(x0..x1, y0..y1)?;
    let x_tick = |v: &f64| tick_label(*v, x1 - x0);
    let y_tick = |v: &f64| tick_label(*v, y1 - y0);
    chart
        .configure_mesh()
        .x_desc(x_label)
        .y_desc(&panel.y_label)
        .x_label_formatter(&x_tick)
        .y_label_formatter(&y_tick)
        .label_style(scale.font(14))
        .axis_desc_style(scale.font(16))
        .set_all_tick_mark_size(scale.px(5))
        .axis_style(ShapeStyle::from(&BLACK).stroke_width(scale.px(1)))
        .bold_line_style(ShapeStyle::from(&RGBColor(214, 214, 214)).stroke_width(scale.px(1)))
        .light_line_style(ShapeStyle::from(&RGBColor(242, 242, 242)).stroke_width(scale.px(1)))
        .max_light_lines(4)
        .draw()?;
    for series in &panel.series {
        let style = line_style(series.colour, scale);
        for line in &series.lines {
            if scale.1 {
                let segments = line.windows(2).map(|w| PathElement::new(w.to_vec(), style));
                chart.draw_series(segments)?;
            } else {
                chart.draw_series(LineSeries::new(line.iter().copied(), style))?;
            }
            if figure.runs > 1 {
                let step = line.len().div_ceil(MARKS_PER_LINE).max(1);
                let marks = line.iter().copied().step_by(step).map(EmptyElement::at);
                let (r, t) = (scale.i(4), scale.i(5));
                // One arm per marker: a chart draws one element type at a time.
                match MARKERS[series.run % MARKERS.len()] {
                    Marker::Circle => {
                        chart.draw_series(marks.map(|c| c + Circle::new((0, 0), r, style)))?
                    }
                    Marker::Triangle => chart
                        .draw_series(marks.map(|c| c + TriangleMarker::new((0, 0), t, style)))?,
                    Marker::Square => chart.draw_series(
                        marks.map(|c| c + Rectangle::new([(-r, -r), (r, r)], style)),
                    )?,
                    Marker::Cross => {
                        chart.draw_series(marks.map(|c| c + Cross::new((0, 0), r, style)))?
                    }
                };
            }
        }
    }
    Ok(())
}

fn line_style(colour: usize, scale: Scale) -> ShapeStyle {
    ShapeStyle::from(&PALETTE[colour % PALETTE.len()]).stroke_width(scale.px(2))
}

/// A tick's label: at most six significant digits, no trailing zeros,
/// exponent form outside 0.001–100 000; a value within 10⁻⁹ of the axis's
/// `span` from zero is 0 (ticks are sums of steps, with rounding errors).
fn tick_label(v: f64, span: f64) -> String {
    let a = v.abs();
    if a <= 1e-9 * span.abs() || a == 0.0 {
        return "0".to_string();
    }
    if !(1e-3..1e5).contains(&a) {
        let text = format!("{v:.3e}");
        return match text.split_once('e') {
            Some((mantissa, exponent)) => format!(
                "{}e{exponent}",
                mantissa.trim_end_matches('0').trim_end_matches('.')
            ),
            None => text,
        };
    }
    let digits = (5 - a.log10().floor() as i32).clamp(0, 8) as usize;
    let text = format!("{v:.digits$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

/// `marker` centred on `at`, for a legend.
fn marker_element<'a, DB: DrawingBackend + 'a>(
    marker: Marker,
    at: (i32, i32),
    style: ShapeStyle,
    scale: Scale,
) -> DynElement<'a, DB, (i32, i32)> {
    let centre = EmptyElement::at(at);
    let (r, t) = (scale.i(4), scale.i(5));
    match marker {
        Marker::Circle => (centre + Circle::new((0, 0), r, style)).into_dyn(),
        Marker::Triangle => (centre + TriangleMarker::new((0, 0), t, style)).into_dyn(),
        Marker::Square => (centre + Rectangle::new([(-r, -r), (r, r)], style)).into_dyn(),
        Marker::Cross => (centre + Cross::new((0, 0), r, style)).into_dyn(),
    }
}

/// Legend rows and the line sample in front of a label, at 1×.
const LEGEND_ROW: i32 = 20;
const LEGEND_SAMPLE: i32 = 34;

/// The width of the legend column: the widest label, its sample and room.
fn legend_width<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    figure: &Figure,
    scale: Scale,
) -> Result<u32, DrawingAreaErrorKind<DB::ErrorType>> {
    let font = scale.font(14);
    let mut widest = 0;
    for series in figure.panels.iter().flat_map(|p| &p.series) {
        widest = widest.max(area.estimate_text_size(&series.label, &font)?.0);
    }
    Ok(widest + scale.px(LEGEND_SAMPLE as u32 + 24))
}

/// The legend of `panel` in `area`: a sample of each series' line (with
/// its run's marker when runs are overlaid) and its label; what does not
/// fit the panel's height is summed up in a last row.
fn draw_legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    panel: &Panel,
    markers: bool,
    scale: Scale,
) -> DrawResult<DB> {
    let (_, height) = area.dim_in_pixel();
    let row = scale.i(LEGEND_ROW);
    let rows = ((height as i32 - 2 * row) / row).max(1) as usize;
    let text = scale.font(14).pos(Pos::new(HPos::Left, VPos::Center));
    let shown = if panel.series.len() > rows {
        rows - 1
    } else {
        panel.series.len()
    };
    let (sample, gap) = (scale.i(LEGEND_SAMPLE), scale.i(4));
    for (i, series) in panel.series.iter().take(shown).enumerate() {
        let y = row + i as i32 * row;
        let style = line_style(series.colour, scale);
        area.draw(&PathElement::new(vec![(gap, y), (gap + sample, y)], style))?;
        if markers {
            let marker = MARKERS[series.run % MARKERS.len()];
            area.draw(&marker_element(marker, (gap + sample / 2, y), style, scale))?;
        }
        area.draw(&Text::new(
            series.label.clone(),
            (sample + 3 * gap, y),
            text.clone(),
        ))?;
    }
    if shown < panel.series.len() {
        let y = row + shown as i32 * row;
        area.draw(&Text::new(
            format!("… and {} more", panel.series.len() - shown),
            (sample + 3 * gap, y),
            text,
        ))?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tick_labels_are_short_and_exact() {
        let cases = [
            (0.0, 1.0, "0"),
            (30.0, 60.0, "30"),
            (2000.0, 3000.0, "2000"),
            (0.1 + 0.2, 1.0, "0.3"),
            (-2.5, 10.0, "-2.5"),
            (0.005, 0.01, "0.005"),
            (1.5e-7, 1e-6, "1.5e-7"),
            (250_000.0, 1e6, "2.5e5"),
            (4.4e-17, 1.0, "0"),
        ];
        for (v, span, want) in cases {
            assert_eq!(tick_label(v, span), want, "{v}");
        }
    }

    /// A figure of one panel over `x` and `y` with a line through them.
    fn figure(x: (f64, f64), y: (f64, f64), series: usize) -> Figure {
        use super::super::figure::Series;
        Figure {
            title: "t".into(),
            x_label: "t [s]".into(),
            x_range: x,
            panels: vec![Panel {
                y_label: "[1]".into(),
                y_range: y,
                series: (0..series)
                    .map(|i| Series {
                        label: format!("/s.f{i}"),
                        run: i,
                        colour: i,
                        lines: vec![vec![(x.0, y.0), (x.1, y.1)]],
                    })
                    .collect(),
            }],
            runs: series,
            left_out: 0,
            empty: vec![],
        }
    }

    #[test]
    fn extreme_ranges_and_crowded_legends_draw() {
        super::super::font::register().expect("the bundled font");
        let cases = [
            ((0.0, 1.0), (1e-200, 1.000_000_000_1e-200), 1),
            ((-1e200, 1e200), (-1e200, 1e200), 2),
            ((0.0, 1e-9), (-5.0, 5.0), 60),
        ];
        for (x, y, n) in cases {
            let fig = figure(x, y, n);
            let svg = svg(&fig, (400, 300)).expect("an SVG");
            assert!(svg.contains("</svg>"));
            png(&fig, (400, 300)).expect("a PNG");
        }
        let crowded = svg(&figure((0.0, 1.0), (0.0, 1.0), 60), (400, 300)).expect("an SVG");
        assert!(
            crowded.contains("more"),
            "the legend sums up what does not fit"
        );
    }

    #[test]
    fn averaging_down_halves_each_side() {
        // 4×2 drawn at 2× → 2×1: a white block and a half-black block.
        let mut drawn = vec![255u8; 4 * 2 * 3];
        for px in [2usize, 3] {
            drawn[px * 3..px * 3 + 3].fill(0);
        }
        assert_eq!(
            average_down(&drawn, (2, 1), 2),
            [255, 255, 255, 128, 128, 128]
        );
    }
}
