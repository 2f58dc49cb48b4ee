//! Airfoil polars from Xfoil: profile drag and pitching moment of a spanwise strip as a function of its lift
//! coefficient and flap deflection (thesis 4.2.6-4.2.7 and Appendix B, manual steps 1-3).
//!
//! A polar set is a directory holding an index file, [`INDEX_FILE`] (`polars.toml`), and one Xfoil `pacc` file per
//! flap angle (written by `scripts/make-polars`):
//!
//! ```toml
//! airfoil = "MH 45"        # optional; informational
//! reynolds = 100000        # optional; when given, every file's header must agree (0.5 %)
//! ncrit = 9                # optional; likewise
//! hinge = 0.75             # optional; informational (x/c of the flap hinge the polars were made with)
//! [[polar]]
//! flap_deg = -7.5          # trailing edge down positive (Xfoil's convention)
//! file = "mh45_re100k_n9_f-7.5.pol"   # relative to the index file
//! ```
//!
//! # Why CL -> (CD, CM) on the attached branch
//! The vortex lattice gives each strip a lift coefficient, not an angle of attack (its effective incidence is
//! not defined once induced velocities and camber are in the lattice), so the thesis looks the polar up by CL
//! (4.2.7). CL(alpha) rises to CLmax and falls after stall, and falls below CLmin on the negative side, so
//! CL -> CD is double-valued over a whole polar. Each polar is therefore reduced at load time to its attached
//! branch: starting from the drag minimum, walk outward in alpha keeping every point whose CL goes beyond all
//! points kept so far (so CL is strictly monotone along the branch); a fall of more than [`STALL_CL_DROP`] below
//! the extreme so far marks stall and ends the branch. Smaller dips (laminar-bubble wiggles, typical of
//! Xfoil at Re = 1e5) are skipped, not treated as stall. The branch spans [CLmin, CLmax].
//!
//! # Interpolation and clamping
//! Linear in CL within a polar (exact at Xfoil's points), then linear in flap angle between the two
//! neighbouring polars. A CL beyond a polar's branch takes the branch's end value, as the thesis does with "the
//! last element in the table" (4.2.7); a flap angle beyond the table takes the nearest polar. Either sets
//! [`PolarLookup::clamped`], so the caller can count stalled strips instead of hiding them.
//!
//! # Speed
//! [`PolarSet::lookup`] allocates nothing and does no search over the Xfoil points: every branch carries a
//! uniform cell grid over CL (a few cells per segment, so the grids stay in the L1 cache) that maps a CL to its
//! segment with one branch-free correction step, plus a short loop where points bunch up; segments store slopes,
//! so there is no division; the flap segment is a branch-free count over the handful of flap angles, and
//! [`PolarSet::flap_blend`] lets a step do it once per control surface instead of once per strip. The result is still exactly the piecewise-linear
//! interpolant of Xfoil's points (no resampling error).

use std::fmt;
use std::path::{Path, PathBuf};

/// Name of the index file inside a polar directory.
pub const INDEX_FILE: &str = "polars.toml";

/// A CL fall this far below the highest (lowest, on the negative side) CL so far ends the attached branch.
pub const STALL_CL_DROP: f64 = 0.05;

/// Errors from reading a polar set; each names the file and, for a `pacc` file, the line.
#[derive(Debug, thiserror::Error)]
pub enum PolarError {
    /// A file could not be read.
    #[error("{}: cannot read: {source}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The index file is malformed or inconsistent with its polars.
    #[error("{}: {message}", path.display())]
    Index { path: PathBuf, message: String },
    /// A `pacc` file is malformed at a line (1-based).
    #[error("{}, line {line}: {message}", path.display())]
    Parse {
        path: PathBuf,
        line: usize,
        message: String,
    },
}

/// One Xfoil point, SI and radians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolarRow {
    pub alpha: f64,
    pub cl: f64,
    pub cd: f64,
    /// Pressure drag; NaN if the file has no `CDp` column.
    pub cdp: f64,
    /// Moment about the quarter chord, nose up positive.
    pub cm: f64,
}

/// Result of [`PolarSet::lookup`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PolarLookup {
    /// Profile drag coefficient.
    pub cd: f64,
    /// Profile moment coefficient about the quarter chord (nose up positive).
    pub cm: f64,
    /// The CL or the flap angle lay outside the table (or was NaN) and was clamped (thesis 4.2.7).
    pub clamped: bool,
}

/// The flap part of a [`PolarSet`] lookup (see [`PolarSet::flap_blend`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlapBlend {
    kind: BlendKind,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum BlendKind {
    /// At or beyond an end of the table (or a set of one polar): polar `i` alone; `outside` = clamped.
    One { i: usize, outside: bool },
    /// Between polars `i` and `i + 1`, weight `t` on `i + 1`.
    Two { i: usize, t: f64 },
    /// A NaN deflection.
    Nan,
}

impl Default for FlapBlend {
    fn default() -> Self {
        FlapBlend { kind: BlendKind::Nan }
    }
}

/// Polar `i` alone, or polars `i` and `i + 1` blended, from `eval(i) = (cd, cm, clamped)`. A macro, not a function
/// taking a closure: a closure is not inlined reliably, and a call per strip costs more than the lookup.
macro_rules! blend_polars {
    ($blend:expr, |$i:ident| $eval:expr) => {
        match $blend.kind {
            BlendKind::One { i, outside } => {
                let (cd, cm, clamped) = {
                    let $i = i;
                    $eval
                };
                PolarLookup { cd, cm, clamped: clamped || outside }
            }
            BlendKind::Two { i, t } => {
                let (cd0, cm0, c0) = {
                    let $i = i;
                    $eval
                };
                let (cd1, cm1, c1) = {
                    let $i = i + 1;
                    $eval
                };
                PolarLookup {
                    cd: cd0 + t * (cd1 - cd0),
                    cm: cm0 + t * (cm1 - cm0),
                    clamped: (c0 && t < 1.0) || (c1 && t > 0.0),
                }
            }
            BlendKind::Nan => PolarLookup { cd: f64::NAN, cm: f64::NAN, clamped: true },
        }
    };
}

/// A point of the attached branch.
#[derive(Clone, Copy, Debug)]
struct Node {
    cl: f64,
    cd: f64,
    cm: f64,
}

/// One linear piece of the branch: values at its lower end and slopes, so evaluation needs no division.
#[derive(Clone, Copy, Debug)]
struct Segment {
    cl0: f64,
    cd0: f64,
    cm0: f64,
    dcd_dcl: f64,
    dcm_dcl: f64,
}

/// Most cells the locator grid may have (32 KiB of `u32`); finer node spacing than span / this costs a short
/// loop in the rare cells that hold several nodes.
const MAX_CELLS: usize = 8192;

