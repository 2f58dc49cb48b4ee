//! The aero model: wing file -> mesh -> influence (factorised once) -> reduced per-step form -> loads.
//!
//! # Why a step costs O(strips), not O(N^2)
//! The right-hand side of the boundary condition (thesis eq. 17) is `-u(x_i) . n_i(delta)`. The onset velocity
//! `u(x) = u_cg + (x - cg) x omega` is linear in the six inputs `s = (u_cg, omega)` (thesis eq. 28), and a flap
//! normal rotated about its hinge (Rodrigues) is `n2 + cos(delta) n0' + sin(delta) n1`, linear in
//! `phi = (1, cos delta_f, sin delta_f, ...)`. So `Gamma = G c` exactly, with `c_k = s_m phi_j` and `G` the
//! solutions for the `6 (1 + 2F)` unit inputs, solved once with the LU factors. The Kutta-Joukowski force
//! `F = rho sum_s Gamma_s (V_s x l_s)`, with `V_s = u(mid_s) + W_s Gamma`, is then a quadratic form in `s` and
//! `phi`: `F = rho sum_{m<=m'} sum_{j<=j'} s_m s_m' phi_j phi_j' T_{mm'jj'}` (and the same for the moment). The
//! tensors `T` are summed over all segments at build time; a step contracts them (15 x (1+2F)(2+2F)/2 terms per
//! component, independent of N) and adds the viscous strip loads, which need each strip's circulation
//! (`strip_g . c`, one dot product of length `6 (1 + 2F)` per strip). Nothing is approximated: the fast path and
//! the LU path agree to rounding (property test in `tests/fast_path.rs`).
//!
//! # Rate x rate products are dropped (`rate_rate_dropped`)
//! The lattice's wake is convected by the translation (legs to infinity along x); the angular rates enter the
//! boundary condition and the local velocity to first order (thesis eq. 28), like rotary derivatives (Etkin). The
//! quadratic form would also contain `omega omega` products: the force of the rotation-made circulation in the
//! rotation-made velocity. At zero translation those are all that is left, and they are unphysical: the unstable
//! wing spinning in still air at q = +-50 rad/s got 2.1 N of thrust and the same pitching moment -0.26 N m for
//! both signs of q, i.e. anti-damping for q < 0 (the wing fed energy into its own rotation, and an open-loop
//! tumble at 1-4 m/s and |q| > 100 rad/s diverged). Both paths drop exactly these terms (the pairs m, m' >= 3
//! of `T`; in the LU path the Kutta-Joukowski force of the rotation-only solution), so the inviscid power of a
//! pure rotation is zero and the viscous strip drag, along each strip's local velocity, makes it negative.

use std::path::{Path, PathBuf};

use faer::Mat;
use faer::dyn_stack::MemBuffer;
use nalgebra::Vector3;

use crate::config::{ForceVelocity, WingConfig};
use crate::error::AeroError;
use crate::influence::Influence;
use crate::mesh::{Mesh, V3, rotate};
use crate::polar::{FlapBlend, PolarLookup, PolarSet};

/// Options that override the wing file when a scenario loads it.
#[derive(Debug, Clone, Default)]
pub struct LoadOptions {
    /// Moment reference point (the scenario's CG) in VLM axes, m; replaces the wing file's `[mass] cg`.
    pub cg_vlm: Option<[f64; 3]>,
    /// Replaces the wing file's `[vlm] force_velocity`.
    pub force_velocity: Option<ForceVelocity>,
}

impl LoadOptions {
    /// Parse a scenario's optional `[aero]` table: `force_velocity = "local" | "freestream"` (optional; the CG
    /// comes from the scenario's `[mass]`, not from here). Unknown keys are an error; `source` names the
    /// scenario file in errors.
    pub fn from_table(
        table: Option<&toml::Table>,
        source: &Path,
    ) -> Result<LoadOptions, AeroError> {
        #[derive(serde::Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Section {
            force_velocity: Option<ForceVelocity>,
        }
        let Some(table) = table else {
            return Ok(LoadOptions::default());
        };
        let s: Section =
            toml::Value::Table(table.clone())
                .try_into()
                .map_err(|e: toml::de::Error| AeroError::Toml {
                    path: source.into(),
                    message: format!("[aero]: {e}"),
                })?;
        Ok(LoadOptions {
            cg_vlm: None,
            force_velocity: s.force_velocity,
        })
    }

    /// The same options with the moment reference point set.
    pub fn with_cg(self, cg_vlm: Option<[f64; 3]>) -> LoadOptions {
        LoadOptions { cg_vlm, ..self }
    }
}

/// Reference quantities for coefficients.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reference {
    /// m^2
    pub area: f64,
    /// Mean aerodynamic chord, m.
    pub chord: f64,
    /// m
    pub span: f64,
    /// Moment reference point (CG), VLM axes, m.
    pub cg_vlm: [f64; 3],
}

/// The flight state the aerodynamics depends on.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightCondition {
    /// Air-relative velocity of the CG in body axes, m/s.
    pub velocity_air_body: Vector3<f64>,
    /// Body rates p, q, r, rad/s.
    pub rates_body: Vector3<f64>,
    /// Air density, kg/m^3.
    pub density: f64,
}

impl FlightCondition {
    /// Speed, angle of attack and sideslip (radians) to a body-axis velocity: `u = V cos a cos b`, `v = V sin b`,
    /// `w = V sin a cos b`.
    pub fn from_angles(
        speed: f64,
        alpha: f64,
        beta: f64,
        rates_body: Vector3<f64>,
        density: f64,
    ) -> FlightCondition {
        let v = Vector3::new(
            alpha.cos() * beta.cos(),
            beta.sin(),
            alpha.sin() * beta.cos(),
        ) * speed;
        FlightCondition {
            velocity_air_body: v,
            rates_body,
            density,
        }
    }
}

/// Loads of one evaluation, body axes (x forward, y right, z down) about the CG.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct AeroLoads {
    pub force_body: Vector3<f64>,
    /// About the CG, N m: roll right, pitch nose up, yaw nose right positive.
    pub moment_body: Vector3<f64>,
    /// Coefficients in wind axes on the reference area: lift, total drag, induced (inviscid near-field) drag,
    /// viscous (polar) drag, side force.
    pub cl: f64,
    pub cd: f64,
    pub cdi: f64,
    pub cdv: f64,
    pub cy: f64,
    /// rad
    pub alpha: f64,
    pub beta: f64,
    /// Strips whose local lift coefficient lay outside their polar table (clamped, thesis 4.2.7).
    pub stalled_strips: u32,
}

