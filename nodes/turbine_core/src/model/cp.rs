//! Power-coefficient surfaces c_P(λ, β) and the maximum power point.
//!
//! The default is the analytic c_P,2 of Slootweg et al. (2003), the curve that reproduces the
//! paper's Table I. A tabulated surface (rows λ, columns β) can be loaded from a ROSCO
//! `Cp_Ct_Cq.txt` performance file or from a delimited matrix.

use std::path::Path;

use thiserror::Error;

/// Errors loading a c_P table.
#[derive(Debug, Error, PartialEq)]
pub enum CpError {
    /// The file could not be read.
    #[error("{path}: cannot read c_P table: {message}")]
    Io {
        /// The file.
        path: String,
        /// The system's message.
        message: String,
    },
    /// The file's content is not a c_P table.
    #[error("{path}:{line}: {message}")]
    Format {
        /// The file.
        path: String,
        /// 1-based line (0 when the whole file is concerned).
        line: usize,
        /// What is wrong.
        message: String,
    },
}

/// A power-coefficient surface.
#[derive(Clone, Debug, PartialEq)]
pub enum CpSurface {
    /// Slootweg, Polinder, Kling (2003): the paper's c_P,2.
    Slootweg2003,
    /// A tabulated surface with bilinear interpolation.
    Table(CpTable),
}

impl CpSurface {
    /// c_P at tip-speed ratio `lambda` \[1\] and pitch `beta_deg` [°].
    #[inline]
    pub fn cp(&self, lambda: f64, beta_deg: f64) -> f64 {
        match self {
            CpSurface::Slootweg2003 => slootweg_2003(lambda, beta_deg),
            CpSurface::Table(t) => t.cp(lambda, beta_deg),
        }
    }

    /// The λ interval over which the surface is defined (searched for the MPP and equilibria).
    pub fn lambda_range(&self) -> (f64, f64) {
        match self {
            CpSurface::Slootweg2003 => (0.5, 20.0),
            CpSurface::Table(t) => (t.tsr[0], t.tsr[t.tsr.len() - 1]),
        }
    }

    /// The β interval of the surface intersected with `[min, max]`.
    pub fn pitch_range(&self, min: f64, max: f64) -> (f64, f64) {
        match self {
            CpSurface::Slootweg2003 => (min, max),
            CpSurface::Table(t) => (
                min.max(t.pitch_deg[0]),
                max.min(t.pitch_deg[t.pitch_deg.len() - 1]),
            ),
        }
    }

    /// c_P/λ as a function of λ at a fixed pitch `beta_deg`: what depends on β alone is
    /// computed once (the drive train's RK4 evaluates it four times per control period).
    pub fn at_pitch(&self, beta_deg: f64) -> CpAtPitch<'_> {
        match self {
            CpSurface::Slootweg2003 => {
                let beta_pow = if beta_deg > 0.0 {
                    beta_deg.powf(2.14)
                } else {
                    0.0
                };
                CpAtPitch::Slootweg {
                    shift: 0.02 * beta_deg,
                    inv_offset: 0.003 / (beta_deg * beta_deg * beta_deg + 1.0),
                    constant: 0.58 * beta_deg + 0.002 * beta_pow + 13.2,
                }
            }
            CpSurface::Table(t) => CpAtPitch::Table(t, beta_deg),
        }
    }

    /// A short name for reports.
    pub fn name(&self) -> String {
        match self {
            CpSurface::Slootweg2003 => "Slootweg 2003 (c_P,2)".to_string(),
            CpSurface::Table(t) => format!("table {}", t.source),
        }
    }
}

/// The analytic c_P,2 of Slootweg et al. (2003), β in degrees. Zero where the formula has no
/// meaning (λ − 0.02β ≤ 0).
#[inline]
pub fn slootweg_2003(lambda: f64, beta_deg: f64) -> f64 {
    let denom = lambda - 0.02 * beta_deg;
    if !(denom > 0.0) {
        return 0.0;
    }
    let beta3 = beta_deg * beta_deg * beta_deg;
    let inv_lambda_i = 1.0 / denom - 0.003 / (beta3 + 1.0);
    // β^2.14 is costly; β = 0 (regime II) is the common case.
    let beta_pow = if beta_deg > 0.0 {
        beta_deg.powf(2.14)
    } else {
        0.0
    };
    0.73 * (151.0 * inv_lambda_i - 0.58 * beta_deg - 0.002 * beta_pow - 13.2)
        * (-18.4 * inv_lambda_i).exp()
}

