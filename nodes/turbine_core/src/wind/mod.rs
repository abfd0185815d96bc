//! Time series from delimited text: 10-min wind measurements (and measured power).
//!
//! A header row names the columns; a time column (ISO-8601 with `Z`, an offset or none = UTC; or
//! Unix seconds) and a value column are chosen by name or detected. Missing values are counted and
//! contribute nothing; invalid values and duplicate or out-of-order time stamps are errors naming
//! the file and line.
//!
//! [`turbulence`]: seeded Kaimal turbulence (IEC 61400-1) inside each 10-min mean.

pub mod turbulence;

use std::path::Path;

use chrono::{DateTime, NaiveDateTime};
use serde::Serialize;
use thiserror::Error;

/// Errors reading a series.
#[derive(Debug, Error, PartialEq)]
pub enum SeriesError {
    /// The file could not be read.
    #[error("{path}: cannot read: {message}")]
    Io {
        /// The file.
        path: String,
        /// The system's message.
        message: String,
    },
    /// The header or the columns are not usable.
    #[error("{path}: {message}")]
    Columns {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A row is wrong.
    #[error("{path}:{line}: {message}")]
    Row {
        /// The file.
        path: String,
        /// 1-based line.
        line: usize,
        /// What is wrong, with the value.
        message: String,
    },
}

/// What the value column holds: its name in messages, the valid range and how columns are
/// recognised.
#[derive(Clone, Debug, PartialEq)]
pub struct ValueKind {
    /// For messages (`wind speed`).
    pub label: &'static str,
    /// Smallest valid value.
    pub min: f64,
    /// Largest valid value.
    pub max: f64,
    /// Lower-case fragments of column names that identify the column.
    pub name_hints: &'static [&'static str],
}

impl ValueKind {
    /// Wind speed in m/s: 0 to 100.
    pub const WIND_SPEED: ValueKind = ValueKind {
        label: "wind speed",
        min: 0.0,
        max: 100.0,
        name_hints: &["speed", "ws", "spd", "wind", "v_"],
    };
    /// Measured active power (any finite value; the unit comes from the column name).
    pub const POWER: ValueKind = ValueKind {
        label: "power",
        min: -1e12,
        max: 1e12,
        name_hints: &["power", "_kw", "kw", "_w", "p_avg", "p_"],
    };
    /// Temperature in °C: −100 to 100 (e.g. the ambient temperature of a fault scenario).
    pub const TEMPERATURE: ValueKind = ValueKind {
        label: "temperature",
        min: -100.0,
        max: 100.0,
        name_hints: &["temp", "ambient"],
    };
}

/// How to read a file.
#[derive(Clone, Debug, PartialEq)]
pub struct ReadOptions {
    /// Time column name; detected if `None`.
    pub time_column: Option<String>,
    /// Value column name; detected if `None`.
    pub value_column: Option<String>,
    /// Cell texts that mean "missing" (compared trimmed and case-insensitively; numeric tokens
    /// also numerically, so `-999.0` matches `-999`).
    pub missing_tokens: Vec<String>,
    /// Count invalid values as missing instead of failing.
    pub invalid_as_missing: bool,
    /// What the values are.
    pub kind: ValueKind,
}

impl ReadOptions {
    /// Defaults for wind speed: missing = empty, `NaN`, `NA`, `-999`, `-9999`.
    pub fn wind() -> Self {
        ReadOptions {
            time_column: None,
            value_column: None,
            missing_tokens: default_missing_tokens(),
            invalid_as_missing: false,
            kind: ValueKind::WIND_SPEED,
        }
    }

    /// Defaults for measured power.
    pub fn power() -> Self {
        ReadOptions {
            kind: ValueKind::POWER,
            ..Self::wind()
        }
    }

    /// Defaults for a temperature [°C] (the ambient temperature of a fault scenario).
    pub fn temperature() -> Self {
        ReadOptions {
            kind: ValueKind::TEMPERATURE,
            ..Self::wind()
        }
    }
}

/// The default missing-value tokens.
pub fn default_missing_tokens() -> Vec<String> {
    ["", "NaN", "NA", "-999", "-9999"]
        .into_iter()
        .map(String::from)
        .collect()
}

