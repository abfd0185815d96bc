//! Axis ranges, tick labels, SI units and number formatting.

/// Min/max of the finite values, if any.
pub(crate) fn finite_range(values: impl IntoIterator<Item = f64>) -> Option<(f64, f64)> {
    values
        .into_iter()
        .filter(|v| v.is_finite())
        .fold(None, |acc, v| match acc {
            None => Some((v, v)),
            Some((lo, hi)) => Some((lo.min(v), hi.max(v))),
        })
}

/// A drawable axis range: finite, non-empty.
pub(crate) fn axis_range(lo: f64, hi: f64) -> std::ops::Range<f64> {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo.min(hi), lo.max(hi))
    } else {
        (0.0, 1.0)
    };
    if hi - lo > 1e-12 * hi.abs().max(lo.abs()).max(1e-300) {
        lo..hi
    } else if lo == 0.0 {
        0.0..1.0
    } else {
        let d = lo.abs() * 0.1;
        (lo - d)..(hi + d)
    }
}

/// Decimals for tick labels of an axis spanning `span` with about 8 ticks.
pub(crate) fn tick_decimals(span: f64) -> usize {
    if !(span > 0.0) || !span.is_finite() {
        return 1;
    }
    let step = span / 8.0;
    (-step.log10().floor()).clamp(0.0, 8.0) as usize
}

/// A tick label formatter for a value axis.
pub(crate) fn tick_formatter(range: &std::ops::Range<f64>) -> impl Fn(&f64) -> String + use<> {
    let d = tick_decimals(range.end - range.start);
    move |v: &f64| {
        let v = if v.abs() < 1e-12 * 10f64.powi(-(d as i32)) {
            0.0
        } else {
            *v
        };
        let s = format!("{v:.d$}");
        if s.starts_with('-') && s[1..].chars().all(|c| c == '0' || c == '.') {
            s[1..].to_string()
        } else {
            s
        }
    }
}

/// An SI unit prefix for values up to `max_abs` of a base unit: (divisor, unit).
pub(crate) fn si_unit(max_abs: f64, base: &str) -> (f64, String) {
    let m = if max_abs.is_finite() {
        max_abs.abs()
    } else {
        0.0
    };
    let (f, p) = if m >= 1e9 {
        (1e9, "G")
    } else if m >= 1e6 {
        (1e6, "M")
    } else if m >= 1e3 {
        (1e3, "k")
    } else {
        (1.0, "")
    };
    (f, format!("{p}{base}"))
}

/// A value with about four significant digits and its SI unit, e.g. `3.221 GWh`, `45.2 MWh`.
pub(crate) fn si(value: f64, base: &str) -> String {
    if !value.is_finite() {
        return "n/a".to_string();
    }
    let (f, unit) = si_unit(value, base);
    format!("{} {unit}", sig(value / f, 4))
}

/// As [`si`], trailing zeros after the point dropped: `45.2 MWh`, `2 MW`.
pub(crate) fn si_short(value: f64, base: &str) -> String {
    if !value.is_finite() {
        return "n/a".to_string();
    }
    let (f, unit) = si_unit(value, base);
    format!("{} {unit}", num(value / f))
}

/// A value with up to four significant digits, trailing zeros dropped: `4`, `0.08`, `11.5`.
pub(crate) fn num(x: f64) -> String {
    let s = sig(x, 4);
    if s.contains('.') {
        s.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        s
    }
}

/// `x` with `digits` significant digits (at least none after the point).
pub(crate) fn sig(x: f64, digits: i32) -> String {
    if !x.is_finite() {
        return "n/a".to_string();
    }
    if x == 0.0 {
        return "0".to_string();
    }
    let mag = x.abs().log10().floor() as i32;
    let d = (digits - 1 - mag).clamp(0, 12) as usize;
    format!("{x:.d$}")
}

/// A γ as text: `1.0`, `0.9`, `0.85`.
pub(crate) fn fmt_gamma(g: f64) -> String {
    if !g.is_finite() {
        return format!("{g}");
    }
    let s = format!("{g:.4}");
    let s = s.trim_end_matches('0');
    if s.ends_with('.') {
        format!("{s}0")
    } else {
        s.to_string()
    }
}

/// Whole euros grouped by thousands: `257 641 €`.
pub(crate) fn euros(x: f64) -> String {
    if !x.is_finite() {
        return "n/a".to_string();
    }
    // Table II's grouping, with a typographic minus for the figures.
    let grouped = turbine_core::study::report::group_thousands(x);
    match grouped.strip_prefix('-') {
        Some(digits) => format!("−{digits} €"),
        None => format!("{grouped} €"),
    }
}

/// The file name of a path as shown in a report.
pub(crate) fn file_name(path: &str) -> &str {
    path.rsplit(['/', '\\']).next().unwrap_or(path)
}
