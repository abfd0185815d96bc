//! Shared drawing helpers: scale, fonts, colours, legends, patterned lines and charts (here);
//! axis ranges, units and number formatting (`numbers.rs`); dates and time ticks (`dates.rs`);
//! the decimation of long series (`series.rs`).

mod dates;
mod numbers;
mod series;

pub(crate) use dates::*;
pub(crate) use numbers::*;
pub(crate) use series::*;

use plotters::chart::MeshStyle;
use plotters::coord::Shift;
use plotters::coord::ranged1d::{
    AsRangedCoord, DefaultFormatting, KeyPointHint, Ranged, ValueFormatter,
};
use plotters::coord::types::RangedCoordf64;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

/// A linear f64 axis with given tick positions (no minor grid).
pub(crate) struct Ticked {
    inner: RangedCoordf64,
    ticks: Vec<f64>,
}

impl Ticked {
    /// The axis over `range` with ticks at `ticks` (those outside the range dropped).
    pub(crate) fn new(range: std::ops::Range<f64>, ticks: Vec<f64>) -> Self {
        let (a, b) = (range.start.min(range.end), range.start.max(range.end));
        Ticked {
            ticks: ticks
                .into_iter()
                .filter(|t| t.is_finite() && *t >= a - 1e-9 && *t <= b + 1e-9)
                .collect(),
            inner: range.into(),
        }
    }
}

impl Ranged for Ticked {
    type FormatOption = DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        self.inner.map(value, limit)
    }

    fn key_points<H: KeyPointHint>(&self, hint: H) -> Vec<f64> {
        if hint.weight().allow_light_points() {
            Vec::new()
        } else {
            self.ticks.clone()
        }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.inner.range()
    }
}

/// What every drawing function returns.
pub(crate) type DResult<DB> = Result<(), DrawingAreaErrorKind<<DB as DrawingBackend>::ErrorType>>;

/// Sizes are designed for 1200 × 800 px and scaled with the figure.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Theme {
    s: f64,
}

impl Theme {
    /// The theme of a drawing area of this size.
    pub(crate) fn new((w, h): (u32, u32)) -> Self {
        let s = (f64::from(w) / 1200.0).min(f64::from(h) / 800.0);
        Theme {
            s: s.clamp(0.3, 8.0),
        }
    }

    /// A design length in pixels.
    pub(crate) fn px(&self, v: f64) -> i32 {
        (v * self.s).round() as i32
    }

    /// A design length in pixels, unsigned.
    pub(crate) fn upx(&self, v: f64) -> u32 {
        (v * self.s).round().max(0.0) as u32
    }

    /// A stroke width.
    pub(crate) fn stroke(&self, v: f64) -> u32 {
        (v * self.s).round().max(1.0) as u32
    }

    /// The sans-serif font (the bundled DejaVu Sans) at a design size.
    pub(crate) fn font(&self, size: f64) -> TextStyle<'static> {
        self.desc(size).color(&BLACK)
    }

    fn desc(&self, size: f64) -> FontDesc<'static> {
        FontDesc::new(FontFamily::SansSerif, size * self.s, FontStyle::Normal)
    }

    /// As [`Theme::font`], coloured and anchored.
    pub(crate) fn text(&self, size: f64, color: RGBColor, h: HPos, v: VPos) -> TextStyle<'static> {
        self.desc(size).color(&color).pos(Pos::new(h, v))
    }
}

/// Dark text.
pub(crate) const INK: RGBColor = RGBColor(25, 25, 25);
/// Secondary text.
pub(crate) const GREY_TEXT: RGBColor = RGBColor(90, 90, 90);
/// Major grid lines.
pub(crate) const GRID_BOLD: RGBColor = RGBColor(215, 215, 215);
/// Minor grid lines.
pub(crate) const GRID_LIGHT: RGBColor = RGBColor(238, 238, 238);
/// Losses.
pub(crate) const LOSS: RGBColor = RGBColor(190, 30, 45);
/// Loss fill.
pub(crate) const LOSS_FILL: RGBColor = RGBColor(248, 196, 200);
/// Regime II.
pub(crate) const REGIME_II: RGBColor = RGBColor(86, 150, 210);
/// Regime III.
pub(crate) const REGIME_III: RGBColor = RGBColor(225, 130, 40);