/// c_P at one pitch angle ([`CpSurface::at_pitch`]).
#[derive(Clone, Copy, Debug)]
pub enum CpAtPitch<'a> {
    /// [`slootweg_2003`] with its β terms evaluated.
    Slootweg {
        /// 0.02 β: 1/λ_i = 1/(λ − shift) − inv_offset.
        shift: f64,
        /// 0.003 / (β³ + 1).
        inv_offset: f64,
        /// 0.58 β + 0.002 β^2.14 + 13.2.
        constant: f64,
    },
    /// A table at pitch β.
    Table(&'a CpTable, f64),
}

impl CpAtPitch<'_> {
    /// c_P(λ)/λ for λ > 0: with β = 0 one division (1/λ serves both), as (5) needs it.
    #[inline]
    pub fn cp_over_lambda(&self, lambda: f64) -> f64 {
        match *self {
            CpAtPitch::Slootweg {
                shift,
                inv_offset,
                constant,
            } => {
                let inv_lambda = 1.0 / lambda;
                let inv_denom = if shift == 0.0 {
                    inv_lambda
                } else {
                    let denom = lambda - shift;
                    if !(denom > 0.0) {
                        return 0.0;
                    }
                    1.0 / denom
                };
                let inv_lambda_i = inv_denom - inv_offset;
                0.73 * (151.0 * inv_lambda_i - constant) * (-18.4 * inv_lambda_i).exp() * inv_lambda
            }
            CpAtPitch::Table(t, beta) => t.cp(lambda, beta) / lambda,
        }
    }
}

/// A tabulated c_P(λ, β): rows λ (ascending), columns β (ascending), bilinear interpolation,
/// clamped at the edges (as ROSCO's `interp2d`).
#[derive(Clone, Debug, PartialEq)]
pub struct CpTable {
    tsr: Vec<f64>,
    pitch_deg: Vec<f64>,
    /// Row-major: `cp[i * pitch.len() + j]` at `tsr[i]`, `pitch_deg[j]`.
    cp: Vec<f64>,
    source: String,
}

impl CpTable {
    /// Builds a table from its axes and row-major values; `source` names it in messages.
    pub fn new(
        tsr: Vec<f64>,
        pitch_deg: Vec<f64>,
        cp: Vec<f64>,
        source: &str,
    ) -> Result<Self, CpError> {
        let err = |message: String| CpError::Format {
            path: source.to_string(),
            line: 0,
            message,
        };
        if tsr.len() < 2 || pitch_deg.is_empty() {
            return Err(err(format!(
                "need at least 2 tip-speed ratios and 1 pitch angle, got {} and {}",
                tsr.len(),
                pitch_deg.len()
            )));
        }
        if cp.len() != tsr.len() * pitch_deg.len() {
            return Err(err(format!(
                "{} values for {} λ × {} β",
                cp.len(),
                tsr.len(),
                pitch_deg.len()
            )));
        }
        for (axis, v) in [("tip-speed ratio", &tsr), ("pitch", &pitch_deg)] {
            if v.iter().any(|x| !x.is_finite()) || v.windows(2).any(|w| w[1] <= w[0]) {
                return Err(err(format!(
                    "the {axis} axis must be finite and strictly increasing"
                )));
            }
        }
        if let Some(i) = cp.iter().position(|x| !x.is_finite()) {
            return Err(err(format!(
                "c_P value at λ = {}, β = {} is not finite",
                tsr[i / pitch_deg.len()],
                pitch_deg[i % pitch_deg.len()]
            )));
        }
        Ok(CpTable {
            tsr,
            pitch_deg,
            cp,
            source: source.to_string(),
        })
    }