/// Scratch space of one evaluation, sized once by [`AeroModel::workspace`].
pub struct Workspace {
    phi: Vec<f64>,
    phiphi: Vec<f64>,
    weights: Vec<f64>,
    c: Vec<f64>,
    strip_gamma: Vec<f64>,
    /// Flap blend of each (polar set, surface) pair in `AeroModel::blend_slots`, for this step's deflections.
    blends: Vec<FlapBlend>,
    /// Per strip, between the passes of `finish`: local onset velocity, its magnitude, lift coefficient, polar
    /// result, and whether the strip takes a viscous load (it has a polar and a speed).
    strip_u: Vec<V3>,
    strip_speed: Vec<f64>,
    strip_cl: Vec<f64>,
    strip_look: Vec<PolarLookup>,
    strip_live: Vec<bool>,
    /// Per strip and polar of its set (stride `AeroModel::hint_stride`), the polar segment of the last lookup
    /// ([`PolarSet::lookup_blend_hinted`]): kept from step to step.
    polar_hints: Vec<u32>,
    // LU path
    gamma: Vec<f64>,
    induced: [Vec<f64>; 3],
    /// Circulation and induced velocities of the rotation-only onset (rate x rate products are dropped).
    gamma_rot: Vec<f64>,
    induced_rot: [Vec<f64>; 3],
    lu_scratch: MemBuffer,
}

/// Per-strip results of a full evaluation (for analysis and plots; allocates).
#[derive(Debug, Clone)]
pub struct StripLoads {
    /// Quarter-chord point at mid-span, VLM axes.
    pub ref_point_vlm: V3,
    pub chord: f64,
    pub area: f64,
    /// Total circulation of the strip, m^2/s.
    pub gamma: f64,
    /// Inviscid force on the strip's segments, VLM axes, N.
    pub force_vlm: V3,
    /// Local lift coefficient used for the polar (2 Gamma / (V c)).
    pub cl: f64,
    /// Local inviscid lift and induced drag coefficients (force perpendicular / parallel to the local flow).
    pub cl_force: f64,
    pub cdi: f64,
    /// Polar drag and moment coefficients (zero without a polar).
    pub cd_viscous: f64,
    pub cm_polar: f64,
    /// Inviscid section moment about the strip's quarter-chord point, along the strip axis (nose up positive).
    pub cm_c4: f64,
    /// Chordwise centre of pressure as a fraction of the chord (from the inviscid moment).
    pub x_cp: f64,
    pub clamped: bool,
}

/// A full evaluation: loads, circulation per panel and strip loads.
#[derive(Debug, Clone)]
pub struct Distribution {
    pub loads: AeroLoads,
    /// Far-field (Trefftz-plane) induced drag coefficient, for comparison with the near-field `loads.cdi`.
    pub cdi_trefftz: f64,
    pub gamma: Vec<f64>,
    pub strips: Vec<StripLoads>,
}

/// Precomputed reduced form (see the module doc).
struct Reduced {
    n_phi: usize,
    /// Basis solutions, `panels x K`, column `k = m * n_phi + j`.
    g: Mat<f64>,
    /// The tensor over (pair, output), pair = `s-pair (15, rate x rate dropped) x phi-pair` in row order and
    /// output = Fx Fy Fz Mx My Mz (VLM), stored in blocks of four pairs, each block output-major (`[block][output]
    /// [pair in block]`), and the pairs after the last full block pair-major (`[pair][output]`). A block is then
    /// six four-lane products against its four pair weights (`contract`).
    t: Vec<f64>,
    n_pp: usize,
    /// `K x strip_stride`, row-major: strip circulation per unit basis input (accumulated over k, vectorised over
    /// strips); the rows are padded with zeros to a whole number of [`STRIP_BLOCK`]s.
    strip_g: Vec<f64>,
    strip_stride: usize,
}

/// Strips summed together in `contract` (four AVX registers of accumulators).
const STRIP_BLOCK: usize = 16;

/// Pair-major `[pair][output]` to the block layout of [`Reduced::t`].
fn block_pairs(t: &[f64]) -> Vec<f64> {
    let pairs = t.len() / 6;
    let full = pairs / 4;
    let mut out = Vec::with_capacity(t.len());
    for b in 0..full {
        for o in 0..6 {
            for l in 0..4 {
                out.push(t[(4 * b + l) * 6 + o]);
            }
        }
    }
    out.extend_from_slice(&t[full * 24..]);
    out
}

/// The validated, meshed and factorised wing.
pub struct AeroModel {
    name: String,
    path: PathBuf,
    mesh: Mesh,
    influence: Influence,
    reduced: Reduced,
    reference: Reference,
    cg: V3,
    polars: Vec<PolarSet>,
    /// The (polar set, control surface) pairs the strips use: the flap half of the polar lookup is done once
    /// per pair and step ([`PolarSet::flap_blend`]), not once per strip.
    blend_slots: Vec<(usize, Option<usize>)>,
    /// Per strip, its index in `blend_slots` (strips without a polar: unused).
    strip_slot: Vec<usize>,
    /// Per strip, its polar reference point relative to the CG, VLM axes (`ref_point_vlm - cg`).
    strip_r: Vec<V3>,
    /// Most polars in one polar set: the per-strip stride of `Workspace::polar_hints`.
    hint_stride: usize,
    /// The CPU has AVX: `evaluate` runs its AVX build.
    avx: bool,
    profile_moment: bool,
    force_velocity: ForceVelocity,
    mass_table: toml::Table,
}

/// Of the 21 s-pairs `(a, b)`, `a <= b`, those with `a < 3`: the first 15 in row order. The last six (both rates) are
/// the rate x rate products, dropped (module doc), so the tensor does not store them and a step skips them.
const S_PAIRS_KEPT: usize = 15;

/// Pairs (a, b) with a <= b < n, in row order.
fn pair_index(a: usize, b: usize, n: usize) -> usize {
    let (a, b) = if a <= b { (a, b) } else { (b, a) };
    a * n - a * (a + 1) / 2 + b
}

/// The two streaming passes of a step: `T` against the pair weights (the six inviscid loads, VLM axes, over
/// `rho`), and the strip circulations `strip_g . c`. Four independent accumulators per output (pair `4 b + l`
/// goes to accumulator `l`), so the sum is not one long dependency chain; with the block layout of `T` each
/// output's four accumulators are one four-lane register. The strip sums run over blocks of [`STRIP_BLOCK`]
/// strips whose accumulators stay in registers for all `K` rows. Every sum adds the same products in the same
/// order in [`contract_avx`] and here, so both give the same bits.
#[inline(always)]
fn contract(r: &Reduced, weights: &[f64], c: &[f64], strip_gamma: &mut [f64]) -> [f64; 6] {
    let mut acc = [[0.0f64; 4]; 6]; // [output][l]
    let done = (weights.len() / 4) * 4;
    let (tbs, _) = r.t[..done * 6].as_chunks::<24>();
    let (wbs, _) = weights[..done].as_chunks::<4>();
    for (tb, wb) in tbs.iter().zip(wbs) {
        for o in 0..6 {
            for l in 0..4 {
                acc[o][l] += wb[l] * tb[o * 4 + l];
            }
        }
    }
    let out = contract_tail(r, weights, acc);
    let (rows, _) = r.strip_g.as_chunks::<STRIP_BLOCK>(); // row k, block b: rows[k * blocks + b]
    let blocks = r.strip_stride / STRIP_BLOCK;
    for (b, gamma) in strip_gamma.chunks_mut(STRIP_BLOCK).enumerate() {
        let mut a = [0.0f64; STRIP_BLOCK];
        for (row, &ck) in rows[b..].iter().step_by(blocks).zip(c) {
            for i in 0..STRIP_BLOCK {
                a[i] += ck * row[i];
            }
        }
        gamma.copy_from_slice(&a[..gamma.len()]);
    }
    out
}