/// The ideal controller (γ = 1).
const IDEAL: RGBColor = RGBColor(0, 84, 166);
/// Other γ, in order of decreasing γ (Okabe–Ito, readable for colour-blind viewers).
const OTHERS: [RGBColor; 7] = [
    RGBColor(230, 145, 0),
    RGBColor(0, 150, 105),
    RGBColor(204, 50, 40),
    RGBColor(150, 80, 170),
    RGBColor(86, 180, 233),
    RGBColor(140, 100, 40),
    RGBColor(110, 110, 110),
];

/// One colour per γ, the same in every figure of a set.
#[derive(Clone, Debug)]
pub(crate) struct GammaPalette {
    /// The γ other than 1, decreasing.
    others: Vec<f64>,
}

impl GammaPalette {
    /// A palette for these γ (non-finite ones ignored).
    pub(crate) fn new(gammas: impl IntoIterator<Item = f64>) -> Self {
        let mut others: Vec<f64> = gammas
            .into_iter()
            .filter(|g| g.is_finite() && *g != 1.0)
            .collect();
        others.sort_by(|a, b| b.total_cmp(a));
        others.dedup();
        GammaPalette { others }
    }

    /// The colour of a γ.
    pub(crate) fn color(&self, gamma: f64) -> RGBColor {
        if gamma == 1.0 {
            return IDEAL;
        }
        match self.others.iter().position(|g| *g == gamma) {
            Some(i) => OTHERS[i % OTHERS.len()],
            None => OTHERS[OTHERS.len() - 1],
        }
    }
}

/// How a line is stroked.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) enum LineKind {
    /// ———
    Solid,
    /// - - -
    Dashed,
    /// −·−·
    DashDot,
    /// ·····
    Dotted,
}

impl LineKind {
    /// On/off lengths in design pixels.
    fn pattern(self) -> &'static [(f64, f64)] {
        match self {
            LineKind::Solid => &[],
            LineKind::Dashed => &[(10.0, 6.0)],
            LineKind::DashDot => &[(12.0, 4.0), (2.5, 4.0)],
            LineKind::Dotted => &[(2.0, 4.0)],
        }
    }

    /// The drawn pieces of a line of `len` pixels, as (start, end) offsets in pixels.
    pub(crate) fn pieces(self, len: f64, th: &Theme) -> Vec<(f64, f64)> {
        let pattern = self.pattern();
        if pattern.is_empty() || !(len > 0.0) {
            return vec![(0.0, len.max(0.0))];
        }
        let mut out = Vec::new();
        let mut at = 0.0;
        'outer: loop {
            for &(on, off) in pattern {
                let (on, off) = (on * th.s, off * th.s);
                let end = (at + on).min(len);
                // A stub of a dash at the end would read as a dot: leave it out.
                if end - at >= 0.5 * on || out.is_empty() {
                    out.push((at, end));
                }
                at += on + off;
                if at >= len || out.len() > 100_000 {
                    break 'outer;
                }
            }
        }
        out
    }
}

/// A legend sample.
#[derive(Clone, Debug)]
pub(crate) enum Mark {
    /// A line.
    Line(RGBColor, LineKind, f64),
    /// A line with a dot in its middle.
    LineDot(RGBColor, f64),
    /// A filled box with a border.
    Box(RGBColor, RGBColor),
    /// No sample (a note).
    None,
}

/// A legend entry.
#[derive(Clone, Debug)]
pub(crate) struct Entry {
    /// The sample.
    pub mark: Mark,
    /// The text.
    pub text: String,
}

impl Entry {
    /// An entry.
    pub(crate) fn new(mark: Mark, text: impl Into<String>) -> Self {
        Entry {
            mark,
            text: text.into(),
        }
    }
}