/// One row of a series.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// Start of the averaging interval, Unix time \[ms\].
    pub time_ms: i64,
    /// The value, `None` when missing.
    pub value: Option<f64>,
    /// 1-based line in the file.
    pub line: usize,
    /// The value was invalid and counted as missing.
    pub invalid: bool,
}

/// A gap: time with no valid value.
#[derive(Clone, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Gap {
    /// Start of the gap (RFC 3339): for a gap in the time stamps, the row before it.
    pub after: String,
    /// End of the gap (RFC 3339): the next row (with a value, for data gaps).
    pub before: String,
    /// Number of regular steps without a value.
    pub absent_steps: u64,
}

/// A read series.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// The file it came from.
    pub path: String,
    /// The chosen time column.
    pub time_column: String,
    /// The chosen value column.
    pub value_column: String,
    /// The rows, in time order.
    pub samples: Vec<Sample>,
    /// The regular step \[s\]: the most common time difference. Each valid sample lasts this long.
    pub step_s: f64,
    /// Rows whose value was missing (including invalid ones counted as missing).
    pub missing: usize,
    /// Rows whose value was invalid and counted as missing (`invalid_as_missing`).
    pub invalid: usize,
    /// Gaps in the time stamps.
    pub gaps: Vec<Gap>,
}

impl Series {
    /// Number of rows.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Rows with a value.
    pub fn valid(&self) -> usize {
        self.samples.len() - self.missing
    }

    /// Regular steps covered from the first to the last row (rows + absent steps).
    pub fn expected_steps(&self) -> u64 {
        self.samples.len() as u64 + self.gaps.iter().map(|g| g.absent_steps).sum::<u64>()
    }

    /// Valid rows over expected steps.
    pub fn availability(&self) -> f64 {
        let n = self.expected_steps();
        if n == 0 {
            0.0
        } else {
            self.valid() as f64 / n as f64
        }
    }

    /// Periods without a valid value: runs of missing rows and absent time stamps between two
    /// valid samples (and at either end), longest first.
    pub fn data_gaps(&self) -> Vec<Gap> {
        let step_ms = (self.step_s * 1000.0).round() as i64;
        let mut gaps = Vec::new();
        let mut last_valid: Option<i64> = None;
        let mut first_missing: Option<i64> = None;
        for s in &self.samples {
            if s.value.is_none() {
                first_missing.get_or_insert(s.time_ms);
                continue;
            }
            let start = last_valid.map(|t| t + step_ms).or(first_missing);
            if let Some(start) = start
                && s.time_ms > start
            {
                gaps.push(Gap {
                    after: format_time(start),
                    before: format_time(s.time_ms),
                    absent_steps: ((s.time_ms - start) as f64 / step_ms as f64).ceil() as u64,
                });
            }
            last_valid = Some(s.time_ms);
            first_missing = None;
        }
        if let (Some(start), Some(last)) = (first_missing, self.samples.last()) {
            gaps.push(Gap {
                after: format_time(start),
                before: format_time(last.time_ms + step_ms),
                absent_steps: ((last.time_ms + step_ms - start) as f64 / step_ms as f64).ceil()
                    as u64,
            });
        }
        gaps.sort_by_key(|g| std::cmp::Reverse(g.absent_steps));
        gaps
    }

    /// The first `n` rows only (counts and gaps recomputed).
    pub fn truncated(&self, n: usize) -> Series {
        Series::from_samples(
            &self.path,
            &self.time_column,
            &self.value_column,
            self.samples.iter().take(n).copied().collect(),
            self.step_s,
        )
    }

    /// A series from rows already read elsewhere (e.g. replayed and recorded in a bag): counts and
    /// gaps computed as [`Series::parse`] does. `step_s` is the regular step.
    pub fn from_samples(
        path: &str,
        time_column: &str,
        value_column: &str,
        samples: Vec<Sample>,
        step_s: f64,
    ) -> Series {
        let step_ms = (step_s * 1000.0).round() as i64;
        Series {
            path: path.to_string(),
            time_column: time_column.to_string(),
            value_column: value_column.to_string(),
            missing: samples.iter().filter(|s| s.value.is_none()).count(),
            invalid: samples.iter().filter(|s| s.invalid).count(),
            gaps: find_gaps(&samples, step_ms),
            samples,
            step_s,
        }
    }