    /// Reads a table file: a ROSCO `Cp_Ct_Cq.txt` (detected by its `# Pitch angle vector`
    /// comment), or a delimited matrix whose first row is a label followed by the β values [°]
    /// and whose other rows are λ followed by c_P (comma, semicolon, tab or spaces).
    pub fn read(path: &Path) -> Result<Self, CpError> {
        let shown = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|e| CpError::Io {
            path: shown.clone(),
            message: e.to_string(),
        })?;
        Self::parse(&text, &shown)
    }

    /// Parses table text; `source` names it in messages.
    pub fn parse(text: &str, source: &str) -> Result<Self, CpError> {
        if text
            .lines()
            .any(|l| l.trim_start().starts_with("# Pitch angle vector"))
        {
            Self::parse_rosco(text, source)
        } else {
            Self::parse_matrix(text, source)
        }
    }

    fn parse_matrix(text: &str, source: &str) -> Result<Self, CpError> {
        let mut pitch: Option<Vec<f64>> = None;
        let mut tsr = Vec::new();
        let mut cp = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line_no = n + 1;
            let t = line.trim();
            if t.is_empty() || t.starts_with('#') {
                continue;
            }
            let cells = split_cells(t);
            let err = |message: String| CpError::Format {
                path: source.to_string(),
                line: line_no,
                message,
            };
            match &pitch {
                None => {
                    if cells.len() < 2 {
                        return Err(err(
                            "header must be a label followed by the pitch angles [°]".into(),
                        ));
                    }
                    pitch = Some(parse_numbers(&cells[1..], source, line_no)?);
                }
                Some(p) => {
                    if cells.len() != p.len() + 1 {
                        return Err(err(format!(
                            "expected λ and {} c_P values, found {} cells",
                            p.len(),
                            cells.len()
                        )));
                    }
                    let v = parse_numbers(&cells, source, line_no)?;
                    tsr.push(v[0]);
                    cp.extend_from_slice(&v[1..]);
                }
            }
        }
        let pitch = pitch.ok_or_else(|| CpError::Format {
            path: source.to_string(),
            line: 0,
            message: "empty c_P table".into(),
        })?;
        Self::new(tsr, pitch, cp, source)
    }

    fn parse_rosco(text: &str, source: &str) -> Result<Self, CpError> {
        // Sections are introduced by comment lines; the value lines follow them.
        let mut pitch = None;
        let mut tsr = None;
        let mut cp: Vec<f64> = Vec::new();
        let mut rows = 0usize;
        #[derive(PartialEq)]
        enum Section {
            None,
            Pitch,
            Tsr,
            Cp,
            Other,
        }
        let mut section = Section::None;
        for (n, line) in text.lines().enumerate() {
            let t = line.trim();
            if t.is_empty() {
                continue;
            }
            if let Some(comment) = t.strip_prefix('#') {
                let c = comment.trim().to_ascii_lowercase();
                section = if c.starts_with("pitch angle vector") {
                    Section::Pitch
                } else if c.starts_with("tsr vector") {
                    Section::Tsr
                } else if c.starts_with("power coefficient") {
                    Section::Cp
                } else {
                    Section::Other
                };
                continue;
            }
            let cells = split_cells(t);
            match section {
                Section::Pitch => pitch = Some(parse_numbers(&cells, source, n + 1)?),
                Section::Tsr => tsr = Some(parse_numbers(&cells, source, n + 1)?),
                Section::Cp => {
                    let v = parse_numbers(&cells, source, n + 1)?;
                    if let Some(p) = &pitch
                        && v.len() != p.len()
                    {
                        return Err(CpError::Format {
                            path: source.to_string(),
                            line: n + 1,
                            message: format!(
                                "expected {} c_P values (one per pitch angle), found {}",
                                p.len(),
                                v.len()
                            ),
                        });
                    }
                    cp.extend(v);
                    rows += 1;
                }
                Section::None | Section::Other => {}
            }
        }
        let missing = |what: &str| CpError::Format {
            path: source.to_string(),
            line: 0,
            message: format!("ROSCO performance file without {what}"),
        };
        let pitch = pitch.ok_or_else(|| missing("a pitch angle vector"))?;
        let tsr = tsr.ok_or_else(|| missing("a TSR vector"))?;
        if rows != tsr.len() {
            return Err(CpError::Format {
                path: source.to_string(),
                line: 0,
                message: format!(
                    "{} power-coefficient rows for {} tip-speed ratios",
                    rows,
                    tsr.len()
                ),
            });
        }
        Self::new(tsr, pitch, cp, source)
    }

    /// Bilinear interpolation, clamped to the table's range.
    pub fn cp(&self, lambda: f64, beta_deg: f64) -> f64 {
        let (i, fi) = locate(&self.tsr, lambda);
        let (j, fj) = locate(&self.pitch_deg, beta_deg);
        let m = self.pitch_deg.len();
        let at = |a: usize, b: usize| self.cp[a * m + b];
        let j1 = (j + 1).min(m - 1);
        let i1 = (i + 1).min(self.tsr.len() - 1);
        let low = at(i, j) * (1.0 - fj) + at(i, j1) * fj;
        let high = at(i1, j) * (1.0 - fj) + at(i1, j1) * fj;
        low * (1.0 - fi) + high * fi
    }
}

