//! Dates and the ticks of a time axis.

/// (year, month, day) of a day count since 1970-01-01 (chrono's proleptic Gregorian calendar,
/// as the wind reader's time stamps); `None` beyond chrono's range (about ±262 000 years).
pub(crate) fn civil_from_days(days: i64) -> Option<(i64, u32, u32)> {
    use chrono::Datelike;
    let date = chrono::DateTime::from_timestamp(days.checked_mul(86_400)?, 0)?.date_naive();
    Some((i64::from(date.year()), date.month(), date.day()))
}

/// Days since 1970-01-01 of a date; `None` if there is no such date.
pub(crate) fn days_from_civil(y: i64, m: u32, d: u32) -> Option<i64> {
    let date = chrono::NaiveDate::from_ymd_opt(i32::try_from(y).ok()?, m, d)?;
    Some(
        date.signed_duration_since(chrono::DateTime::UNIX_EPOCH.date_naive())
            .num_days(),
    )
}

const MONTHS: [&str; 12] = [
    "Jan", "Feb", "Mar", "Apr", "May", "Jun", "Jul", "Aug", "Sep", "Oct", "Nov", "Dec",
];

/// A date as `2014-01-01`.
pub(crate) fn iso_date(unix_s: f64) -> String {
    if !unix_s.is_finite() {
        return "?".to_string();
    }
    match civil_from_days((unix_s / 86_400.0).floor() as i64) {
        Some((y, m, d)) => format!("{y:04}-{m:02}-{d:02}"),
        None => "?".to_string(),
    }
}

/// Tick positions (in days since `start_unix_s`) and their labels for a time axis of `span_days`.
pub(crate) fn time_ticks(start_unix_s: f64, span_days: f64) -> Vec<(f64, String)> {
    if !start_unix_s.is_finite() || !(span_days > 0.0) || !span_days.is_finite() {
        return Vec::new();
    }
    let day0 = (start_unix_s / 86_400.0).floor() as i64;
    let offset = start_unix_s / 86_400.0 - day0 as f64;
    let at = |day: i64| (day - day0) as f64 - offset;
    let inside = |x: f64| x >= -1e-9 && x <= span_days + 1e-9;
    let mut ticks = Vec::new();
    if span_days > 75.0 {
        let Some((mut y, mut m, _)) = civil_from_days(day0) else {
            return Vec::new();
        };
        let months = (span_days / 30.4).ceil() as u32;
        let step = months.div_ceil(13).max(1);
        let mut first = true;
        for _ in 0..2000 {
            let Some(first_of_month) = days_from_civil(y, m, 1) else {
                break;
            };
            let x = at(first_of_month);
            if x > span_days + 1e-9 {
                break;
            }
            if inside(x) {
                let label = if first || m == 1 {
                    format!("{} {y}", MONTHS[(m - 1) as usize])
                } else {
                    MONTHS[(m - 1) as usize].to_string()
                };
                ticks.push((x, label));
                first = false;
            }
            m += step;
            while m > 12 {
                m -= 12;
                y += 1;
            }
        }
    } else if span_days > 2.5 {
        let step = [1i64, 2, 3, 7, 14]
            .into_iter()
            .find(|s| span_days / *s as f64 <= 12.0)
            .unwrap_or(14);
        let mut first = true;
        let mut day = day0;
        while at(day) <= span_days + 1e-9 {
            let x = at(day);
            if inside(x)
                && let Some((y, m, d)) = civil_from_days(day)
            {
                let label = if first || d == 1 && m == 1 {
                    format!("{d} {} {y}", MONTHS[(m - 1) as usize])
                } else {
                    format!("{d} {}", MONTHS[(m - 1) as usize])
                };
                ticks.push((x, label));
                first = false;
            }
            day += step;
        }
    } else {
        let hours = span_days * 24.0;
        let step = [1i64, 2, 3, 6, 12]
            .into_iter()
            .find(|s| hours / *s as f64 <= 12.0)
            .unwrap_or(12);
        let h0 = (start_unix_s / 3600.0).ceil() as i64;
        let h0 = h0 + (step - h0.rem_euclid(step)) % step;
        let mut h = h0;
        while (h as f64 * 3600.0 - start_unix_s) / 86_400.0 <= span_days + 1e-9 {
            let x = (h as f64 * 3600.0 - start_unix_s) / 86_400.0;
            let hour = h.rem_euclid(24);
            let label = match civil_from_days(h.div_euclid(24)) {
                Some((y, m, d)) if hour == 0 || h == h0 => {
                    format!("{d} {} {y} {hour:02}:00", MONTHS[(m - 1) as usize])
                }
                _ => format!("{hour:02}:00"),
            };
            ticks.push((x, label));
            h += step;
        }
    }
    ticks
}