/// Draws a patterned straight line in pixel coordinates of a plain area.
pub(crate) fn line_px<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    from: (i32, i32),
    to: (i32, i32),
    kind: LineKind,
    style: ShapeStyle,
    th: &Theme,
) -> DResult<DB> {
    let (dx, dy) = (f64::from(to.0 - from.0), f64::from(to.1 - from.1));
    let len = dx.hypot(dy);
    if len <= 0.0 {
        return Ok(());
    }
    for (a, b) in kind.pieces(len, th) {
        let p = |t: f64| {
            (
                from.0 + (dx * t / len).round() as i32,
                from.1 + (dy * t / len).round() as i32,
            )
        };
        area.draw(&PathElement::new(vec![p(a), p(b)], style))?;
    }
    Ok(())
}

/// Draws a legend: entries filled row by row into `columns` columns.
pub(crate) fn legend<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    th: &Theme,
    entries: &[Entry],
    columns: usize,
    font_size: f64,
) -> DResult<DB> {
    let (w, _) = area.dim_in_pixel();
    let cols = columns.max(1);
    let col_w = w as i32 / cols as i32;
    let row_h = th.px(font_size * 1.75);
    let sample_w = th.px(34.0);
    for (i, e) in entries.iter().enumerate() {
        let (r, c) = ((i / cols) as i32, (i % cols) as i32);
        let x = c * col_w + th.px(6.0);
        let y = th.px(4.0) + r * row_h + row_h / 2;
        let text_x = match e.mark {
            Mark::None => x,
            _ => x + sample_w + th.px(8.0),
        };
        mark(area, &e.mark, (x, y), sample_w, th)?;
        area.draw(&Text::new(
            e.text.clone(),
            (text_x, y),
            th.text(font_size, INK, HPos::Left, VPos::Center),
        ))?;
    }
    Ok(())
}

fn mark<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    m: &Mark,
    (x, y): (i32, i32),
    w: i32,
    th: &Theme,
) -> DResult<DB> {
    match *m {
        Mark::Line(c, kind, width) => line_px(
            area,
            (x, y),
            (x + w, y),
            kind,
            c.stroke_width(th.stroke(width)),
            th,
        ),
        Mark::LineDot(c, width) => {
            line_px(
                area,
                (x, y),
                (x + w, y),
                LineKind::Solid,
                c.stroke_width(th.stroke(width)),
                th,
            )?;
            area.draw(&Circle::new((x + w / 2, y), th.upx(5.0), c.filled()))
        }
        Mark::Box(fill, border) => {
            let h = th.px(8.0);
            area.draw(&Rectangle::new([(x, y - h), (x + w, y + h)], fill.filled()))?;
            area.draw(&Rectangle::new(
                [(x, y - h), (x + w, y + h)],
                border.stroke_width(th.stroke(1.0)),
            ))
        }
        Mark::None => Ok(()),
    }
}

/// Draws the title and a grey subtitle; returns the area below them.
pub(crate) fn title<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    th: &Theme,
    title: &str,
    subtitle: &str,
) -> Result<DrawingArea<DB, Shift>, DrawingAreaErrorKind<DB::ErrorType>> {
    let (w, _) = root.dim_in_pixel();
    let h = if subtitle.is_empty() { 48.0 } else { 72.0 };
    let (top, rest) = root.split_vertically(th.px(h));
    let cx = w as i32 / 2;
    top.draw(&Text::new(
        title.to_string(),
        (cx, th.px(10.0)),
        th.text(24.0, INK, HPos::Center, VPos::Top),
    ))?;
    if !subtitle.is_empty() {
        top.draw(&Text::new(
            subtitle.to_string(),
            (cx, th.px(44.0)),
            th.text(15.0, GREY_TEXT, HPos::Center, VPos::Top),
        ))?;
    }
    Ok(rest)
}