/// The pairs after the last full block (into accumulator 0), then the four accumulators of each output summed.
#[inline(always)]
fn contract_tail(r: &Reduced, weights: &[f64], mut acc: [[f64; 4]; 6]) -> [f64; 6] {
    let done = (weights.len() / 4) * 4;
    for (i, &w) in weights[done..].iter().enumerate() {
        for o in 0..6 {
            acc[o][0] += w * r.t[(done + i) * 6 + o];
        }
    }
    let mut out = [0.0; 6];
    for o in 0..6 {
        out[o] = (acc[o][0] + acc[o][1]) + (acc[o][2] + acc[o][3]);
    }
    out
}

/// [`contract`] with explicit four-lane AVX arithmetic (the compiler's own vectorisation of the block loop
/// shuffled lanes and spilled accumulators). Lane-wise IEEE multiply and add: the same bits as `contract`.
///
/// # Safety
/// The CPU must support AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
#[inline]
unsafe fn contract_avx(r: &Reduced, weights: &[f64], c: &[f64], strip_gamma: &mut [f64]) -> [f64; 6] {
    use std::arch::x86_64::*;
    let done = (weights.len() / 4) * 4;
    let (tbs, _) = r.t[..done * 6].as_chunks::<24>();
    let (wbs, _) = weights[..done].as_chunks::<4>();
    let mut v = [_mm256_setzero_pd(); 6];
    for (tb, wb) in tbs.iter().zip(wbs) {
        // SAFETY: `wb` holds 4 and `tb` 24 f64; unaligned loads.
        unsafe {
            let w = _mm256_loadu_pd(wb.as_ptr());
            for (o, acc) in v.iter_mut().enumerate() {
                *acc = _mm256_add_pd(*acc, _mm256_mul_pd(w, _mm256_loadu_pd(tb.as_ptr().add(4 * o))));
            }
        }
    }
    let mut acc = [[0.0f64; 4]; 6];
    for (a, x) in acc.iter_mut().zip(v) {
        // SAFETY: `a` holds 4 f64.
        unsafe { _mm256_storeu_pd(a.as_mut_ptr(), x) };
    }
    let out = contract_tail(r, weights, acc);
    let (rows, _) = r.strip_g.as_chunks::<STRIP_BLOCK>();
    let blocks = r.strip_stride / STRIP_BLOCK;
    for (b, gamma) in strip_gamma.chunks_mut(STRIP_BLOCK).enumerate() {
        let mut a = [_mm256_setzero_pd(); STRIP_BLOCK / 4];
        for (row, &ck) in rows[b..].iter().step_by(blocks).zip(c) {
            let ck = _mm256_set1_pd(ck);
            for (i, x) in a.iter_mut().enumerate() {
                // SAFETY: `row` holds STRIP_BLOCK f64.
                *x = _mm256_add_pd(*x, _mm256_mul_pd(ck, unsafe { _mm256_loadu_pd(row.as_ptr().add(4 * i)) }));
            }
        }
        let mut sums = [0.0f64; STRIP_BLOCK];
        for (i, x) in a.iter().enumerate() {
            // SAFETY: `sums` holds STRIP_BLOCK f64.
            unsafe { _mm256_storeu_pd(sums.as_mut_ptr().add(4 * i), *x) };
        }
        gamma.copy_from_slice(&sums[..gamma.len()]);
    }
    out
}

fn cpu_has_avx() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Basis velocity `a_m(x)` of the onset flow `u(x) = sum_m s_m a_m(x)`, VLM axes (r = x - cg).
#[inline]
fn basis_velocity(m: usize, r: &V3) -> V3 {
    match m {
        0..=2 => {
            let mut e = V3::zeros();
            e[m] = 1.0;
            e
        }
        _ => {
            let mut e = V3::zeros();
            e[m - 3] = 1.0;
            r.cross(&e)
        }
    }
}

/// The six linear inputs in VLM axes: onset velocity at the CG `R(-V_air)` and `R omega`, with
/// `R = diag(-1, 1, -1)` (body from VLM, docs/ARCHITECTURE.md).
#[inline]
fn inputs_vlm(cond: &FlightCondition) -> [f64; 6] {
    let v = cond.velocity_air_body;
    let w = cond.rates_body;
    [v.x, -v.y, v.z, -w.x, w.y, -w.z]
}

/// The rotation part of the inputs alone (zero translation).
#[inline]
fn rotation_only(s: &[f64; 6]) -> [f64; 6] {
    [0.0, 0.0, 0.0, s[3], s[4], s[5]]
}

#[inline]
fn onset(s: &[f64; 6], r: &V3) -> V3 {
    V3::new(s[0], s[1], s[2]) + r.cross(&V3::new(s[3], s[4], s[5]))
}

#[inline]
fn body_from_vlm(v: &V3) -> Vector3<f64> {
    Vector3::new(-v.x, v.y, -v.z)
}

impl AeroModel {
    /// Read, validate, mesh and factorise a wing file; load its airfoils and polars.
    pub fn load(path: &Path, opts: &LoadOptions) -> Result<AeroModel, AeroError> {
        let cfg = WingConfig::read(path)?;
        Self::from_config(cfg, path, opts)
    }

    /// Same as [`AeroModel::load`] from an already parsed file (`path` locates relative files and names errors).
    pub fn from_config(
        cfg: WingConfig,
        path: &Path,
        opts: &LoadOptions,
    ) -> Result<AeroModel, AeroError> {
        Self::from_config_with_wake(cfg, path, opts, 0.0)
    }