/// The cell index below `x` and the fraction towards the next one, clamped to the axis.
fn locate(axis: &[f64], x: f64) -> (usize, f64) {
    let n = axis.len();
    if n == 1 || !(x > axis[0]) {
        return (0, 0.0);
    }
    if x >= axis[n - 1] {
        return (n - 1, 0.0);
    }
    let i = axis.partition_point(|&a| a <= x) - 1;
    (i, (x - axis[i]) / (axis[i + 1] - axis[i]))
}

fn split_cells(line: &str) -> Vec<&str> {
    let delimiter = [',', ';', '\t'].into_iter().find(|d| line.contains(*d));
    match delimiter {
        Some(d) => line.split(d).map(str::trim).collect(),
        None => line.split_whitespace().collect(),
    }
}

fn parse_numbers(cells: &[&str], source: &str, line: usize) -> Result<Vec<f64>, CpError> {
    cells
        .iter()
        .map(|c| {
            c.parse::<f64>().map_err(|_| CpError::Format {
                path: source.to_string(),
                line,
                message: format!("`{c}` is not a number"),
            })
        })
        .collect()
}

/// The maximum power point of a surface.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Mpp {
    /// λ*_opt \[1\].
    pub lambda_opt: f64,
    /// β_opt [°].
    pub beta_opt_deg: f64,
    /// c*_P,opt = c_P(λ*_opt, β_opt) \[1\].
    pub cp_opt: f64,
}

/// Finds the maximum of c_P over the surface's λ range and the pitch interval `[min, max]` [°]:
/// a grid search, then alternating golden-section refinement in λ and β.
pub fn find_mpp(surface: &CpSurface, pitch_min_deg: f64, pitch_max_deg: f64) -> Mpp {
    let (l0, l1) = surface.lambda_range();
    let (b0, b1) = surface.pitch_range(pitch_min_deg, pitch_max_deg);
    let nl = 400;
    let nb = if b1 > b0 { 120 } else { 0 };
    let dl = (l1 - l0) / nl as f64;
    let db = if nb > 0 { (b1 - b0) / nb as f64 } else { 0.0 };
    let (mut lam, mut beta, mut best) = (l0, b0, f64::NEG_INFINITY);
    for i in 0..=nl {
        for j in 0..=nb {
            let (l, b) = (l0 + dl * i as f64, b0 + db * j as f64);
            let c = surface.cp(l, b);
            if c > best {
                (lam, beta, best) = (l, b, c);
            }
        }
    }
    let (mut lw, mut bw) = (dl, db);
    for _ in 0..6 {
        lam = golden_max(
            |l| surface.cp(l, beta),
            (lam - lw).max(l0),
            (lam + lw).min(l1),
        );
        if nb > 0 {
            beta = golden_max(
                |b| surface.cp(lam, b),
                (beta - bw).max(b0),
                (beta + bw).min(b1),
            );
        }
        lw *= 0.5;
        bw *= 0.5;
    }
    // The grid maximum can be an interval end; keep whichever of the refinement and the end is
    // better.
    Mpp {
        lambda_opt: lam,
        beta_opt_deg: beta,
        cp_opt: surface.cp(lam, beta),
    }
}

/// Golden-section search for the maximum of a unimodal `f` on `[a, b]`.
pub fn golden_max(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    const INV_PHI: f64 = 0.618_033_988_749_894_8;
    let mut c = b - INV_PHI * (b - a);
    let mut d = a + INV_PHI * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..200 {
        if (b - a).abs() <= 1e-13 * (1.0 + a.abs() + b.abs()) {
            break;
        }
        if fc >= fd {
            b = d;
            d = c;
            fd = fc;
            c = b - INV_PHI * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + INV_PHI * (b - a);
            fd = f(d);
        }
    }
    let m = 0.5 * (a + b);
    // The ends can beat the interior when the maximum sits on the boundary.
    [a, m, b]
        .into_iter()
        .max_by(|x, y| f(*x).total_cmp(&f(*y)))
        .unwrap_or(m)
}