/// At most this many cells per segment. Xfoil points bunch up near stall (CL changes little per alpha step), so
/// "no coarser than the closest pair" alone gives 8192 cells (32 KiB) per polar for 80-160 points; a step looks
/// up every strip in two polars, and five such grids do not stay in the L1 cache next to the lattice's own
/// tables. Four cells per segment keep a grid at a few KiB; a cell that holds several points costs a step of
/// the short loops in `eval`, and the segment found is the same.
const CELLS_PER_SEGMENT: usize = 4;

/// The attached, CL-monotone part of a polar with its O(1) segment locator.
#[derive(Clone, Debug)]
struct Branch {
    nodes: Vec<Node>,
    /// `nodes.len() - 1` segments and a sentinel with `cl0 = +inf`, so "step to the next segment" needs no bound
    /// test.
    segments: Vec<Segment>,
    /// `cell_seg[k]`: the segment holding the left edge `cl_min + k h` of cell k. The cell width h is the smallest
    /// node spacing, or span / ([`CELLS_PER_SEGMENT`] segments) if that is coarser (up to [`MAX_CELLS`]): most
    /// cells hold at most one node and one branch-free step finds the segment; the rest take a short loop.
    cell_seg: Vec<u32>,
    inv_h: f64,
    /// Alpha (rad) of the branch's ends, for reports.
    alpha_min: f64,
    alpha_max: f64,
}

impl Branch {
    fn cl_min(&self) -> f64 {
        self.nodes[0].cl
    }

    fn cl_max(&self) -> f64 {
        self.nodes[self.nodes.len() - 1].cl
    }

    /// `(cd, cm, clamped)` at `cl`, linear between the branch's points, the end value beyond them. Always
    /// inlined, like the two lookups below: called from `AeroModel::evaluate`'s AVX build, a call would cost a
    /// `vzeroupper` and the spill of every live vector register per strip, more than the lookup itself.
    #[inline(always)]
    fn eval(&self, cl: f64) -> (f64, f64, bool) {
        let mut hint = 0;
        self.eval_from(cl, &mut hint)
    }

    /// The segment `i` with `cl0_i <= cl < cl0_(i+1)` (unique: the `cl0` increase strictly), for
    /// `cl_min <= cl < cl_max`.
    #[inline(always)]
    fn locate(&self, cl: f64) -> usize {
        let k = (((cl - self.nodes[0].cl) * self.inv_h) as usize).min(self.cell_seg.len() - 1);
        let mut i = self.cell_seg[k] as usize;
        // One branch-free step forward (the cell may hold one node), one back (rounding at the cell edge;
        // never below 0 since cl >= cl_min); the loops only run for cells finer than the grid allows.
        i += (self.segments[i + 1].cl0 <= cl) as usize;
        i -= (self.segments[i].cl0 > cl) as usize;
        while self.segments[i + 1].cl0 <= cl {
            i += 1;
        }
        while self.segments[i].cl0 > cl {
            i -= 1;
        }
        i
    }

    /// [`Branch::eval`], trying segment `*hint` first and leaving the segment used in it. A strip's CL moves
    /// little from one step to the next, so the hint is usually right; then the segment's loads do not wait
    /// for `cl` (they depend on the hint only) and the interpolation follows the comparison at once, where the
    /// locator is a chain of dependent loads. Either way the segment is the unique one holding `cl`: the same
    /// bits as `eval`, whatever the hint.
    #[inline(always)]
    fn eval_from(&self, cl: f64, hint: &mut u32) -> (f64, f64, bool) {
        let lo = self.nodes[0];
        let hi = self.nodes[self.nodes.len() - 1];
        if cl >= lo.cl && cl < hi.cl {
            let h = *hint as usize;
            let i = if h + 1 < self.segments.len() && self.segments[h].cl0 <= cl && cl < self.segments[h + 1].cl0 {
                h
            } else {
                let i = self.locate(cl);
                *hint = i as u32;
                i
            };
            let s = self.segments[i];
            let d = cl - s.cl0;
            (s.cd0 + d * s.dcd_dcl, s.cm0 + d * s.dcm_dcl, false)
        } else if cl == hi.cl {
            (hi.cd, hi.cm, false)
        } else if cl > hi.cl {
            (hi.cd, hi.cm, true)
        } else if cl < lo.cl {
            (lo.cd, lo.cm, true)
        } else {
            (f64::NAN, f64::NAN, true)
        }
    }

    /// The attached branch of `rows` (sorted by alpha), see the module documentation.
    fn from_rows(rows: &[PolarRow]) -> Result<Branch, String> {
        let k = (0..rows.len())
            .min_by(|&a, &b| rows[a].cd.total_cmp(&rows[b].cd))
            .ok_or_else(|| "no points".to_string())?;
        let mut up = vec![k];
        let mut extreme = rows[k].cl;
        for (i, r) in rows.iter().enumerate().skip(k + 1) {
            if r.cl > extreme {
                extreme = r.cl;
                up.push(i);
            } else if extreme - r.cl > STALL_CL_DROP {
                break;
            }
        }
        let mut down = Vec::new();
        extreme = rows[k].cl;
        for i in (0..k).rev() {
            let r = rows[i];
            if r.cl < extreme {
                extreme = r.cl;
                down.push(i);
            } else if r.cl - extreme > STALL_CL_DROP {
                break;
            }
        }
        let order: Vec<usize> = down.into_iter().rev().chain(up).collect();
        if order.len() < 2 {
            return Err(format!(
                "fewer than two points of attached flow around the drag minimum (alpha {:.3} deg): CL must rise \
                 with alpha there",
                rows[k].alpha.to_degrees()
            ));
        }
        let nodes: Vec<Node> = order
            .iter()
            .map(|&i| Node {
                cl: rows[i].cl,
                cd: rows[i].cd,
                cm: rows[i].cm,
            })
            .collect();
        let mut segments: Vec<Segment> = nodes
            .windows(2)
            .map(|w| {
                let inv = 1.0 / (w[1].cl - w[0].cl);
                Segment {
                    cl0: w[0].cl,
                    cd0: w[0].cd,
                    cm0: w[0].cm,
                    dcd_dcl: (w[1].cd - w[0].cd) * inv,
                    dcm_dcl: (w[1].cm - w[0].cm) * inv,
                }
            })
            .collect();
        segments.push(Segment {
            cl0: f64::INFINITY,
            cd0: f64::NAN,
            cm0: f64::NAN,
            dcd_dcl: f64::NAN,
            dcm_dcl: f64::NAN,
        });
        let cl_min = nodes[0].cl;
        let span = nodes[nodes.len() - 1].cl - cl_min;
        let min_spacing = nodes
            .windows(2)
            .map(|w| w[1].cl - w[0].cl)
            .fold(f64::INFINITY, f64::min);
        let cells = ((span / min_spacing).ceil() as usize)
            .min(CELLS_PER_SEGMENT * (nodes.len() - 1))
            .clamp(16, MAX_CELLS);
        let h = span / cells as f64;
        let mut cell_seg = Vec::with_capacity(cells);
        let mut seg = 0usize;
        for c in 0..cells {
            let x = cl_min + c as f64 * h;
            while seg + 2 < nodes.len() && nodes[seg + 1].cl <= x {
                seg += 1;
            }
            cell_seg.push(seg as u32);
        }
        Ok(Branch {
            nodes,
            segments,
            cell_seg,
            inv_h: 1.0 / h,
            alpha_min: rows[order[0]].alpha,
            alpha_max: rows[order[order.len() - 1]].alpha,
        })
    }
}