    /// Reads a series from a file.
    pub fn read(path: &Path, options: &ReadOptions) -> Result<Self, SeriesError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| SeriesError::Io {
            path: shown.clone(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &shown, options)
    }

    /// Parses series text; `path` names it in messages.
    pub fn parse(text: &str, path: &str, options: &ReadOptions) -> Result<Self, SeriesError> {
        let columns_err = |message: String| SeriesError::Columns {
            path: path.to_string(),
            message,
        };
        let header_line = text
            .lines()
            .find(|l| !l.trim().is_empty())
            .ok_or_else(|| columns_err("empty file".into()))?;
        let delimiter = detect_delimiter(header_line)
            .ok_or_else(|| columns_err("the header has one column; need a time column and a value column (comma-, semicolon- or tab-separated)".into()))?;
        let mut reader = csv::ReaderBuilder::new()
            .delimiter(delimiter)
            .trim(csv::Trim::All)
            .flexible(true)
            .from_reader(text.as_bytes());
        let headers: Vec<String> = reader
            .headers()
            .map_err(|e| columns_err(e.to_string()))?
            .iter()
            .map(str::to_string)
            .collect();
        let time_idx = choose_column(
            &headers,
            options.time_column.as_deref(),
            &["time", "date", "stamp"],
            None,
            "time",
            "--time-column",
        )
        .map_err(&columns_err)?;
        let value_idx = choose_column(
            &headers,
            options.value_column.as_deref(),
            options.kind.name_hints,
            Some(time_idx),
            options.kind.label,
            if options.kind.label == "wind speed" {
                "--speed-column"
            } else {
                "--measured-column"
            },
        )
        .map_err(&columns_err)?;

        let missing_numbers: Vec<f64> = options
            .missing_tokens
            .iter()
            .filter_map(|t| t.trim().parse::<f64>().ok())
            .filter(|x| x.is_finite())
            .collect();
        let is_missing = |cell: &str| {
            options
                .missing_tokens
                .iter()
                .any(|t| t.trim().eq_ignore_ascii_case(cell))
                || cell
                    .parse::<f64>()
                    .is_ok_and(|x| missing_numbers.contains(&x))
        };

        // One sample per line at most (the header is one more): allocated once, not grown by
        // doubling (a year of 10-min rows would leave a quarter of its 2.6 MB unused; the replay,
        // the accountant and the recorder each hold a series).
        let mut samples: Vec<Sample> =
            Vec::with_capacity(text.bytes().filter(|&b| b == b'\n').count() + 1);
        let (mut missing, mut invalid) = (0, 0);
        let mut row_invalid;
        for record in reader.records() {
            let record = record.map_err(|e| SeriesError::Row {
                path: path.to_string(),
                line: e.position().map_or(0, |p| p.line() as usize),
                message: e.to_string(),
            })?;
            let line = record.position().map_or(0, |p| p.line() as usize);
            if record.iter().all(|c| c.is_empty()) {
                continue;
            }
            let row_err = |message: String| SeriesError::Row {
                path: path.to_string(),
                line,
                message,
            };
            let time_cell = record.get(time_idx).unwrap_or("");
            let time_ms = parse_time(time_cell).ok_or_else(|| {
                row_err(format!(
                    "column `{}`: `{time_cell}` is not a time stamp (ISO-8601 or Unix seconds)",
                    headers[time_idx]
                ))
            })?;
            if let Some(prev) = samples.last() {
                if time_ms == prev.time_ms {
                    return Err(row_err(format!(
                        "duplicate time stamp `{time_cell}` (also on line {})",
                        prev.line
                    )));
                }
                if time_ms < prev.time_ms {
                    return Err(row_err(format!(
                        "time stamp `{time_cell}` is earlier than the one on line {}: rows must be in time order",
                        prev.line
                    )));
                }
            }
            let cell = record.get(value_idx).unwrap_or("");
            row_invalid = false;
            let value = if is_missing(cell) {
                missing += 1;
                None
            } else {
                match check_value(cell, &options.kind) {
                    Ok(v) => Some(v),
                    Err(_) if options.invalid_as_missing => {
                        missing += 1;
                        invalid += 1;
                        row_invalid = true;
                        None
                    }
                    Err(reason) => {
                        return Err(row_err(format!(
                            "column `{}`: {reason} (use --invalid-as-missing to count such values as missing)",
                            headers[value_idx]
                        )));
                    }
                }
            };
            samples.push(Sample {
                time_ms,
                value,
                line,
                invalid: row_invalid,
            });
        }
        if samples.len() < 2 {
            return Err(columns_err(format!(
                "{} data row(s); need at least 2 to know the time step",
                samples.len()
            )));
        }
        let step_ms = modal_step(&samples);
        let gaps = find_gaps(&samples, step_ms);
        Ok(Series {
            path: path.to_string(),
            time_column: headers[time_idx].clone(),
            value_column: headers[value_idx].clone(),
            samples,
            step_s: step_ms as f64 / 1000.0,
            missing,
            invalid,
            gaps,
        })
    }
}

