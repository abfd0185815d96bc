//! Long series for a chart: decimation per pixel column, runs of finite points.

/// Keeps the shape of a long polyline for `buckets` pixel columns: per bucket, its first point,
/// its minimum and maximum (in their order) and its last point.
pub(crate) fn decimate(
    points: &[(f64, f64)],
    x_range: (f64, f64),
    buckets: usize,
) -> Vec<(f64, f64)> {
    if points.len() <= 4 * buckets.max(1) {
        return points.to_vec();
    }
    let (x0, x1) = x_range;
    let width = (x1 - x0).max(f64::MIN_POSITIVE);
    let bucket_of = |x: f64| (((x - x0) / width * buckets as f64).floor().max(0.0)) as usize;
    let mut out = Vec::with_capacity(4 * buckets + 4);
    let mut i = 0;
    while i < points.len() {
        let b = bucket_of(points[i].0);
        let mut j = i;
        let (mut lo, mut hi) = (i, i);
        while j < points.len() && bucket_of(points[j].0) == b {
            if points[j].1 < points[lo].1 {
                lo = j;
            }
            if points[j].1 > points[hi].1 {
                hi = j;
            }
            j += 1;
        }
        let mut keep = [i, lo.min(hi), lo.max(hi), j - 1];
        keep.sort_unstable();
        let mut last = usize::MAX;
        for k in keep {
            if k != last {
                out.push(points[k]);
                last = k;
            }
        }
        i = j;
    }
    out
}

/// Splits a series with missing values into runs of consecutive finite points.
pub(crate) fn segments(
    values: impl IntoIterator<Item = Option<f64>>,
    x_of: impl Fn(usize) -> f64,
) -> Vec<Vec<(f64, f64)>> {
    let mut out: Vec<Vec<(f64, f64)>> = Vec::new();
    let mut cur: Vec<(f64, f64)> = Vec::new();
    for (i, v) in values.into_iter().enumerate() {
        match v.filter(|v| v.is_finite()) {
            Some(v) => cur.push((x_of(i), v)),
            None => {
                if !cur.is_empty() {
                    out.push(std::mem::take(&mut cur));
                }
            }
        }
    }
    if !cur.is_empty() {
        out.push(cur);
    }
    out
}