/// One Xfoil polar (one flap angle), as read from its `pacc` file.
#[derive(Clone, Debug)]
pub struct Polar {
    file: PathBuf,
    airfoil: String,
    reynolds: f64,
    mach: Option<f64>,
    ncrit: Option<f64>,
    flap_rad: f64,
    rows: Vec<PolarRow>,
    branch: Branch,
}

impl Polar {
    /// Read an Xfoil `pacc` file made at flap deflection `flap_rad`.
    pub fn load(path: &Path, flap_rad: f64) -> Result<Polar, PolarError> {
        let text = std::fs::read_to_string(path).map_err(|source| PolarError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        Polar::parse(path, &text, flap_rad)
    }

    /// Parse the text of an Xfoil `pacc` file; `path` is only used in error messages.
    ///
    /// The header must carry the airfoil name (`Calculated polar for:`) and the Reynolds number (`Re =`, Xfoil
    /// writes `0.100 e 6`); `Mach =` and `Ncrit =` are read when present. Columns are found by name on the line
    /// that starts with `alpha` (`alpha`, `CL`, `CD`, `CM` required, `CDp` optional), which must be followed by
    /// Xfoil's dashed rule; rows must have strictly increasing alpha.
    pub fn parse(path: &Path, text: &str, flap_rad: f64) -> Result<Polar, PolarError> {
        let err = |line: usize, message: String| PolarError::Parse {
            path: path.to_path_buf(),
            line,
            message,
        };
        let mut airfoil: Option<String> = None;
        let mut reynolds: Option<f64> = None;
        let mut mach: Option<f64> = None;
        let mut ncrit: Option<f64> = None;
        let mut columns: Option<(usize, Columns)> = None;
        let mut rule_seen = false;
        let mut rows: Vec<PolarRow> = Vec::new();
        let mut last_line = 0;
        for (idx, raw) in text.lines().enumerate() {
            let line_no = idx + 1;
            last_line = line_no;
            let line = raw.trim();
            if line.is_empty() {
                continue;
            }
            match &columns {
                None => {
                    if let Some(rest) = after(line, "Calculated polar for:") {
                        airfoil = Some(rest.trim().to_string());
                    }
                    if let Some(rest) = after(line, "Re =") {
                        reynolds = Some(parse_xfoil_number(rest).ok_or_else(|| {
                            err(
                                line_no,
                                format!("cannot read the Reynolds number after `Re =` in `{line}`"),
                            )
                        })?);
                    }
                    if let Some(rest) = after(line, "Mach =") {
                        mach = parse_xfoil_number(rest);
                    }
                    if let Some(rest) = after(line, "Ncrit =") {
                        ncrit = parse_xfoil_number(rest);
                    }
                    if line
                        .split_whitespace()
                        .next()
                        .is_some_and(|t| t.eq_ignore_ascii_case("alpha"))
                    {
                        if airfoil.is_none() {
                            return Err(err(
                                line_no,
                                "not an Xfoil polar: no `Calculated polar for:` line (airfoil name) before the column \
                                 line"
                                    .into(),
                            ));
                        }
                        if reynolds.is_none() {
                            return Err(err(
                                line_no,
                                "Xfoil polar header has no `Re =` (Reynolds number) before the column line".into(),
                            ));
                        }
                        columns =
                            Some((line_no, Columns::find(line).map_err(|m| err(line_no, m))?));
                    }
                }
                Some((_, cols)) => {
                    if !rule_seen {
                        if !line.starts_with("---") {
                            return Err(err(
                                line_no,
                                "expected Xfoil's dashed rule `------` below the column line"
                                    .into(),
                            ));
                        }
                        rule_seen = true;
                        continue;
                    }
                    let tokens: Vec<&str> = line.split_whitespace().collect();
                    let row = cols.row(&tokens).map_err(|m| err(line_no, m))?;
                    if let Some(prev) = rows.last()
                        && row.alpha <= prev.alpha
                    {
                        return Err(err(
                            line_no,
                            format!(
                                "alpha {:.3} deg does not increase on the previous row's {:.3} deg (rows must be \
                                 sorted by increasing alpha, as scripts/make-polars writes them)",
                                row.alpha.to_degrees(),
                                prev.alpha.to_degrees()
                            ),
                        ));
                    }
                    rows.push(row);
                }
            }
        }
        let Some((column_line, _)) = columns else {
            let message = if text.trim().is_empty() {
                "empty file: expected an Xfoil polar (pacc) header".to_string()
            } else {
                "no column line (`alpha CL CD CDp CM ...`): not an Xfoil polar (pacc) file"
                    .to_string()
            };
            return Err(err(last_line.max(1), message));
        };
        if rows.is_empty() {
            return Err(err(
                last_line.max(column_line),
                "no data rows after the column header (Xfoil converged no point?)".into(),
            ));
        }
        let branch = Branch::from_rows(&rows).map_err(|m| err(column_line, m))?;
        Ok(Polar {
            file: path.to_path_buf(),
            airfoil: airfoil.unwrap_or_default(),
            reynolds: reynolds.unwrap_or(f64::NAN),
            mach,
            ncrit,
            flap_rad,
            rows,
            branch,
        })
    }

    /// The file this polar was read from.
    pub fn file(&self) -> &Path {
        &self.file
    }
    /// Airfoil name from the header.
    pub fn airfoil(&self) -> &str {
        &self.airfoil
    }
    pub fn reynolds(&self) -> f64 {
        self.reynolds
    }
    pub fn mach(&self) -> Option<f64> {
        self.mach
    }
    pub fn ncrit(&self) -> Option<f64> {
        self.ncrit
    }
    /// Flap deflection, trailing edge down positive, rad.
    pub fn flap_rad(&self) -> f64 {
        self.flap_rad
    }
    /// Every point of the file, alpha increasing.
    pub fn rows(&self) -> &[PolarRow] {
        &self.rows
    }
    /// Lift range of the attached branch (the stall limits used for clamping).
    pub fn cl_range(&self) -> (f64, f64) {
        (self.branch.cl_min(), self.branch.cl_max())
    }
    /// Angle of attack range of the attached branch, rad.
    pub fn alpha_range(&self) -> (f64, f64) {
        (self.branch.alpha_min, self.branch.alpha_max)
    }
    /// Smallest profile drag in the file.
    pub fn cd_min(&self) -> f64 {
        self.rows.iter().map(|r| r.cd).fold(f64::INFINITY, f64::min)
    }
    /// `(cd, cm, clamped)` at `cl` on this polar alone.
    pub fn eval(&self, cl: f64) -> (f64, f64, bool) {
        self.branch.eval(cl)
    }
}

/// Column positions of a `pacc` file.
#[derive(Clone, Copy, Debug)]
struct Columns {
    alpha: usize,
    cl: usize,
    cd: usize,
    cdp: Option<usize>,
    cm: usize,
    names: [&'static str; 4],
    count: usize,
}

impl Columns {
    fn find(line: &str) -> Result<Columns, String> {
        let names: Vec<&str> = line.split_whitespace().collect();
        let pos = |want: &str| names.iter().position(|n| n.eq_ignore_ascii_case(want));
        let need = |want: &str| {
            pos(want).ok_or_else(|| format!("column line has no `{want}` column: `{line}`"))
        };
        let alpha = need("alpha")?;
        let cl = need("CL")?;
        let cd = need("CD")?;
        let cm = need("CM")?;
        let cdp = pos("CDp");
        let count = [alpha, cl, cd, cm, cdp.unwrap_or(0)]
            .into_iter()
            .max()
            .unwrap_or(0)
            + 1;
        Ok(Columns {
            alpha,
            cl,
            cd,
            cdp,
            cm,
            names: ["alpha", "CL", "CD", "CM"],
            count,
        })
    }