fn detect_delimiter(header: &str) -> Option<u8> {
    [b',', b';', b'\t']
        .into_iter()
        .map(|d| (d, header.bytes().filter(|&b| b == d).count()))
        .filter(|&(_, n)| n > 0)
        .max_by_key(|&(_, n)| n)
        .map(|(d, _)| d)
}

fn choose_column(
    headers: &[String],
    wanted: Option<&str>,
    hints: &[&str],
    exclude: Option<usize>,
    label: &str,
    flag: &str,
) -> Result<usize, String> {
    if let Some(name) = wanted {
        return headers
            .iter()
            .position(|h| h == name)
            .or_else(|| headers.iter().position(|h| h.eq_ignore_ascii_case(name)))
            .ok_or_else(|| {
                format!(
                    "no column `{name}` for the {label}; columns are: {}",
                    headers.join(", ")
                )
            });
    }
    let candidates: Vec<usize> = (0..headers.len())
        .filter(|&i| Some(i) != exclude)
        .filter(|&i| {
            let h = headers[i].to_ascii_lowercase();
            hints.iter().any(|hint| h.contains(hint))
        })
        .collect();
    match candidates.as_slice() {
        [one] => Ok(*one),
        [] if exclude.is_some() && headers.len() == 2 => Ok(1 - exclude.unwrap_or(0)),
        [] => Err(format!(
            "cannot tell which column holds the {label}; columns are: {}; choose one with {flag}",
            headers.join(", ")
        )),
        many => Err(format!(
            "several columns could hold the {label} ({}); choose one with {flag}",
            many.iter()
                .map(|&i| headers[i].as_str())
                .collect::<Vec<_>>()
                .join(", ")
        )),
    }
}

fn check_value(cell: &str, kind: &ValueKind) -> Result<f64, String> {
    let v: f64 = cell
        .parse()
        .map_err(|_| format!("`{cell}` is not a number"))?;
    if !v.is_finite() {
        return Err(format!("`{cell}` is not a finite {}", kind.label));
    }
    if v < kind.min || v > kind.max {
        return Err(format!(
            "{} `{cell}` is outside {}..={}",
            kind.label, kind.min, kind.max
        ));
    }
    Ok(v)
}