    /// The thesis's variant (4.2.3): semi-infinite legs turned about z by the sideslip `wake_beta` (rad), i.e.
    /// along `(cos b, -sin b, 0)` in VLM axes, instead of along the body x axis. The thesis tabulated such
    /// models over beta; here one model per beta, for comparing the two conventions (`tests/physics.rs`).
    pub fn from_config_with_wake(
        cfg: WingConfig,
        path: &Path,
        opts: &LoadOptions,
        wake_beta: f64,
    ) -> Result<AeroModel, AeroError> {
        cfg.validate(path)?;
        if let Some(cg) = opts.cg_vlm
            && cg.iter().any(|v| !v.is_finite())
        {
            return Err(AeroError::Invalid {
                path: path.into(),
                field: "cg_vlm (load option)".into(),
                problem: format!("must be finite, got {cg:?}"),
            });
        }
        let mesh = Mesh::build(&cfg, path)?;
        let mut polars = Vec::with_capacity(mesh.polar_dirs.len());
        for dir in &mesh.polar_dirs {
            let k = mesh
                .partition_polar
                .iter()
                .position(|p| p.map(|i| mesh.polar_dirs[i] == *dir).unwrap_or(false))
                .unwrap_or(0);
            polars.push(PolarSet::load(dir).map_err(|e| AeroError::Polar {
                wing: path.into(),
                field: format!("partition[{k}].polar"),
                message: e.to_string(),
            })?);
        }
        let (pa, pc, pb) = mesh.planform_reference();
        let cg_arr = opts.cg_vlm.unwrap_or(cfg.mass.cg);
        let reference = Reference {
            area: cfg.reference.area.unwrap_or(pa),
            chord: cfg.reference.chord.unwrap_or(pc),
            span: cfg.reference.span.unwrap_or(pb),
            cg_vlm: cg_arr,
        };
        if !(reference.area > 0.0 && reference.chord > 0.0 && reference.span > 0.0) {
            return Err(AeroError::Invalid {
                path: path.into(),
                field: "reference".into(),
                problem: format!(
                    "the planform has no projected area ({reference:?}); give [reference] area, chord and span"
                ),
            });
        }
        let core = cfg.vlm.core_fraction * reference.chord;
        let wake = V3::new(wake_beta.cos(), -wake_beta.sin(), 0.0);
        let influence = Influence::build(&mesh, core, cfg.vlm.leg_core_fraction, &wake);
        if influence.pivot_ratio.is_nan() || influence.pivot_ratio <= 1e-12 {
            return Err(AeroError::Singular {
                path: path.into(),
                problem: format!(
                    "pivot ratio {:.3e}; check for overlapping partitions",
                    influence.pivot_ratio
                ),
            });
        }
        let cg = V3::from(cg_arr);
        let force_velocity = opts.force_velocity.unwrap_or(cfg.vlm.force_velocity);
        let reduced = Self::reduce(&mesh, &influence, &cg, force_velocity);
        if reduced.t.iter().any(|v| !v.is_finite()) {
            return Err(AeroError::Singular {
                path: path.into(),
                problem: "non-finite circulation basis".into(),
            });
        }
        let mut blend_slots: Vec<(usize, Option<usize>)> = Vec::new();
        let strip_slot = mesh
            .strips
            .iter()
            .map(|st| {
                let Some(pi) = st.polar else {
                    return usize::MAX;
                };
                let key = (pi, st.surface);
                blend_slots.iter().position(|k| *k == key).unwrap_or_else(|| {
                    blend_slots.push(key);
                    blend_slots.len() - 1
                })
            })
            .collect();
        let strip_r = mesh.strips.iter().map(|st| st.ref_point_vlm - cg).collect();
        let hint_stride = polars.iter().map(|p| p.polars().len()).max().unwrap_or(0);
        Ok(AeroModel {
            name: cfg.name.clone(),
            path: path.into(),
            mesh,
            influence,
            reduced,
            reference,
            cg,
            polars,
            blend_slots,
            strip_slot,
            strip_r,
            hint_stride,
            avx: cpu_has_avx(),
            profile_moment: cfg.vlm.profile_moment,
            force_velocity,
            mass_table: cfg.mass.other.clone(),
        })
    }

    fn reduce(mesh: &Mesh, inf: &Influence, cg: &V3, force_velocity: ForceVelocity) -> Reduced {
        // Onset basis velocities that enter the force: all six, or the translation alone (`Freestream`).
        let force_inputs = match force_velocity {
            ForceVelocity::Local => 6,
            ForceVelocity::Freestream => 3,
        };
        let n = mesh.panels.len();
        let n_phi = 1 + 2 * mesh.surfaces.len();
        let k_all = 6 * n_phi;
        let mut rhs = vec![0.0; n * k_all];
        for (i, p) in mesh.panels.iter().enumerate() {
            let r = p.colloc_vlm - cg;
            let n0 = p.normal_vlm;
            let surface = mesh.strips[p.strip].surface;
            for m in 0..6 {
                let a = basis_velocity(m, &r);
                let col = |j: usize| (m * n_phi + j) * n + i;
                match (p.hinge_axis_vlm, surface) {
                    (Some(h), Some(f)) => {
                        let n2 = h * h.dot(&n0);
                        rhs[col(0)] = -a.dot(&n2);
                        rhs[col(1 + 2 * f)] = -a.dot(&(n0 - n2));
                        rhs[col(2 + 2 * f)] = -a.dot(&h.cross(&n0));
                    }
                    _ => rhs[col(0)] = -a.dot(&n0),
                }
            }
        }
        let mut scratch = inf.solve_scratch(k_all);
        inf.solve_in_place(&mut rhs, k_all, &mut scratch);
        let g = Mat::from_fn(n, k_all, |i, k| rhs[k * n + i]);
        let wg = [&inf.w[0] * &g, &inf.w[1] * &g, &inf.w[2] * &g];
        crate::influence::clear_upper_vector_state();

        // Quadratic (K x K) and linear (K x 6) coefficient vectors, force and moment.
        let mut qf = vec![V3::zeros(); k_all * k_all];
        let mut qm = vec![V3::zeros(); k_all * k_all];
        let mut lf = vec![V3::zeros(); k_all * 6];
        let mut lm = vec![V3::zeros(); k_all * 6];
        let mut e = vec![0.0; k_all];
        let mut x = vec![V3::zeros(); k_all];
        let mut xm = vec![V3::zeros(); k_all];
        for (s, seg) in inf.segments.iter().enumerate() {
            let r = seg.mid_vlm - cg;
            for k in 0..k_all {
                let mut sum = 0.0;
                for p in seg.first..seg.first + seg.count {
                    sum += g[(p, k)];
                }
                e[k] = seg.sign * sum;
                let w = V3::new(wg[0][(s, k)], wg[1][(s, k)], wg[2][(s, k)]);
                x[k] = w.cross(&seg.l_vlm);
                xm[k] = r.cross(&x[k]);
            }
            for k in 0..k_all {
                let ek = e[k];
                if ek == 0.0 {
                    continue;
                }
                let (rf, rm) = (
                    &mut qf[k * k_all..(k + 1) * k_all],
                    &mut qm[k * k_all..(k + 1) * k_all],
                );
                for kk in 0..k_all {
                    rf[kk] += ek * x[kk];
                    rm[kk] += ek * xm[kk];
                }
                for m in 0..force_inputs {
                    let y = basis_velocity(m, &r).cross(&seg.l_vlm);
                    lf[k * 6 + m] += ek * y;
                    lm[k * 6 + m] += ek * r.cross(&y);
                }
            }
        }
        // Fold into symmetric (s-pair, phi-pair) coefficients.
        let n_pp = n_phi * (n_phi + 1) / 2;
        let mut t = vec![0.0; 6 * S_PAIRS_KEPT * n_pp];
        let mut add = |m1: usize, m2: usize, j1: usize, j2: usize, f: &V3, mo: &V3| {
            let sp = pair_index(m1, m2, 6);
            if sp >= S_PAIRS_KEPT {
                return; // rate x rate: dropped (`rate_rate_dropped`)
            }
            let pp = pair_index(j1, j2, n_phi);
            for o in 0..3 {
                t[(sp * n_pp + pp) * 6 + o] += f[o];
                t[(sp * n_pp + pp) * 6 + o + 3] += mo[o];
            }
        };
        for k in 0..k_all {
            let (m1, j1) = (k / n_phi, k % n_phi);
            for kk in 0..k_all {
                let (m2, j2) = (kk / n_phi, kk % n_phi);
                add(m1, m2, j1, j2, &qf[k * k_all + kk], &qm[k * k_all + kk]);
            }
            for m2 in 0..6 {
                add(m1, m2, j1, 0, &lf[k * 6 + m2], &lm[k * 6 + m2]);
            }
        }
        let ns = mesh.strips.len();
        let strip_stride = ns.div_ceil(STRIP_BLOCK) * STRIP_BLOCK;
        let mut strip_g = vec![0.0; strip_stride * k_all];
        for (j, st) in mesh.strips.iter().enumerate() {
            for k in 0..k_all {
                strip_g[k * strip_stride + j] = (st.first_panel..st.first_panel + st.n_chord)
                    .map(|p| g[(p, k)])
                    .sum();
            }
        }
        Reduced {
            n_phi,
            g,
            t: block_pairs(&t),
            n_pp,
            strip_g,
            strip_stride,
        }
    }