    fn row(&self, tokens: &[&str]) -> Result<PolarRow, String> {
        if tokens.len() < self.count {
            return Err(format!(
                "expected at least {} columns (alpha CL CD ... CM), found {}: `{}`",
                self.count,
                tokens.len(),
                tokens.join(" ")
            ));
        }
        let num = |i: usize, name: &str| -> Result<f64, String> {
            let t = tokens[i];
            match t.parse::<f64>() {
                Ok(v) if v.is_finite() => Ok(v),
                _ => Err(format!("column `{name}`: `{t}` is not a finite number")),
            }
        };
        let [na, ncl, ncd, ncm] = self.names;
        let alpha_deg = num(self.alpha, na)?;
        let cl = num(self.cl, ncl)?;
        let cd = num(self.cd, ncd)?;
        let cm = num(self.cm, ncm)?;
        let cdp = match self.cdp {
            Some(i) => num(i, "CDp")?,
            None => f64::NAN,
        };
        if cd <= 0.0 {
            return Err(format!("column `CD`: {cd} must be positive"));
        }
        Ok(PolarRow {
            alpha: alpha_deg.to_radians(),
            cl,
            cd,
            cdp,
            cm,
        })
    }
}

/// The text after `key` in `line`, if `key` occurs.
fn after<'a>(line: &'a str, key: &str) -> Option<&'a str> {
    line.find(key).map(|i| &line[i + key.len()..])
}

/// First number of `text`, in Xfoil's header notation: `0.100 e 6` (mantissa, `e`, exponent as separate
/// tokens), or a plain number.
fn parse_xfoil_number(text: &str) -> Option<f64> {
    let mut tokens = text.split_whitespace();
    let mantissa: f64 = tokens.next()?.parse().ok()?;
    let mut rest = tokens.clone();
    let value = match (rest.next(), rest.next()) {
        (Some(e), Some(exp)) if e.eq_ignore_ascii_case("e") => {
            mantissa * 10f64.powi(exp.parse::<i32>().ok()?)
        }
        _ => mantissa,
    };
    value.is_finite().then_some(value)
}

/// Index file layout (`polars.toml`).
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct IndexFile {
    #[allow(dead_code)]
    airfoil: Option<String>,
    reynolds: Option<f64>,
    ncrit: Option<f64>,
    #[allow(dead_code)]
    hinge: Option<f64>,
    polar: Vec<IndexEntry>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct IndexEntry {
    flap_deg: f64,
    file: String,
}

/// One airfoil's polars at several flap angles, sorted by flap angle.
#[derive(Clone)]
pub struct PolarSet {
    polars: Vec<Polar>,
    /// Flap angles of `polars`, rad, strictly increasing.
    flaps: Vec<f64>,
    /// `1 / (flaps[i + 1] - flaps[i])`.
    inv_dflap: Vec<f64>,
}

impl fmt::Debug for PolarSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut l = f.debug_list();
        for p in &self.polars {
            l.entry(&format_args!(
                "{} flap {:+.2} deg: CL {:.4}..{:.4}",
                p.file.display(),
                p.flap_rad.to_degrees(),
                p.branch.cl_min(),
                p.branch.cl_max()
            ));
        }
        l.finish()
    }
}

impl PolarSet {
    /// Read a polar directory: `dir/polars.toml` and the `pacc` files it names. `dir` may also be the index
    /// file itself.
    pub fn load(dir: &Path) -> Result<PolarSet, PolarError> {
        let (index_path, base) = if dir.is_file() {
            (
                dir.to_path_buf(),
                dir.parent().map(Path::to_path_buf).unwrap_or_default(),
            )
        } else {
            (dir.join(INDEX_FILE), dir.to_path_buf())
        };
        let text = std::fs::read_to_string(&index_path).map_err(|source| PolarError::Io {
            path: index_path.clone(),
            source,
        })?;
        let index_err = |message: String| PolarError::Index {
            path: index_path.clone(),
            message,
        };
        let index: IndexFile = toml::from_str(&text).map_err(|e| index_err(e.to_string()))?;
        if index.polar.is_empty() {
            return Err(index_err("no [[polar]] entries".into()));
        }
        let mut polars = Vec::with_capacity(index.polar.len());
        for (i, entry) in index.polar.iter().enumerate() {
            if !entry.flap_deg.is_finite() || entry.flap_deg.abs() > 90.0 {
                return Err(index_err(format!(
                    "polar[{i}].flap_deg = {} is not an angle in -90..90 deg",
                    entry.flap_deg
                )));
            }
            let polar = Polar::load(&base.join(&entry.file), entry.flap_deg.to_radians())?;
            for (key, stated, found) in [
                ("reynolds", index.reynolds, Some(polar.reynolds)),
                ("ncrit", index.ncrit, polar.ncrit),
            ] {
                if let (Some(stated), Some(found)) = (stated, found)
                    && (found - stated).abs() > 0.005 * stated.abs()
                {
                    return Err(index_err(format!(
                        "{key} = {stated}, but {} was made with {found}",
                        polar.file.display()
                    )));
                }
            }
            polars.push(polar);
        }
        polars.sort_by(|a, b| a.flap_rad.total_cmp(&b.flap_rad));
        for w in polars.windows(2) {
            if w[0].flap_rad == w[1].flap_rad {
                return Err(index_err(format!(
                    "flap_deg = {} appears twice ({} and {})",
                    w[0].flap_rad.to_degrees(),
                    w[0].file.display(),
                    w[1].file.display()
                )));
            }
            if (w[0].reynolds - w[1].reynolds).abs() > 0.005 * w[0].reynolds.abs() {
                return Err(index_err(format!(
                    "polars at different Reynolds numbers cannot be interpolated in flap angle: {} has Re {}, {} has \
                     Re {}",
                    w[0].file.display(),
                    w[0].reynolds,
                    w[1].file.display(),
                    w[1].reynolds
                )));
            }
        }
        let flaps: Vec<f64> = polars.iter().map(|p| p.flap_rad).collect();
        let inv_dflap = flaps.windows(2).map(|w| 1.0 / (w[1] - w[0])).collect();
        Ok(PolarSet {
            polars,
            flaps,
            inv_dflap,
        })
    }