/// Draws a note centred in a chart's plotting area (for empty plots).
pub(crate) fn note_in<DB: DrawingBackend, X: Ranged, Y: Ranged>(
    area: &DrawingArea<DB, Cartesian2d<X, Y>>,
    th: &Theme,
    text: &str,
) -> DResult<DB> {
    let (xr, yr) = area.get_pixel_range();
    let base = area.get_base_pixel();
    let c = (
        (xr.start + xr.end) / 2 - base.0,
        (yr.start + yr.end) / 2 - base.1,
    );
    area.strip_coord_spec().draw(&Text::new(
        text.to_string(),
        c,
        th.text(18.0, GREY_TEXT, HPos::Center, VPos::Center),
    ))
}

/// The chart [`captioned_chart`] builds over the axes `x` × `y`.
type Chart<'a, DB, X, Y> = ChartContext<
    'a,
    DB,
    Cartesian2d<<X as AsRangedCoord>::CoordDescType, <Y as AsRangedCoord>::CoordDescType>,
>;

/// A tick-label formatter.
type TickLabels<'b> = &'b dyn Fn(&f64) -> String;

/// A chart on `area` over `x` × `y`, captioned `(text, design size)`, with `[margin, right margin,
/// x label area, y label area]` in design px.
pub(crate) fn captioned_chart<'a, DB: DrawingBackend, X: AsRangedCoord, Y: AsRangedCoord>(
    area: &'a DrawingArea<DB, Shift>,
    th: &Theme,
    (caption, caption_size): (&str, f64),
    [margin, margin_right, x_label, y_label]: [f64; 4],
    x: X,
    y: Y,
) -> Result<Chart<'a, DB, X, Y>, DrawingAreaErrorKind<DB::ErrorType>> {
    ChartBuilder::on(area)
        .caption(caption, th.font(caption_size))
        .margin(th.px(margin))
        .margin_right(th.px(margin_right))
        .x_label_area_size(th.px(x_label))
        .y_label_area_size(th.px(y_label))
        .build_cartesian_2d(x, y)
}

/// A chart's mesh in the figures' common style, ready to `draw` (after, say, `disable_x_mesh`):
/// the axis descriptions `(x, y)`, the tick-label formatters `(x, y)`, the fonts of the tick
/// labels and the axis descriptions `(labels, descriptions)` at design sizes, the grey grid with
/// one light line between bold ones and 5 design px tick marks.
pub(crate) fn styled_mesh<'a, 'b, DB, X, Y>(
    chart: &'b mut ChartContext<'a, DB, Cartesian2d<X, Y>>,
    th: &Theme,
    (x_desc, y_desc): (&str, &str),
    (x_fmt, y_fmt): (TickLabels<'b>, TickLabels<'b>),
    (label_size, desc_size): (f64, f64),
) -> MeshStyle<'a, 'b, X, Y, DB>
where
    DB: DrawingBackend,
    X: Ranged<ValueType = f64> + ValueFormatter<f64>,
    Y: Ranged<ValueType = f64> + ValueFormatter<f64>,
{
    let mut m = chart.configure_mesh();
    m.x_desc(x_desc)
        .y_desc(y_desc)
        .x_label_formatter(x_fmt)
        .y_label_formatter(y_fmt)
        .label_style(th.font(label_size))
        .axis_desc_style(th.font(desc_size))
        .bold_line_style(GRID_BOLD)
        .light_line_style(GRID_LIGHT)
        .max_light_lines(1)
        .set_all_tick_mark_size(th.upx(5.0).max(3));
    m
}

/// Pixels per unit of a chart's y axis.
pub(crate) fn y_px_per_unit<DB: DrawingBackend, X: Ranged>(
    area: &DrawingArea<DB, Cartesian2d<X, RangedCoordf64>>,
) -> f64 {
    let (_, yp) = area.get_pixel_range();
    let y_range = area.get_y_range();
    f64::from(yp.end - yp.start) / (y_range.end - y_range.start)
}