/// Bisection for a sign change of `f` on `[a, b]` (`f(a)` and `f(b)` of opposite signs).
pub fn bisect(f: impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> f64 {
    let mut fa = f(a);
    for _ in 0..200 {
        let m = 0.5 * (a + b);
        if m <= a || m >= b {
            break;
        }
        let fm = f(m);
        if fm == 0.0 {
            return m;
        }
        if (fm > 0.0) == (fa > 0.0) {
            a = m;
            fa = fm;
        } else {
            b = m;
        }
    }
    0.5 * (a + b)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slootweg_mpp_matches_model_md() {
        let mpp = find_mpp(&CpSurface::Slootweg2003, 0.0, 45.0);
        assert!((mpp.lambda_opt - 6.9077).abs() < 1e-3, "{mpp:?}");
        // model.md prints 0.44121; the maximum of the formula is 0.441199 (checked by a 1e-5 grid).
        assert!((mpp.cp_opt - 0.441199).abs() < 1e-6, "{mpp:?}");
        assert_eq!(mpp.beta_opt_deg, 0.0);
    }

    #[test]
    fn slootweg_guards() {
        assert_eq!(slootweg_2003(0.0, 0.0), 0.0);
        assert_eq!(slootweg_2003(-1.0, 0.0), 0.0);
        assert_eq!(slootweg_2003(0.5, 30.0), 0.0);
        assert!(slootweg_2003(6.9, 10.0) < slootweg_2003(6.9, 0.0));
    }

    #[test]
    fn cp_at_pitch_is_the_surface_over_lambda() {
        // The kernel the RK4 uses regroups the arithmetic: equal to rounding, every branch.
        let table = CpSurface::Table(CpTable::parse(MATRIX, "t.csv").unwrap());
        for surface in [CpSurface::Slootweg2003, table] {
            for beta in [0.0, 0.5, 3.0, 10.0, 30.0] {
                let at = surface.at_pitch(beta);
                for lambda in [1e-3, 0.3, 0.6, 2.0, 6.9, 11.0, 19.0] {
                    let want = surface.cp(lambda, beta) / lambda;
                    let got = at.cp_over_lambda(lambda);
                    assert!(
                        (got - want).abs() <= 1e-12 * want.abs().max(1e-3),
                        "{surface:?} β {beta} λ {lambda}: {got} vs {want}"
                    );
                }
            }
        }
    }

    const MATRIX: &str = "lambda\\beta, 0, 10\n2, 0.1, 0.05\n6, 0.4, 0.2\n10, 0.2, 0.1\n";

    #[test]
    fn matrix_table_interpolates_and_clamps() {
        let t = CpTable::parse(MATRIX, "t.csv").unwrap();
        assert!((t.cp(6.0, 0.0) - 0.4).abs() < 1e-12);
        assert!((t.cp(4.0, 5.0) - (0.25 * 0.5 + 0.125 * 0.5)).abs() < 1e-12);
        assert!((t.cp(0.0, -5.0) - 0.1).abs() < 1e-12);
        assert!((t.cp(20.0, 50.0) - 0.1).abs() < 1e-12);
        let mpp = find_mpp(&CpSurface::Table(t), 0.0, 90.0);
        assert!((mpp.lambda_opt - 6.0).abs() < 1e-6, "{mpp:?}");
        assert!((mpp.cp_opt - 0.4).abs() < 1e-9);
    }

    #[test]
    fn rosco_table() {
        let text = "# ----- Rotor performance tables -----\n\n\
            # Pitch angle vector, 2 entries - x axis (matrix columns) (deg)\n0.0 5.0\n\
            # TSR vector, 3 entries - y axis (matrix rows) (-)\n3.0 7.0 11.0\n\
            # Wind speed vector - z axis (m/s)\n11.4\n\n# Power coefficient\n\n\
            0.2 0.1\n0.45 0.3\n0.25 0.1\n\n# Thrust coefficient\n\n0.5 0.4\n0.8 0.6\n0.9 0.7\n";
        let t = CpTable::parse(text, "Cp_Ct_Cq.txt").unwrap();
        assert!((t.cp(7.0, 0.0) - 0.45).abs() < 1e-12);
        assert!((t.cp(9.0, 2.5) - (0.5 * 0.375 + 0.5 * 0.175)).abs() < 1e-12);
    }

    #[test]
    fn bad_tables() {
        let e = CpTable::parse("l, 0, 10\n2, 0.1\n", "t.csv").unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.csv:2: expected λ and 2 c_P values, found 2 cells"
        );
        let e = CpTable::parse("l, 0\n2, x\n3, 0.2\n", "t.csv").unwrap_err();
        assert_eq!(e.to_string(), "t.csv:2: `x` is not a number");
        let e = CpTable::parse("l, 0\n3, 0.1\n2, 0.2\n", "t.csv").unwrap_err();
        assert!(e.to_string().contains("strictly increasing"), "{e}");
        let e = CpTable::parse("", "t.csv").unwrap_err();
        assert!(e.to_string().contains("empty"), "{e}");
        let e = CpTable::read(Path::new("/nonexistent.csv")).unwrap_err();
        assert!(matches!(e, CpError::Io { .. }));
    }
}