    /// Profile drag and moment at lift coefficient `cl` and flap deflection `flap_rad` (trailing edge down
    /// positive). Allocation-free; see the module documentation for interpolation and clamping. The same as
    /// [`PolarSet::flap_blend`] followed by [`PolarSet::lookup_blend`], bit for bit.
    #[inline]
    pub fn lookup(&self, cl: f64, flap_rad: f64) -> PolarLookup {
        self.lookup_blend(cl, &self.flap_blend(flap_rad))
    }

    /// The flap half of a lookup: which polars and which weight a deflection uses. It depends on the deflection
    /// only, so a step computes it once per control surface, not once per strip.
    #[inline(always)]
    pub fn flap_blend(&self, flap_rad: f64) -> FlapBlend {
        let n = self.flaps.len();
        let first = self.flaps[0];
        let last = self.flaps[n - 1];
        if n == 1 || flap_rad <= first || flap_rad >= last {
            let (i, outside) = if n == 1 || flap_rad <= first {
                (0, flap_rad < first || flap_rad.is_nan())
            } else {
                (n - 1, flap_rad > last)
            };
            let outside = outside || flap_rad.is_nan() || (n == 1 && flap_rad != first);
            return FlapBlend { kind: BlendKind::One { i, outside } };
        }
        if flap_rad.is_nan() {
            return FlapBlend { kind: BlendKind::Nan };
        }
        // first < flap < last here: the segment is the number of inner flap angles below it (branch-free).
        let mut i = 0;
        for &f in &self.flaps[1..n - 1] {
            i += (f < flap_rad) as usize;
        }
        let t = (flap_rad - self.flaps[i]) * self.inv_dflap[i];
        FlapBlend { kind: BlendKind::Two { i, t } }
    }

    /// The lift half of a lookup, with a blend from [`PolarSet::flap_blend`] of this set.
    #[inline(always)]
    pub fn lookup_blend(&self, cl: f64, blend: &FlapBlend) -> PolarLookup {
        blend_polars!(blend, |i| self.polars[i].branch.eval(cl))
    }

    /// [`PolarSet::lookup_blend`] for a caller that looks up the same strip step after step: `hints` holds, per
    /// polar of the set (length at least `polars().len()`), the segment the last lookup used. Any hints give
    /// the same bits as `lookup_blend`; right ones save the segment search (see `Branch::eval_from`).
    #[inline(always)]
    pub fn lookup_blend_hinted(&self, cl: f64, blend: &FlapBlend, hints: &mut [u32]) -> PolarLookup {
        blend_polars!(blend, |i| self.polars[i].branch.eval_from(cl, &mut hints[i]))
    }

    /// The polars, sorted by flap angle.
    pub fn polars(&self) -> &[Polar] {
        &self.polars
    }

    /// Smallest and largest flap angle in the table, rad.
    pub fn flap_range(&self) -> (f64, f64) {
        (self.flaps[0], self.flaps[self.flaps.len() - 1])
    }