/// Draws the box between the data points `corners`, filled with `fill` and outlined with `outline`.
pub(crate) fn outlined_box<DB: DrawingBackend, X, Y>(
    area: &DrawingArea<DB, Cartesian2d<X, Y>>,
    corners: [(f64, f64); 2],
    fill: RGBColor,
    outline: ShapeStyle,
) -> DResult<DB>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    area.draw(&Rectangle::new(corners, fill.filled()))?;
    area.draw(&Rectangle::new(corners, outline))
}

/// Draws two texts anchored at the data point `at` (a bar's top), each `(text, offset upwards
/// [design px], style)`.
pub(crate) fn texts_above<DB: DrawingBackend, X, Y>(
    area: &DrawingArea<DB, Cartesian2d<X, Y>>,
    th: &Theme,
    at: (f64, f64),
    [
        (first, first_up, first_style),
        (second, second_up, second_style),
    ]: [(String, f64, TextStyle<'static>); 2],
) -> DResult<DB>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    area.draw(
        &(EmptyElement::at(at)
            + Text::new(first, (0, -th.px(first_up)), first_style)
            + Text::new(second, (0, -th.px(second_up)), second_style)),
    )
}

/// The tick labels `γ = …` of a bar chart with the bars of `gammas` at x = 0, 1, 2, …; none
/// between the bars.
pub(crate) fn gamma_labels(gammas: impl IntoIterator<Item = f64>) -> impl Fn(&f64) -> String {
    let labels: Vec<String> = gammas
        .into_iter()
        .map(|g| format!("γ = {}", fmt_gamma(g)))
        .collect();
    move |x: &f64| -> String {
        let i = x.round();
        if (x - i).abs() < 1e-6 && i >= 0.0 {
            labels.get(i as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    }
}

/// Draws a patterned polyline in data coordinates, clipped to the chart's range.
pub(crate) fn data_line<DB: DrawingBackend, X, Y>(
    area: &DrawingArea<DB, Cartesian2d<X, Y>>,
    from: (f64, f64),
    to: (f64, f64),
    kind: LineKind,
    style: ShapeStyle,
    th: &Theme,
) -> DResult<DB>
where
    X: Ranged<ValueType = f64>,
    Y: Ranged<ValueType = f64>,
{
    let (xr, yr) = (area.get_x_range(), area.get_y_range());
    let Some((from, to)) = clip_segment(from, to, (xr.start, xr.end), (yr.start, yr.end)) else {
        return Ok(());
    };
    let (xp, yp) = area.get_pixel_range();
    let sx = f64::from(xp.end - xp.start) / (xr.end - xr.start);
    let sy = f64::from(yp.end - yp.start) / (yr.end - yr.start);
    let (dx, dy) = (to.0 - from.0, to.1 - from.1);
    let len_px = (dx * sx).hypot(dy * sy);
    if !(len_px > 0.0) || !len_px.is_finite() {
        return Ok(());
    }
    for (a, b) in kind.pieces(len_px, th) {
        let p = |t: f64| (from.0 + dx * t / len_px, from.1 + dy * t / len_px);
        area.draw(&PathElement::new(vec![p(a), p(b)], style))?;
    }
    Ok(())
}

/// Liang–Barsky clipping of a segment to a box.
fn clip_segment(
    a: (f64, f64),
    b: (f64, f64),
    (x0, x1): (f64, f64),
    (y0, y1): (f64, f64),
) -> Option<((f64, f64), (f64, f64))> {
    if ![a.0, a.1, b.0, b.1].iter().all(|v| v.is_finite()) {
        return None;
    }
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [
        (-dx, a.0 - x0.min(x1)),
        (dx, x0.max(x1) - a.0),
        (-dy, a.1 - y0.min(y1)),
        (dy, y0.max(y1) - a.1),
    ] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 <= t1).then_some((
        (a.0 + t0 * dx, a.1 + t0 * dy),
        (a.0 + t1 * dx, a.1 + t1 * dy),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn dates_round_trip() {
        for days in [-800_000i64, -1, 0, 16_071, 16_436, 19_000, 2_932_896] {
            let (y, m, d) = civil_from_days(days).unwrap();
            assert_eq!(days_from_civil(y, m, d), Some(days), "{y}-{m}-{d}");
        }
        assert_eq!(civil_from_days(16_071), Some((2014, 1, 1)));
        assert_eq!(iso_date(1_388_534_400.0), "2014-01-01");
    }

    #[test]
    fn year_has_monthly_ticks() {
        let t = time_ticks(1_388_534_400.0, 365.0);
        assert_eq!(t.len(), 13, "{t:?}");
        assert_eq!(t[12], (365.0, "Jan 2015".to_string()));
        assert_eq!(t[0], (0.0, "Jan 2014".to_string()));
        assert_eq!(t[1].1, "Feb");
        let t = time_ticks(1_388_534_400.0, 31.0);
        assert!(t.len() >= 5 && t.len() <= 13, "{t:?}");
        assert_eq!(t[0].1, "1 Jan 2014");
        let t = time_ticks(1_388_534_400.0 + 600.0, 0.5);
        assert!(!t.is_empty() && t.len() <= 13, "{t:?}");
        assert!(time_ticks(f64::NAN, 1.0).is_empty());
        assert!(time_ticks(0.0, 0.0).is_empty());
    }

    #[test]
    fn number_formats() {
        assert_eq!(fmt_gamma(1.0), "1.0");
        assert_eq!(fmt_gamma(0.9), "0.9");
        assert_eq!(fmt_gamma(0.85), "0.85");
        assert_eq!(fmt_gamma(0.30000000000000004), "0.3");
        assert_eq!(si(3.2206e9, "Wh"), "3.221 GWh");
        assert_eq!(si(45.2e6, "Wh"), "45.20 MWh");
        assert_eq!(euros(257_641.3), "257 641 €");
        assert_eq!(euros(-3615.0), "−3 615 €");
        assert_eq!(sig(0.0, 3), "0");
        assert_eq!(num(4.0), "4");
        assert_eq!(num(0.08), "0.08");
        assert_eq!(num(1200.0), "1200");
        assert_eq!(si_short(2e6, "W"), "2 MW");
        assert_eq!(si_short(45.20e6, "Wh"), "45.2 MWh");
        assert_eq!(file_name("data/x.csv"), "x.csv");
        let f = tick_formatter(&(0.0..3.5));
        assert_eq!(f(&1.5), "1.5");
        assert_eq!(f(&-0.0), "0.0");
    }

    #[test]
    fn decimation_keeps_extremes() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64, if i == 5_000 { 99.0 } else { (i % 7) as f64 }))
            .collect();
        let d = decimate(&pts, (0.0, 10_000.0), 100);
        assert!(d.len() <= 400 && d.len() > 100);
        assert!(d.contains(&(5_000.0, 99.0)));
        assert_eq!(d.first(), pts.first());
        assert_eq!(d.last(), pts.last());
        assert!(d.windows(2).all(|w| w[0].0 <= w[1].0));
    }

    #[test]
    fn clipping_and_ranges() {
        let c = clip_segment((0.0, 0.0), (10.0, 10.0), (0.0, 5.0), (0.0, 5.0)).unwrap();
        assert_eq!(c.1, (5.0, 5.0));
        assert!(clip_segment((6.0, 6.0), (7.0, 7.0), (0.0, 5.0), (0.0, 5.0)).is_none());
        assert!(clip_segment((f64::NAN, 0.0), (1.0, 1.0), (0.0, 5.0), (0.0, 5.0)).is_none());
        assert_eq!(axis_range(f64::NAN, 1.0), 0.0..1.0);
        assert_eq!(axis_range(0.0, 0.0), 0.0..1.0);
        let r = axis_range(2.0, 2.0);
        assert!(r.start < 2.0 && r.end > 2.0);
        assert_eq!(finite_range([f64::NAN, 1.0, -2.0]), Some((-2.0, 1.0)));
        assert_eq!(finite_range([f64::NAN]), None);
        let segs = segments(
            [Some(1.0), None, Some(2.0), Some(f64::NAN), Some(3.0)],
            |i| i as f64,
        );
        assert_eq!(segs.len(), 3);
    }
}