    pub fn name(&self) -> &str {
        &self.name
    }
    pub fn path(&self) -> &Path {
        &self.path
    }
    /// Control surface names; their order defines the flap index of `evaluate`.
    pub fn surfaces(&self) -> &[String] {
        &self.mesh.surfaces
    }
    pub fn reference(&self) -> &Reference {
        &self.reference
    }
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }
    /// Number of lattice panels (both halves).
    pub fn panel_count(&self) -> usize {
        self.mesh.panels.len()
    }
    /// Keys of the wing file's `[mass]` table other than `cg` (for the mass estimate).
    pub fn mass_table(&self) -> &toml::Table {
        &self.mass_table
    }

    /// Every panel's four corners in body axes about the CG (both halves, winglets included).
    pub fn panel_quads_body(&self) -> Vec<[Vector3<f64>; 4]> {
        self.mesh
            .panels
            .iter()
            .map(|p| p.corners_vlm.map(|c| body_from_vlm(&(c - self.cg))))
            .collect()
    }

    /// Scratch space for `evaluate` and `evaluate_lu`.
    pub fn workspace(&self) -> Workspace {
        let n = self.mesh.panels.len();
        let ns = self.influence.segments.len();
        Workspace {
            phi: vec![0.0; self.reduced.n_phi],
            phiphi: vec![0.0; self.reduced.n_pp],
            weights: vec![0.0; S_PAIRS_KEPT * self.reduced.n_pp],
            c: vec![0.0; 6 * self.reduced.n_phi],
            strip_gamma: vec![0.0; self.mesh.strips.len()],
            blends: vec![FlapBlend::default(); self.blend_slots.len()],
            strip_u: vec![V3::zeros(); self.mesh.strips.len()],
            strip_speed: vec![0.0; self.mesh.strips.len()],
            strip_cl: vec![0.0; self.mesh.strips.len()],
            strip_look: vec![PolarLookup { cd: 0.0, cm: 0.0, clamped: false }; self.mesh.strips.len()],
            strip_live: vec![false; self.mesh.strips.len()],
            polar_hints: vec![0; self.mesh.strips.len() * self.hint_stride],
            gamma: vec![0.0; n],
            induced: [vec![0.0; ns], vec![0.0; ns], vec![0.0; ns]],
            gamma_rot: vec![0.0; n],
            induced_rot: [vec![0.0; ns], vec![0.0; ns], vec![0.0; ns]],
            lu_scratch: self.influence.solve_scratch(1),
        }
    }

    fn check(&self, cond: &FlightCondition, flaps_rad: &[f64]) -> Result<(), AeroError> {
        if flaps_rad.len() != self.mesh.surfaces.len() {
            return Err(AeroError::FlapCount {
                expected: self.mesh.surfaces.len(),
                got: flaps_rad.len(),
            });
        }
        for (name, v) in [
            ("velocity_air_body.x", cond.velocity_air_body.x),
            ("velocity_air_body.y", cond.velocity_air_body.y),
            ("velocity_air_body.z", cond.velocity_air_body.z),
            ("rates_body.x", cond.rates_body.x),
            ("rates_body.y", cond.rates_body.y),
            ("rates_body.z", cond.rates_body.z),
        ] {
            if !v.is_finite() {
                return Err(AeroError::Input {
                    field: name,
                    value: v,
                    problem: "not finite",
                });
            }
        }
        if !(cond.density.is_finite() && cond.density > 0.0) {
            return Err(AeroError::Input {
                field: "density",
                value: cond.density,
                problem: "must be positive and finite",
            });
        }
        for &d in flaps_rad {
            if !(d.is_finite() && d.abs() < std::f64::consts::FRAC_PI_2) {
                return Err(AeroError::Input {
                    field: "flaps_rad",
                    value: d,
                    problem: "must be finite and within +-90 degrees",
                });
            }
        }
        Ok(())
    }

    fn fill_phi(&self, flaps_rad: &[f64], ws: &mut Workspace) {
        ws.phi[0] = 1.0;
        for (f, d) in flaps_rad.iter().enumerate() {
            let (s, c) = d.sin_cos();
            ws.phi[1 + 2 * f] = c;
            ws.phi[2 + 2 * f] = s;
        }
    }

    /// Forces and moments for one flight condition: the fast path (O(strips) per call, allocation-free).
    pub fn evaluate(
        &self,
        cond: &FlightCondition,
        flaps_rad: &[f64],
        ws: &mut Workspace,
    ) -> Result<AeroLoads, AeroError> {
        if self.avx {
            // SAFETY: `avx` is set only when the CPU has AVX.
            unsafe { self.evaluate_avx(cond, flaps_rad, ws) }
        } else {
            self.evaluate_body(cond, flaps_rad, ws)
        }
    }

    /// [`AeroModel::evaluate`] compiled for AVX: VEX-encoded scalar code and four-lane vectors. Bit for bit the
    /// same result (Rust neither reassociates nor fuses floating-point operations, so only the encoding and the
    /// vector width change); the compiler ends it with `vzeroupper`.
    ///
    /// # Safety
    /// The CPU must support AVX.
    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx")]
    unsafe fn evaluate_avx(
        &self,
        cond: &FlightCondition,
        flaps_rad: &[f64],
        ws: &mut Workspace,
    ) -> Result<AeroLoads, AeroError> {
        self.evaluate_body(cond, flaps_rad, ws)
    }

    #[cfg(not(target_arch = "x86_64"))]
    unsafe fn evaluate_avx(
        &self,
        cond: &FlightCondition,
        flaps_rad: &[f64],
        ws: &mut Workspace,
    ) -> Result<AeroLoads, AeroError> {
        self.evaluate_body(cond, flaps_rad, ws)
    }

    /// [`contract`], in its AVX form when the CPU has AVX.
    #[inline(always)]
    fn contract(&self, weights: &[f64], c: &[f64], strip_gamma: &mut [f64]) -> [f64; 6] {
        #[cfg(target_arch = "x86_64")]
        if self.avx {
            // SAFETY: `avx` is set only when the CPU has AVX.
            return unsafe { contract_avx(&self.reduced, weights, c, strip_gamma) };
        }
        contract(&self.reduced, weights, c, strip_gamma)
    }

    #[inline(always)]
    fn evaluate_body(
        &self,
        cond: &FlightCondition,
        flaps_rad: &[f64],
        ws: &mut Workspace,
    ) -> Result<AeroLoads, AeroError> {
        self.check(cond, flaps_rad)?;
        let s = inputs_vlm(cond);
        self.fill_phi(flaps_rad, ws);
        let n_phi = self.reduced.n_phi;
        let n_pp = self.reduced.n_pp;
        let mut k = 0;
        for a in 0..n_phi {
            for b in a..n_phi {
                ws.phiphi[k] = ws.phi[a] * ws.phi[b];
                k += 1;
            }
        }
        // Pair weights s_m s_m' phi_j phi_j', then one streaming pass over T.
        let mut k = 0;
        // Rate x rate products (a, b >= 3) are not in T: see `rate_rate_dropped` in the module doc.
        for a in 0..3 {
            for b in a..6 {
                let sab = s[a] * s[b];
                for (w, p) in ws.weights[k * n_pp..(k + 1) * n_pp]
                    .iter_mut()
                    .zip(&ws.phiphi)
                {
                    *w = sab * p;
                }
                k += 1;
            }
        }
        for (cm, sm) in ws.c.chunks_exact_mut(n_phi).zip(&s) {
            for (c, p) in cm.iter_mut().zip(&ws.phi) {
                *c = sm * p;
            }
        }
        let out = self.contract(&ws.weights, &ws.c, &mut ws.strip_gamma);
        let rho = cond.density;
        let f = V3::new(out[0], out[1], out[2]) * rho;
        let m = V3::new(out[3], out[4], out[5]) * rho;
        Ok(self.finish(cond, &s, flaps_rad, ws, f, m))
    }

    /// The same loads the classic way, for comparison and benchmarks: right-hand side with rotated normals,
    /// forward/back substitution with the stored LU factors, induced velocities at every surface segment, the
    /// Kutta-Joukowski sum. O(N^2) per call; allocation-free.
    pub fn evaluate_lu(
        &self,
        cond: &FlightCondition,
        flaps_rad: &[f64],
        ws: &mut Workspace,
    ) -> Result<AeroLoads, AeroError> {
        self.check(cond, flaps_rad)?;
        let s = inputs_vlm(cond);
        let (f, m) = self.solve_lu(cond, &s, flaps_rad, ws);
        for (j, st) in self.mesh.strips.iter().enumerate() {
            ws.strip_gamma[j] = ws.gamma[st.first_panel..st.first_panel + st.n_chord]
                .iter()
                .sum();
        }
        Ok(self.finish(cond, &s, flaps_rad, ws, f, m))
    }

    /// Dense solve into `ws.gamma`, then the inviscid force and moment (VLM axes, about the CG).
    fn solve_lu(
        &self,
        cond: &FlightCondition,
        s: &[f64; 6],
        flaps_rad: &[f64],
        ws: &mut Workspace,
    ) -> (V3, V3) {
        for (i, p) in self.mesh.panels.iter().enumerate() {
            let normal = match (p.hinge_axis_vlm, self.mesh.strips[p.strip].surface) {
                (Some(h), Some(f)) => rotate(p.normal_vlm, h, flaps_rad[f]),
                _ => p.normal_vlm,
            };
            let r = p.colloc_vlm - self.cg;
            ws.gamma[i] = -onset(s, &r).dot(&normal);
            ws.gamma_rot[i] = -onset(&rotation_only(s), &r).dot(&normal);
        }
        self.influence
            .solve_in_place(&mut ws.gamma, 1, &mut ws.lu_scratch);
        self.influence
            .solve_in_place(&mut ws.gamma_rot, 1, &mut ws.lu_scratch);
        let ns = self.influence.segments.len();
        for (gamma, induced) in [
            (&ws.gamma, &mut ws.induced),
            (&ws.gamma_rot, &mut ws.induced_rot),
        ] {
            for (c, w) in induced.iter_mut().zip(&self.influence.w) {
                c.iter_mut().for_each(|v| *v = 0.0);
                for (p, &g) in gamma.iter().enumerate() {
                    let col = w.col_as_slice(p);
                    for (v, wv) in c.iter_mut().zip(&col[..ns]) {
                        *v += wv * g;
                    }
                }
            }
        }
        let rho = cond.density;
        let (mut f, mut m) = (V3::zeros(), V3::zeros());
        for (k, seg) in self.influence.segments.iter().enumerate() {
            let r = seg.mid_vlm - self.cg;
            let fs = self.segment_force(k, s, ws, rho);
            f += fs;
            m += r.cross(&fs);
        }
        (f, m)
    }

    /// Kutta-Joukowski force on surface segment `k` (thesis eq. 24, F = rho Gamma (V x l), V as
    /// `force_velocity` says), without the rate x rate products: the force of the rotation-only circulation in
    /// the rotation-only velocity is subtracted (see the module doc). Needs `ws.gamma`, `ws.induced` and their
    /// `_rot` twins from `solve_lu`.
    fn segment_force(&self, k: usize, s: &[f64; 6], ws: &Workspace, rho: f64) -> V3 {
        let seg = &self.influence.segments[k];
        let sum = |g: &[f64]| seg.sign * g[seg.first..seg.first + seg.count].iter().sum::<f64>();
        let r = seg.mid_vlm - self.cg;
        let (s_force, s_rot_force) = match self.force_velocity {
            ForceVelocity::Local => (*s, rotation_only(s)),
            ForceVelocity::Freestream => ([s[0], s[1], s[2], 0.0, 0.0, 0.0], [0.0; 6]),
        };
        let v = onset(&s_force, &r) + V3::new(ws.induced[0][k], ws.induced[1][k], ws.induced[2][k]);
        let v_rot = onset(&s_rot_force, &r)
            + V3::new(
                ws.induced_rot[0][k],
                ws.induced_rot[1][k],
                ws.induced_rot[2][k],
            );
        (v.cross(&seg.l_vlm) * sum(&ws.gamma) - v_rot.cross(&seg.l_vlm) * sum(&ws.gamma_rot)) * rho
    }

    /// Viscous strip loads from the polars, then body axes and coefficients. Inlined, so the AVX build of
    /// `evaluate` covers it. Three passes over the strips (local speed and lift coefficient; polar lookups;
    /// loads summed in strip order): each pass is a short loop of independent strips that the CPU overlaps,
    /// where one loop did a strip's whole dependent chain (square root, division, two table lookups, the
    /// load) before the next. Same operations on the same values in the same order as one loop.
    #[inline(always)]
    fn finish(
        &self,
        cond: &FlightCondition,
        s: &[f64; 6],
        flaps_rad: &[f64],
        ws: &mut Workspace,
        f_inv: V3,
        m_inv: V3,
    ) -> AeroLoads {
        let rho = cond.density;
        for (b, &(pi, surface)) in ws.blends.iter_mut().zip(&self.blend_slots) {
            *b = self.polars[pi].flap_blend(surface.map_or(0.0, |f| flaps_rad[f]));
        }
        let strips = &self.mesh.strips;
        for (j, st) in strips.iter().enumerate() {
            let u = onset(s, &self.strip_r[j]);
            let speed = u.norm();
            ws.strip_u[j] = u;
            ws.strip_speed[j] = speed;
            ws.strip_cl[j] = 2.0 * ws.strip_gamma[j] / (speed * st.chord);
            ws.strip_live[j] = st.polar.is_some() && !(speed < 1e-9);
        }
        let hs = self.hint_stride;
        for (j, st) in strips.iter().enumerate() {
            if let (Some(pi), true) = (st.polar, ws.strip_live[j]) {
                let hints = &mut ws.polar_hints[j * hs..(j + 1) * hs];
                ws.strip_look[j] = self.polars[pi].lookup_blend_hinted(ws.strip_cl[j], &ws.blends[self.strip_slot[j]], hints);
            }
        }
        let (mut f_visc, mut m_visc) = (V3::zeros(), V3::zeros());
        let mut stalled = 0u32;
        for (j, st) in strips.iter().enumerate() {
            if !ws.strip_live[j] {
                continue;
            }
            let (r, u, speed, look) = (&self.strip_r[j], ws.strip_u[j], ws.strip_speed[j], ws.strip_look[j]);
            if look.clamped {
                stalled += 1;
            }
            let fv = u * (0.5 * rho * speed * look.cd * st.area);
            f_visc += fv;
            m_visc += r.cross(&fv);
            if self.profile_moment {
                m_visc +=
                    st.span_dir_vlm * (0.5 * rho * speed * speed * st.area * st.chord * look.cm);
            }
        }
        let force_body = body_from_vlm(&(f_inv + f_visc));
        let moment_body = body_from_vlm(&(m_inv + m_visc));
        let f_inv_body = body_from_vlm(&f_inv);
        let f_visc_body = body_from_vlm(&f_visc);
        let v = cond.velocity_air_body;
        let speed = v.norm();
        let mut loads = AeroLoads {
            force_body,
            moment_body,
            stalled_strips: stalled,
            ..Default::default()
        };
        if speed > 1e-9 {
            let alpha = v.z.atan2(v.x);
            let beta = (v.y / speed).clamp(-1.0, 1.0).asin();
            let (x_w, y_w, z_w) = wind_axes(alpha, beta);
            let qs = 0.5 * rho * speed * speed * self.reference.area;
            loads.alpha = alpha;
            loads.beta = beta;
            loads.cdi = -f_inv_body.dot(&x_w) / qs;
            loads.cdv = -f_visc_body.dot(&x_w) / qs;
            loads.cd = loads.cdi + loads.cdv;
            loads.cl = -force_body.dot(&z_w) / qs;
            loads.cy = force_body.dot(&y_w) / qs;
        }
        loads
    }

    /// Full evaluation with circulation and strip loads (LU path; allocates: for analysis, not the step loop).
    pub fn distribution(
        &self,
        cond: &FlightCondition,
        flaps_rad: &[f64],
    ) -> Result<Distribution, AeroError> {
        self.check(cond, flaps_rad)?;
        let mut ws = self.workspace();
        let loads = self.evaluate_lu(cond, flaps_rad, &mut ws)?;
        let s = inputs_vlm(cond);
        let rho = cond.density;
        let mut strips: Vec<StripLoads> = Vec::with_capacity(self.mesh.strips.len());
        let mut moments = vec![V3::zeros(); self.mesh.strips.len()];
        for st in &self.mesh.strips {
            strips.push(StripLoads {
                ref_point_vlm: st.ref_point_vlm,
                chord: st.chord,
                area: st.area,
                gamma: ws.gamma[st.first_panel..st.first_panel + st.n_chord]
                    .iter()
                    .sum(),
                force_vlm: V3::zeros(),
                cl: 0.0,
                cl_force: 0.0,
                cdi: 0.0,
                cd_viscous: 0.0,
                cm_polar: 0.0,
                cm_c4: 0.0,
                x_cp: 0.0,
                clamped: false,
            });
        }
        for (k, seg) in self.influence.segments.iter().enumerate() {
            let fs = self.segment_force(k, &s, &ws, rho);
            let out = &mut strips[seg.strip];
            out.force_vlm += fs;
            moments[seg.strip] += (seg.mid_vlm - out.ref_point_vlm).cross(&fs);
        }
        for ((out, st), mo) in strips.iter_mut().zip(&self.mesh.strips).zip(&moments) {
            let u = onset(&s, &(st.ref_point_vlm - self.cg));
            let speed = u.norm();
            if speed < 1e-9 {
                continue;
            }
            let q = 0.5 * rho * speed * speed;
            out.cl = 2.0 * out.gamma / (speed * st.chord);
            let drag_dir = u / speed;
            let normal = self.mesh.panels[st.first_panel].normal_vlm;
            let lift_dir = {
                let l = st.span_dir_vlm.cross(&drag_dir).normalize();
                if l.dot(&normal) < 0.0 { -l } else { l }
            };
            out.cl_force = out.force_vlm.dot(&lift_dir) / (q * st.area);
            out.cdi = out.force_vlm.dot(&drag_dir) / (q * st.area);
            out.cm_c4 = mo.dot(&st.span_dir_vlm) / (q * st.area * st.chord);
            out.x_cp = if out.cl_force.abs() > 1e-12 {
                0.25 - out.cm_c4 / out.cl_force
            } else {
                f64::NAN
            };
            if let Some(pi) = st.polar {
                let delta = st.surface.map_or(0.0, |f| flaps_rad[f]);
                let look = self.polars[pi].lookup(out.cl, delta);
                out.cd_viscous = look.cd;
                out.cm_polar = look.cm;
                out.clamped = look.clamped;
            }
        }
        let cdi_trefftz = self.trefftz_drag(&strips, rho)
            / (0.5 * rho * cond.velocity_air_body.norm_squared() * self.reference.area);
        Ok(Distribution {
            loads,
            cdi_trefftz,
            gamma: ws.gamma.clone(),
            strips,
        })
    }

    /// Induced drag in the Trefftz plane (N), far behind the wing where every trailing leg is an infinite line
    /// along x: each strip's wake is a pair of 2-D point vortices (+Gamma at edge B, -Gamma at edge A) in the y-z
    /// plane, and `D = -rho/2 sum_i Gamma_i (v_i . (x x (B_i - A_i)))` with v_i the normal wash at the middle of
    /// strip i's wake segment (Katz & Plotkin 12.2; AVL's CDff).
    fn trefftz_drag(&self, strips: &[StripLoads], rho: f64) -> f64 {
        let proj = |v: &V3| nalgebra::Vector2::new(v.y, v.z);
        let core2 = (1e-6 * self.reference.chord).powi(2);
        let vortex = |p: nalgebra::Vector2<f64>, q: nalgebra::Vector2<f64>| {
            // Unit point vortex along +x at p, velocity at q: (1 / 2 pi) x_hat x (q - p) / |q - p|^2.
            let d = q - p;
            let k = 1.0 / (2.0 * std::f64::consts::PI * (d.norm_squared() + core2));
            nalgebra::Vector2::new(-d.y, d.x) * k
        };
        let mut drag = 0.0;
        for (i, si) in self.mesh.strips.iter().enumerate() {
            let (a, b) = (
                proj(&si.leg_a_vlm[si.n_chord]),
                proj(&si.leg_b_vlm[si.n_chord]),
            );
            let mid = 0.5 * (a + b);
            let mut v = nalgebra::Vector2::zeros();
            for (sj, lj) in self.mesh.strips.iter().zip(strips) {
                let (aj, bj) = (
                    proj(&sj.leg_a_vlm[sj.n_chord]),
                    proj(&sj.leg_b_vlm[sj.n_chord]),
                );
                v += (vortex(bj, mid) - vortex(aj, mid)) * lj.gamma;
            }
            // x_hat x (B - A) in the y-z plane: (0, dy, dz) -> (0, -dz, dy).
            let e = b - a;
            drag -= 0.5 * rho * strips[i].gamma * (v.x * -e.y + v.y * e.x);
        }
        drag
    }

    /// Circulation from the reduced basis (`Gamma = G c`), for checking the fast path against the dense solve.
    pub fn gamma_from_basis(
        &self,
        cond: &FlightCondition,
        flaps_rad: &[f64],
    ) -> Result<Vec<f64>, AeroError> {
        self.check(cond, flaps_rad)?;
        let mut ws = self.workspace();
        let s = inputs_vlm(cond);
        self.fill_phi(flaps_rad, &mut ws);
        let n_phi = self.reduced.n_phi;
        let g = &self.reduced.g;
        Ok((0..g.nrows())
            .map(|i| {
                (0..6)
                    .map(|m| {
                        (0..n_phi)
                            .map(|j| s[m] * ws.phi[j] * g[(i, m * n_phi + j)])
                            .sum::<f64>()
                    })
                    .sum()
            })
            .collect())
    }
}