    /// Attached-flow lift range at `flap_rad` (each end interpolated linearly in flap angle, clamped to the table):
    /// a CL outside it is stall in the sense of thesis 4.2.7.
    pub fn cl_range(&self, flap_rad: f64) -> (f64, f64) {
        let n = self.flaps.len();
        if n == 1 || flap_rad <= self.flaps[0] || flap_rad.is_nan() {
            return self.polars[0].cl_range();
        }
        if flap_rad >= self.flaps[n - 1] {
            return self.polars[n - 1].cl_range();
        }
        let mut i = 0;
        while self.flaps[i + 1] < flap_rad {
            i += 1;
        }
        let t = (flap_rad - self.flaps[i]) / (self.flaps[i + 1] - self.flaps[i]);
        let (a0, b0) = self.polars[i].cl_range();
        let (a1, b1) = self.polars[i + 1].cl_range();
        (a0 + t * (a1 - a0), b0 + t * (b1 - b0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::{AtomicUsize, Ordering};

    /// A scratch directory removed on drop (tests leave nothing in /tmp).
    struct Scratch(PathBuf);

    impl Scratch {
        fn new(tag: &str) -> Scratch {
            static COUNTER: AtomicUsize = AtomicUsize::new(0);
            let n = COUNTER.fetch_add(1, Ordering::Relaxed);
            let dir = std::env::temp_dir()
                .join(format!("nuri-polar-test-{}-{tag}-{n}", std::process::id()));
            std::fs::create_dir_all(&dir).unwrap();
            Scratch(dir)
        }
        fn write(&self, name: &str, text: &str) -> PathBuf {
            let p = self.0.join(name);
            std::fs::write(&p, text).unwrap();
            p
        }
    }

    impl Drop for Scratch {
        fn drop(&mut self) {
            let _ = std::fs::remove_dir_all(&self.0);
        }
    }

    const HEADER: &str = "  \n       XFOIL         Version 6.99\n  \n Calculated polar for: TEST 12\n  \n 1 1 Reynolds \
                          number fixed          Mach number fixed\n  \n xtrf =   1.000 (top)        1.000 (bottom)\n \
                          Mach =   0.000     Re =     0.100 e 6     Ncrit =   9.000  9.000\n  \n   alpha    CL        \
                          CD       CDp       CM     Top_Xtr  Bot_Xtr\n  ------ -------- --------- --------- -------- \
                          -------- --------\n";

    /// Flap 0: CL = 0.1 alpha + 0.2 up to a peak of 1.0 at 8 deg, then stall; a wiggle at 5 deg; CD min at 0 deg.
    const ROWS_F0: &str = "\
 -4.000  -0.2000   0.03000   0.01   0.0100   1.0 1.0
 -2.000   0.0000   0.02000   0.01   0.0000   1.0 1.0
  0.000   0.2000   0.01000   0.01  -0.0200   1.0 1.0
  2.000   0.4000   0.01200   0.01  -0.0300   1.0 1.0
  4.000   0.6000   0.01600   0.01  -0.0400   1.0 1.0
  5.000   0.5900   0.01800   0.01  -0.0410   1.0 1.0
  6.000   0.8000   0.02000   0.01  -0.0420   1.0 1.0
  8.000   1.0000   0.03000   0.01  -0.0450   1.0 1.0
 10.000   0.9000   0.08000   0.01  -0.0600   1.0 1.0
 12.000   1.1000   0.20000   0.01  -0.0900   1.0 1.0
";
    /// Flap 10 deg: the same shape shifted up in CL by 0.4, more drag, more nose-down moment.
    const ROWS_F10: &str = "\
 -4.000   0.2000   0.04000   0.01  -0.0900   1.0 1.0
 -2.000   0.4000   0.03000   0.01  -0.1000   1.0 1.0
  0.000   0.6000   0.02000   0.01  -0.1200   1.0 1.0
  2.000   0.8000   0.02200   0.01  -0.1300   1.0 1.0
  4.000   1.0000   0.02600   0.01  -0.1400   1.0 1.0
  6.000   1.2000   0.03000   0.01  -0.1420   1.0 1.0
  8.000   1.4000   0.04000   0.01  -0.1450   1.0 1.0
 10.000   1.3000   0.09000   0.01  -0.1600   1.0 1.0
";

    fn tiny_set(s: &Scratch) -> PolarSet {
        s.write("f0.pol", &format!("{HEADER}{ROWS_F0}"));
        s.write("f10.pol", &format!("{HEADER}{ROWS_F10}"));
        s.write(
            INDEX_FILE,
            "reynolds = 100000\nncrit = 9\n[[polar]]\nflap_deg = 10\nfile = \"f10.pol\"\n[[polar]]\nflap_deg = 0\nfile \
             = \"f0.pol\"\n",
        );
        PolarSet::load(&s.0).unwrap()
    }

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-12
    }

    #[test]
    fn header_and_branch_of_a_hand_written_file() {
        let s = Scratch::new("header");
        let set = tiny_set(&s);
        let p = &set.polars()[0];
        assert_eq!(p.airfoil(), "TEST 12");
        assert!(close(p.reynolds(), 1.0e5));
        assert_eq!(p.ncrit(), Some(9.0));
        assert_eq!(p.mach(), Some(0.0));
        assert_eq!(p.rows().len(), 10);
        assert!(close(p.rows()[2].alpha, 0.0) && close(p.rows()[3].alpha, 2f64.to_radians()));
        // Branch: 5 deg wiggle skipped, ends at the CL peak of 8 deg; the 12 deg post-stall point (CL 1.1,
        // above the peak) lies beyond the stall drop and is not part of it.
        assert_eq!(p.cl_range(), (-0.2, 1.0));
        assert!(close(p.alpha_range().1, 8f64.to_radians()));
        assert!(close(p.cd_min(), 0.01));
        assert_eq!(set.polars()[1].cl_range(), (0.2, 1.4));
        assert!(close(set.flap_range().1, 10f64.to_radians()));
    }

    #[test]
    fn interpolation_is_exact_at_nodes_and_midway() {
        let s = Scratch::new("interp");
        let set = tiny_set(&s);
        let f10 = 10f64.to_radians();
        // At Xfoil's own points.
        let l = set.lookup(0.4, 0.0);
        assert!(
            close(l.cd, 0.012) && close(l.cm, -0.03) && !l.clamped,
            "{l:?}"
        );
        let l = set.lookup(0.8, 0.0); // after the skipped wiggle: the 6 deg point
        assert!(
            close(l.cd, 0.020) && close(l.cm, -0.042) && !l.clamped,
            "{l:?}"
        );
        let l = set.lookup(1.0, f10);
        assert!(
            close(l.cd, 0.026) && close(l.cm, -0.14) && !l.clamped,
            "{l:?}"
        );
        // Midway in CL: between 0.6 (0.016, -0.040) and 0.8 (0.020, -0.042), the 0.59 wiggle skipped.
        let l = set.lookup(0.7, 0.0);
        assert!(close(l.cd, 0.018) && close(l.cm, -0.041), "{l:?}");
        // Midway in flap at CL 0.6: flap 0 gives (0.016, -0.040), flap 10 gives (0.020, -0.120).
        let l = set.lookup(0.6, 5f64.to_radians());
        assert!(
            close(l.cd, 0.018) && close(l.cm, -0.080) && !l.clamped,
            "{l:?}"
        );
        // Both at once, CL 0.5 and flap 2.5 deg: flap 0 gives (0.014, -0.035); on flap 10, CL 0.5 lies between
        // 0.4 (0.030, -0.100) and 0.6 (0.020, -0.120): (0.025, -0.110); a quarter of the way: 0.01675, -0.05375.
        let l = set.lookup(0.5, 2.5f64.to_radians());
        assert!(close(l.cd, 0.01675) && close(l.cm, -0.05375), "{l:?}");
    }

    #[test]
    fn beyond_the_table_clamps_and_flags() {
        let s = Scratch::new("clamp");
        let set = tiny_set(&s);
        // Above CLmax of flap 0: the stall point's values (thesis 4.2.7), flagged.
        let l = set.lookup(1.3, 0.0);
        assert!(
            close(l.cd, 0.03) && close(l.cm, -0.045) && l.clamped,
            "{l:?}"
        );
        let l = set.lookup(-1.0, 0.0);
        assert!(close(l.cd, 0.03) && close(l.cm, 0.01) && l.clamped, "{l:?}");
        // Flap beyond the table: the nearest polar, flagged even though CL is inside it.
        let l = set.lookup(0.6, 20f64.to_radians());
        assert!(
            close(l.cd, 0.020) && close(l.cm, -0.12) && l.clamped,
            "{l:?}"
        );
        let l = set.lookup(0.4, -5f64.to_radians());
        assert!(close(l.cd, 0.012) && l.clamped, "{l:?}");
        // Between flaps, one neighbour stalled: CL 1.2 is inside flap 10 but beyond flap 0.
        let l = set.lookup(1.2, 5f64.to_radians());
        assert!(
            close(l.cd, 0.5 * (0.03 + 0.03)) && close(l.cm, 0.5 * (-0.045 - 0.142)) && l.clamped,
            "{l:?}"
        );
        // At exactly flap 10 deg the flap 0 polar has zero weight: no flag.
        assert!(!set.lookup(1.2, 10f64.to_radians()).clamped);
        // NaN in, NaN out, flagged.
        let l = set.lookup(f64::NAN, 0.1);
        assert!(l.cd.is_nan() && l.clamped);
        assert!(set.lookup(0.5, f64::NAN).clamped);
    }

    #[test]
    fn cell_locator_agrees_with_a_linear_scan() {
        let s = Scratch::new("scan");
        let set = tiny_set(&s);
        let p = &set.polars()[0];
        let nodes = &p.branch.nodes;
        for k in 0..=1200 {
            let cl = -0.2 + 1.2 * k as f64 / 1200.0;
            let i = (0..nodes.len() - 1)
                .find(|&i| cl <= nodes[i + 1].cl)
                .unwrap();
            let t = (cl - nodes[i].cl) / (nodes[i + 1].cl - nodes[i].cl);
            let cd = nodes[i].cd + t * (nodes[i + 1].cd - nodes[i].cd);
            let (got, _, clamped) = p.eval(cl);
            assert!(
                (got - cd).abs() < 1e-14 && !clamped,
                "cl {cl}: {got} vs {cd}"
            );
        }
    }

    /// Any segment hint, right, wrong or out of range, gives the bits of the plain lookup, and leaves the segment
    /// that holds the CL: across nodes, ends, beyond the table, NaN, and in both polars of a flap blend.
    #[test]
    fn hinted_lookup_is_the_plain_lookup_bit_for_bit() {
        let s = Scratch::new("hint");
        let set = tiny_set(&s);
        let bits = |l: PolarLookup| (l.cd.to_bits(), l.cm.to_bits(), l.clamped);
        let mut probes: Vec<f64> = set.polars().iter().flat_map(|p| p.branch.nodes.iter().map(|n| n.cl)).collect();
        probes.extend((0..=400).map(|k| -0.5 + 2.2 * k as f64 / 400.0));
        probes.extend([f64::NAN, f64::INFINITY, f64::NEG_INFINITY, 1.0 - 1e-16, -0.2 + 1e-17]);
        let mut checked = 0;
        for flap_deg in [-3.0f64, 0.0, 2.5, 7.0, 10.0, 12.0] {
            let blend = set.flap_blend(flap_deg.to_radians());
            for start in [0u32, 1, 3, 7, 1000] {
                let mut hints = [start; 2];
                for &cl in probes.iter().chain(probes.iter().rev()) {
                    let want = set.lookup_blend(cl, &blend);
                    assert_eq!(bits(set.lookup_blend_hinted(cl, &blend, &mut hints)), bits(want), "cl {cl} flap {flap_deg}");
                    checked += 1;
                }
            }
        }
        assert!(checked > 10_000);
        // The hint is left on the segment used.
        let b = &set.polars()[0].branch;
        let mut h = 0;
        b.eval_from(0.7, &mut h);
        assert_eq!(h as usize, b.locate(0.7));
        assert!(b.segments[h as usize].cl0 <= 0.7 && 0.7 < b.segments[h as usize + 1].cl0);
    }

    #[test]
    fn closely_spaced_points_beyond_the_grid_resolution() {
        // CL points 1e-7 apart: the grid is capped at CELLS_PER_SEGMENT cells per segment (instead of the 3e6
        // cells the spacing asks for), several points share a cell and the fallback loops must still find the
        // right segment.
        let rows = "  0.0 0.000 0.0100 0 -0.010 1 1\n  1.0 0.1000000 0.0110 0 -0.011 1 1\n  1.1 0.1000001 0.0200 0 \
                    -0.020 1 1\n  1.2 0.1000002 0.0120 0 -0.012 1 1\n  1.3 0.1000003 0.0300 0 -0.030 1 1\n  2.0 \
                    0.3000000 0.0150 0 -0.015 1 1\n";
        let p = Polar::parse(Path::new("close.pol"), &format!("{HEADER}{rows}"), 0.0).unwrap();
        let nodes = p.branch.nodes.clone();
        assert_eq!(p.branch.cell_seg.len(), (CELLS_PER_SEGMENT * (nodes.len() - 1)).max(16));
        let mut probes: Vec<f64> = nodes.iter().map(|n| n.cl).collect();
        probes.extend([0.05, 0.10000005, 0.10000015, 0.10000025, 0.2, 0.29999]);
        for cl in probes {
            let i = (0..nodes.len() - 1)
                .find(|&i| cl <= nodes[i + 1].cl)
                .unwrap();
            let t = (cl - nodes[i].cl) / (nodes[i + 1].cl - nodes[i].cl);
            let cd = nodes[i].cd + t * (nodes[i + 1].cd - nodes[i].cd);
            let (got, _, clamped) = p.eval(cl);
            assert!(
                (got - cd).abs() < 1e-9 && !clamped,
                "cl {cl}: {got} vs {cd}"
            );
        }
    }

    fn repo_polars(name: &str) -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../configs/polars")
            .join(name)
    }

    #[test]
    fn real_mh45_polars_are_plausible() {
        let set = PolarSet::load(&repo_polars("mh45")).unwrap();
        let flaps: Vec<f64> = set
            .polars()
            .iter()
            .map(|p| p.flap_rad().to_degrees())
            .collect();
        assert_eq!(flaps.len(), 5);
        for (f, want) in flaps.iter().zip([-15.0, -7.5, 0.0, 7.5, 15.0]) {
            assert!((f - want).abs() < 1e-9);
        }
        let clean = &set.polars()[2];
        assert!(clean.airfoil().starts_with("MH 45"));
        assert!((clean.reynolds() - 1e5).abs() < 1.0 && clean.ncrit() == Some(9.0));
        // Laminar-bubble airfoil at Re 1e5: CDmin of order 0.01 (Xfoil: 0.013; MH45 wind-tunnel data at Re 1e5
        // lie at 0.011-0.015).
        assert!(
            clean.cd_min() > 0.008 && clean.cd_min() < 0.016,
            "{}",
            clean.cd_min()
        );
        // Attached branch reaches a CLmax of 1.0-1.3 with the flap neutral, more with the flap down.
        let (cl_lo, cl_hi) = clean.cl_range();
        assert!(
            cl_hi > 1.0 && cl_hi < 1.3 && cl_lo < -0.3,
            "{cl_lo} {cl_hi}"
        );
        assert!(set.polars()[4].cl_range().1 > cl_hi + 0.2);
        // The lookup reproduces the file where CL is one of its points (alpha 3.25 deg: CL 0.5086).
        let row = clean
            .rows()
            .iter()
            .find(|r| (r.alpha.to_degrees() - 3.25).abs() < 1e-9)
            .unwrap();
        let l = set.lookup(row.cl, 0.0);
        assert!((l.cd - row.cd).abs() < 1e-12 && (l.cm - row.cm).abs() < 1e-12 && !l.clamped);
        // A positive (down) flap makes the moment more nose down at the same CL; per radian it lies between
        // 0.35 and 1.0 times thin-airfoil theory's dCm/ddelta = -0.6495 for a 25 % flap (viscous losses only
        // reduce flap effectiveness).
        let d = 7.5f64.to_radians();
        let cm_m = set.lookup(0.5, -d).cm;
        let cm_0 = set.lookup(0.5, 0.0).cm;
        let cm_p = set.lookup(0.5, d).cm;
        assert!(cm_p < cm_0 && cm_0 < cm_m, "{cm_m} {cm_0} {cm_p}");
        let slope = (cm_p - cm_m) / (2.0 * d);
        assert!(
            slope < -0.35 * 0.6495 && slope > -0.6495,
            "dCm/ddelta {slope}"
        );
        // Cruise CL: drag between the minimum and twice it; stall flagged beyond CLmax.
        let cd = set.lookup(0.5, 0.0).cd;
        assert!(cd > clean.cd_min() && cd < 2.0 * clean.cd_min(), "{cd}");
        assert!(set.lookup(1.5, 0.0).clamped && !set.lookup(1.0, 0.0).clamped);
    }

    #[test]
    fn real_mh60_polars_load() {
        let set = PolarSet::load(&repo_polars("mh60")).unwrap();
        assert_eq!(set.polars().len(), 5);
        let cd_min = set.polars()[2].cd_min();
        assert!(cd_min > 0.008 && cd_min < 0.016, "{cd_min}");
    }

    fn parse_error(text: &str) -> String {
        let err = Polar::parse(Path::new("dir/bad.pol"), text, 0.0).unwrap_err();
        assert!(matches!(err, PolarError::Parse { .. }), "{err:?}");
        err.to_string()
    }

    #[test]
    fn malformed_pacc_files_name_file_and_line() {
        let e = parse_error("");
        assert!(
            e.starts_with("dir/bad.pol, line 1:") && e.contains("empty"),
            "{e}"
        );
        // Missing header (no airfoil name, no Re): column line is line 1.
        let body = HEADER.lines().skip(10).collect::<Vec<_>>().join("\n");
        let e = parse_error(&format!("{body}\n{ROWS_F0}"));
        assert!(
            e.starts_with("dir/bad.pol, line 1:") && e.contains("Calculated polar for"),
            "{e}"
        );
        // No Re: drop line 9 of the header.
        let no_re: String = HEADER
            .lines()
            .enumerate()
            .filter(|(i, _)| *i != 8)
            .map(|(_, l)| format!("{l}\n"))
            .collect();
        let e = parse_error(&format!("{no_re}{ROWS_F0}"));
        assert!(e.contains("line 10:") && e.contains("Re ="), "{e}");
        // Bad number in the CD column of the third row (line 12 + 3 = 15).
        let bad = ROWS_F0.replacen("0.01000", "0.0x000", 1);
        let e = parse_error(&format!("{HEADER}{bad}"));
        assert!(
            e.starts_with("dir/bad.pol, line 15:") && e.contains("`CD`") && e.contains("0.0x000"),
            "{e}"
        );
        // Unsorted: swap two rows (lines 14 and 15).
        let mut rows: Vec<&str> = ROWS_F0.lines().collect();
        rows.swap(1, 2);
        let e = parse_error(&format!("{HEADER}{}\n", rows.join("\n")));
        assert!(
            e.starts_with("dir/bad.pol, line 15:") && e.contains("increas"),
            "{e}"
        );
        // Header but no rows.
        let e = parse_error(HEADER);
        assert!(e.contains("line 12:") && e.contains("no data rows"), "{e}");
        // Too few columns, non-positive drag, no dashed rule, no column line at all.
        let e = parse_error(&format!("{HEADER}  1.0 0.3\n"));
        assert!(e.contains("line 13:") && e.contains("columns"), "{e}");
        let e = parse_error(&format!("{HEADER}  1.0 0.3 -0.01 0.0 0.0 1 1\n"));
        assert!(e.contains("line 13:") && e.contains("positive"), "{e}");
        let no_rule: String = HEADER.lines().take(11).map(|l| format!("{l}\n")).collect();
        let e = parse_error(&format!("{no_rule}{ROWS_F0}"));
        assert!(e.contains("line 12:") && e.contains("dashed"), "{e}");
        let e = parse_error(" Calculated polar for: X\n Re = 1e5\n");
        assert!(e.contains("line 2:") && e.contains("column line"), "{e}");
        // Stall everywhere: no attached branch.
        let e = parse_error(&format!(
            "{HEADER}  0.0 0.5 0.01 0 0 1 1\n  1.0 0.3 0.02 0 0 1 1\n"
        ));
        assert!(e.contains("attached"), "{e}");
    }

    #[test]
    fn bad_index_files_are_reported() {
        let s = Scratch::new("index");
        s.write("f0.pol", &format!("{HEADER}{ROWS_F0}"));
        let load_err = |index: &str| {
            s.write(INDEX_FILE, index);
            PolarSet::load(&s.0).unwrap_err().to_string()
        };
        let e = load_err("[[polar]]\nflap_deg = 0\nfile = \"missing.pol\"\n");
        assert!(
            e.contains("missing.pol") && e.contains("cannot read"),
            "{e}"
        );
        let e = load_err(
            "[[polar]]\nflap_deg = 0\nfile = \"f0.pol\"\n[[polar]]\nflap_deg = 0.0\nfile = \"f0.pol\"\n",
        );
        assert!(e.contains(INDEX_FILE) && e.contains("twice"), "{e}");
        let e = load_err("[[polar]]\nflap_deg = 0\nfile = \"f0.pol\"\nflap = 3\n");
        assert!(
            e.contains(INDEX_FILE) && e.contains("flap") && e.contains("line 4"),
            "{e}"
        );
        let e = load_err("reynolds = 200000\n[[polar]]\nflap_deg = 0\nfile = \"f0.pol\"\n");
        assert!(e.contains("reynolds") && e.contains("f0.pol"), "{e}");
        let e = load_err("polar = []\n");
        assert!(e.contains("no [[polar]]"), "{e}");
        let e = PolarSet::load(&s.0.join("nowhere"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("nowhere") && e.contains(INDEX_FILE), "{e}");
        // The index file itself may be given, and a one-polar set works (flap clamped to it).
        s.write(INDEX_FILE, "[[polar]]\nflap_deg = 0\nfile = \"f0.pol\"\n");
        let set = PolarSet::load(&s.0.join(INDEX_FILE)).unwrap();
        let l = set.lookup(0.4, 0.0);
        assert!(close(l.cd, 0.012) && !l.clamped);
        assert!(set.lookup(0.4, 0.1).clamped);
    }
}