/// Parses a time stamp: RFC 3339 / ISO-8601 with `Z` or an offset, without one (taken as UTC),
/// with `T` or a space, optional seconds and fraction; or Unix seconds.
pub fn parse_time(cell: &str) -> Option<i64> {
    let cell = cell.trim();
    if cell.is_empty() {
        return None;
    }
    if let Ok(secs) = cell.parse::<f64>() {
        return secs
            .is_finite()
            .then(|| (secs * 1000.0).round() as i64)
            .filter(|_| secs.abs() < 1e13);
    }
    if let Ok(t) = DateTime::parse_from_rfc3339(cell) {
        return Some(t.timestamp_millis());
    }
    for f in [
        "%Y-%m-%dT%H:%M:%S%.f%:z",
        "%Y-%m-%d %H:%M:%S%.f%:z",
        "%Y-%m-%dT%H:%M:%S%.f%z",
        "%Y-%m-%d %H:%M:%S%.f%z",
        "%Y-%m-%dT%H:%M%:z",
        "%Y-%m-%d %H:%M%:z",
    ] {
        if let Ok(t) = DateTime::parse_from_str(cell, f) {
            return Some(t.timestamp_millis());
        }
    }
    let naive = cell.strip_suffix('Z').unwrap_or(cell);
    for f in [
        "%Y-%m-%dT%H:%M:%S%.f",
        "%Y-%m-%d %H:%M:%S%.f",
        "%Y-%m-%dT%H:%M",
        "%Y-%m-%d %H:%M",
    ] {
        if let Ok(t) = NaiveDateTime::parse_from_str(naive, f) {
            return Some(t.and_utc().timestamp_millis());
        }
    }
    None
}

/// RFC 3339 text of a Unix time in ms.
pub fn format_time(time_ms: i64) -> String {
    DateTime::from_timestamp_millis(time_ms)
        .map(|t| t.to_rfc3339_opts(chrono::SecondsFormat::Secs, true))
        .unwrap_or_else(|| format!("{time_ms} ms"))
}

fn modal_step(samples: &[Sample]) -> i64 {
    let mut diffs: Vec<i64> = samples
        .windows(2)
        .map(|w| w[1].time_ms - w[0].time_ms)
        .collect();
    diffs.sort_unstable();
    let (mut best, mut best_n) = (diffs[0], 0);
    let mut i = 0;
    while i < diffs.len() {
        let j = diffs[i..].partition_point(|&d| d == diffs[i]) + i;
        if j - i > best_n {
            (best, best_n) = (diffs[i], j - i);
        }
        i = j;
    }
    best
}