/// Wind axes in body coordinates: x along the air-relative velocity, z in the body x-z plane pointing down
/// (lift is along -z), y completing the right-handed set.
pub fn wind_axes(alpha: f64, beta: f64) -> (Vector3<f64>, Vector3<f64>, Vector3<f64>) {
    let (sa, ca) = alpha.sin_cos();
    let (sb, cb) = beta.sin_cos();
    let x = Vector3::new(ca * cb, sb, sa * cb);
    let z = Vector3::new(-sa, 0.0, ca);
    (x, z.cross(&x), z)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The AVX build of `evaluate` (VEX encoding, explicit four-lane `contract_avx`) and the baseline build give
    /// the same bits: both add the same products in the same order. Runs only on a CPU with AVX.
    #[test]
    fn avx_and_baseline_builds_agree_bit_for_bit() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/unstable-168.toml");
        let avx = AeroModel::load(&path, &LoadOptions::default()).unwrap();
        if !avx.avx {
            return;
        }
        let mut base = AeroModel::load(&path, &LoadOptions::default()).unwrap();
        base.avx = false;
        let (mut wa, mut wb) = (avx.workspace(), base.workspace());
        let mut n = 0;
        for (i, alpha_deg) in [-6.0f64, -1.0, 2.0, 5.0, 9.0, 14.0].into_iter().enumerate() {
            for (j, beta_deg) in [-4.0f64, 0.0, 3.0].into_iter().enumerate() {
                let k = (i * 3 + j) as f64;
                let rates = Vector3::new(0.3 * (k - 8.0), 0.7 - 0.1 * k, 0.05 * k);
                let cond = FlightCondition::from_angles(7.0 + k, alpha_deg.to_radians(), beta_deg.to_radians(), rates, 1.225);
                let flaps = [(0.9 * k - 7.0).to_radians(), (3.0 - 0.5 * k).to_radians()];
                let a = avx.evaluate(&cond, &flaps, &mut wa).unwrap();
                let b = base.evaluate(&cond, &flaps, &mut wb).unwrap();
                let bits = |l: &AeroLoads| {
                    let v = [l.force_body.x, l.force_body.y, l.force_body.z, l.moment_body.x, l.moment_body.y,
                        l.moment_body.z, l.cl, l.cd, l.cdi, l.cdv, l.cy, l.alpha, l.beta];
                    (v.map(f64::to_bits), l.stalled_strips)
                };
                assert_eq!(bits(&a), bits(&b), "alpha {alpha_deg} beta {beta_deg}: {a:?} vs {b:?}");
                assert_eq!(wa.strip_gamma.iter().map(|g| g.to_bits()).collect::<Vec<_>>(),
                    wb.strip_gamma.iter().map(|g| g.to_bits()).collect::<Vec<_>>());
                n += 1;
            }
        }
        assert_eq!(n, 18);
    }
}