fn find_gaps(samples: &[Sample], step_ms: i64) -> Vec<Gap> {
    samples
        .windows(2)
        .filter_map(|w| {
            let d = w[1].time_ms - w[0].time_ms;
            (d > step_ms).then(|| Gap {
                after: format_time(w[0].time_ms),
                before: format_time(w[1].time_ms),
                absent_steps: (d / step_ms - 1).max(0) as u64 + u64::from(d % step_ms != 0),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wind(text: &str) -> Result<Series, SeriesError> {
        Series::parse(text, "w.csv", &ReadOptions::wind())
    }

    #[test]
    fn reads_iso_and_missing() {
        let s = wind(
            "timestamp_utc,wind_speed_mps\n2014-01-01T00:00:00Z,6.5\n2014-01-01T00:10:00Z,\n\
             2014-01-01T00:20:00Z,NaN\n2014-01-01T00:30:00Z,-999.0\n2014-01-01T00:40:00Z,7\n",
        )
        .unwrap();
        assert_eq!(s.len(), 5);
        assert_eq!(s.valid(), 2);
        assert_eq!(s.missing, 3);
        assert_eq!(s.step_s, 600.0);
        assert!(s.gaps.is_empty());
        assert_eq!(s.samples[4].line, 6);
        assert_eq!(s.value_column, "wind_speed_mps");
    }

    #[test]
    fn time_formats() {
        let utc = parse_time("2014-01-01T00:00:00Z").unwrap();
        assert_eq!(parse_time("2014-01-01T01:00:00+01:00"), Some(utc));
        assert_eq!(parse_time("2014-01-01 00:00:00"), Some(utc));
        assert_eq!(parse_time("2014-01-01T00:00"), Some(utc));
        assert_eq!(parse_time("2014-01-01 02:00:00+0200"), Some(utc));
        assert_eq!(parse_time("1388534400"), Some(utc));
        assert_eq!(parse_time("1388534400.0"), Some(utc));
        assert_eq!(parse_time("yesterday"), None);
        assert_eq!(format_time(utc), "2014-01-01T00:00:00Z");
    }

    #[test]
    fn delimiters_and_columns() {
        let s =
            wind("Date;T;Ws_avg;P_avg\n2014-01-01 00:00;1;5.0;100\n2014-01-01 00:10;1;6.0;200\n")
                .unwrap();
        assert_eq!(s.value_column, "Ws_avg");
        assert_eq!(s.time_column, "Date");
        let s = wind("time\tv\n0\t1.0\n600\t2.0\n").unwrap();
        assert_eq!(s.value_column, "v");
        let e = wind("time,a,b\n0,1,2\n600,1,2\n").unwrap_err();
        assert!(
            e.to_string().contains("choose one with --speed-column"),
            "{e}"
        );
        let e = wind("time,ws1,ws2\n0,1,2\n600,1,2\n").unwrap_err();
        assert!(e.to_string().contains("several columns"), "{e}");
        let mut o = ReadOptions::wind();
        o.value_column = Some("nope".into());
        let e = Series::parse("time,ws\n0,1\n600,2\n", "w.csv", &o).unwrap_err();
        assert_eq!(
            e.to_string(),
            "w.csv: no column `nope` for the wind speed; columns are: time, ws"
        );
    }

    #[test]
    fn errors_name_file_and_line() {
        let e = wind("time,ws\n0,1\n600,-3\n").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("w.csv:3: column `ws`: wind speed `-3` is outside 0..=100"),
            "{e}"
        );
        let e = wind("time,ws\n0,1\n600,101\n").unwrap_err();
        assert!(e.to_string().starts_with("w.csv:3:"), "{e}");
        let e = wind("time,ws\n0,1\n600,fast\n").unwrap_err();
        assert!(e.to_string().contains("`fast` is not a number"), "{e}");
        let e = wind("time,ws\n0,1\n0,2\n").unwrap_err();
        assert_eq!(
            e.to_string(),
            "w.csv:3: duplicate time stamp `0` (also on line 2)"
        );
        let e = wind("time,ws\n600,1\n0,2\n").unwrap_err();
        assert!(
            e.to_string().contains("earlier than the one on line 2"),
            "{e}"
        );
        let e = wind("time,ws\nmonday,1\n600,2\n").unwrap_err();
        assert!(e.to_string().starts_with("w.csv:2: column `time`"), "{e}");
        let e = wind("time,ws\n0,1\n").unwrap_err();
        assert!(e.to_string().contains("need at least 2"), "{e}");
        assert!(wind("").is_err());
        assert!(wind("just_one_column\n1\n2\n").is_err());
    }

    #[test]
    fn invalid_as_missing_and_gaps() {
        let mut o = ReadOptions::wind();
        o.invalid_as_missing = true;
        let s = Series::parse(
            "time,ws\n0,1\n600,-3\n1200,x\n3000,4\n3600,5\n",
            "w.csv",
            &o,
        )
        .unwrap();
        assert_eq!((s.missing, s.invalid, s.valid()), (2, 2, 3));
        assert_eq!(s.gaps.len(), 1);
        assert_eq!(s.gaps[0].absent_steps, 2);
        assert_eq!(s.expected_steps(), 7);
        let t = s.truncated(3);
        assert_eq!((t.len(), t.missing, t.invalid, t.gaps.len()), (3, 2, 2, 0));
        // Data gaps: rows 600 and 1200 missing, then 1800–2400 absent: one gap of 4 steps.
        let g = s.data_gaps();
        assert_eq!(g.len(), 1, "{g:?}");
        assert_eq!(g[0].absent_steps, 4);
        assert_eq!(g[0].after, "1970-01-01T00:10:00Z");
        assert_eq!(g[0].before, "1970-01-01T00:50:00Z");
        assert!((s.availability() - 3.0 / 7.0).abs() < 1e-12);
        let ends =
            Series::parse("time,ws\n0,\n600,1\n1200,\n", "w.csv", &ReadOptions::wind()).unwrap();
        let steps: Vec<u64> = ends.data_gaps().iter().map(|g| g.absent_steps).collect();
        assert_eq!(steps, vec![1, 1]);
    }
}
