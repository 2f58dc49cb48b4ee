//! The wing TOML file (`docs/config-wing.md`): the right half of the wing as a chain of trapezoidal partitions,
//! mirrored about y = 0, in VLM axes (x aft, y right, z up, origin at the root leading edge). This is the thesis's
//! `wingdef.m` (Appendix A, Algorithm 5) with readable names. Parsing rejects unknown keys; [`WingConfig::validate`]
//! rejects values the method cannot use, naming the field.

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::AeroError;

/// The whole wing file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WingConfig {
    pub name: String,
    /// Reference quantities; each one is computed from the planform when absent.
    #[serde(default)]
    pub reference: ReferenceConfig,
    #[serde(default)]
    pub mass: MassConfig,
    /// Numerical options of the lattice.
    #[serde(default)]
    pub vlm: VlmConfig,
    pub partition: Vec<PartitionConfig>,
}

/// `[reference]`: area (m^2), mean aerodynamic chord (m), span (m).
#[derive(Debug, Clone, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceConfig {
    pub area: Option<f64>,
    pub chord: Option<f64>,
    pub span: Option<f64>,
}

/// `[mass]`: the moment reference point `cg` (VLM axes, m). Other keys are kept for the mass estimate.
#[derive(Debug, Clone, Default, Deserialize)]
pub struct MassConfig {
    #[serde(default)]
    pub cg: [f64; 3],
    #[serde(flatten)]
    pub other: toml::Table,
}

/// `[vlm]`: numerical options.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VlmConfig {
    /// Vortex core radius as a fraction of the reference chord (see `biot_savart`). Default 1e-4.
    #[serde(default = "default_core")]
    pub core_fraction: f64,
    /// Vortex core at the midpoints of chordwise legs, as a fraction of the leg's length (see `influence`).
    #[serde(default = "default_leg_core")]
    pub leg_core_fraction: f64,
    /// Add the polar's profile moment per strip. Off by default: the cambered lattice already carries the
    /// inviscid section moment, so adding the polar's full cm would count camber twice.
    #[serde(default)]
    pub profile_moment: bool,
    /// Velocity in the Kutta-Joukowski force (see [`ForceVelocity`]). Default `local`.
    #[serde(default)]
    pub force_velocity: ForceVelocity,
}

/// The velocity that crosses a segment's circulation in the Kutta-Joukowski force `F = rho Gamma (V x l)`.
/// The angular rates enter the boundary condition either way (thesis eq. 28); this chooses whether they also
/// enter the force.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ForceVelocity {
    /// The local velocity at the segment: CG translation, `omega x r` and the induced velocity (Katz & Plotkin
    /// 12.3). The advancing wing of a yawing wing carries more lift: Cl_r close to the lifting-line CL/4.
    #[default]
    Local,
    /// The CG translation plus the induced velocity, without `omega x r`: the thesis's force, eq. 24
    /// (`rho V Gamma dy` with the flight speed V). A yaw rate then changes the lift only through the
    /// circulation; on a planar wing it does not change it at all, so Cl_r comes from the winglets alone.
    Freestream,
}

fn default_core() -> f64 {
    1e-4
}

fn default_leg_core() -> f64 {
    0.1
}

impl Default for VlmConfig {
    fn default() -> Self {
        VlmConfig {
            core_fraction: default_core(),
            leg_core_fraction: default_leg_core(),
            profile_moment: false,
            force_velocity: ForceVelocity::Local,
        }
    }
}

/// Panel spacing along one direction.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Spacing {
    #[default]
    Uniform,
    /// Cosine spacing: nodes cluster at both ends (leading and trailing edge, or root and tip).
    Cosine,
}

/// How twist (incidence) is applied.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Incidence {
    /// Rotate the section geometry about its leading edge (the thesis).
    #[default]
    Geometry,
    /// Keep the geometry and tilt only the normals (AVL's `ANGLE`/`Ainc`).
    Normals,
}

/// One `[[partition]]`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PartitionConfig {
    pub span: f64,
    pub root_chord: f64,
    pub tip_chord: f64,
    #[serde(default)]
    pub sweep_deg: f64,
    #[serde(default)]
    pub dihedral_deg: f64,
    #[serde(default)]
    pub twist_root_deg: f64,
    #[serde(default)]
    pub twist_tip_deg: f64,
    #[serde(default)]
    pub offset: [f64; 3],
    pub panels_span: usize,
    pub panels_chord: usize,
    #[serde(default)]
    pub spacing_span: Spacing,
    #[serde(default)]
    pub spacing_chord: Spacing,
    #[serde(default)]
    pub incidence: Incidence,
    pub airfoil: Option<String>,
    pub polar: Option<String>,
    pub flap: Option<FlapConfig>,
}

/// `flap = { hinge = 0.75, left = "elevon_left", right = "elevon_right" }`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlapConfig {
    /// Hinge position as a fraction of the chord from the leading edge (0 < hinge < 1).
    pub hinge: f64,
    pub left: Option<String>,
    pub right: Option<String>,
}

impl WingConfig {
    /// Parse a wing file (no validation yet, no files opened besides `path`).
    pub fn read(path: &Path) -> Result<WingConfig, AeroError> {
        let text = std::fs::read_to_string(path).map_err(|source| AeroError::Io {
            path: path.into(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parse TOML text; `path` only names the source in errors.
    pub fn parse(text: &str, path: &Path) -> Result<WingConfig, AeroError> {
        toml::from_str(text).map_err(|e| AeroError::Toml {
            path: path.into(),
            message: e.to_string(),
        })
    }

    /// Reject values that would produce a degenerate mesh or an ambiguous control surface.
    pub fn validate(&self, path: &Path) -> Result<(), AeroError> {
        let bad = |field: String, problem: String| {
            Err(AeroError::Invalid {
                path: PathBuf::from(path),
                field,
                problem,
            })
        };
        if self.partition.is_empty() {
            return bad(
                "partition".into(),
                "at least one [[partition]] is needed".into(),
            );
        }
        for (name, v) in [
            ("reference.area", self.reference.area),
            ("reference.chord", self.reference.chord),
            ("reference.span", self.reference.span),
        ] {
            if let Some(v) = v
                && !(v.is_finite() && v > 0.0)
            {
                return bad(name.into(), format!("must be a positive number, got {v}"));
            }
        }
        if self.mass.cg.iter().any(|v| !v.is_finite()) {
            return bad(
                "mass.cg".into(),
                format!("must be finite, got {:?}", self.mass.cg),
            );
        }
        if !(self.vlm.core_fraction.is_finite()
            && self.vlm.core_fraction >= 0.0
            && self.vlm.core_fraction < 0.1)
        {
            return bad(
                "vlm.core_fraction".into(),
                format!("must be in [0, 0.1), got {}", self.vlm.core_fraction),
            );
        }
        if !(self.vlm.leg_core_fraction.is_finite()
            && (0.0..=0.5).contains(&self.vlm.leg_core_fraction))
        {
            return bad(
                "vlm.leg_core_fraction".into(),
                format!("must be in [0, 0.5], got {}", self.vlm.leg_core_fraction),
            );
        }
        let mut sides: Vec<(String, &'static str, usize)> = Vec::new();
        for (k, p) in self.partition.iter().enumerate() {
            let f = |name: &str| format!("partition[{k}].{name}");
            for (name, v) in [
                ("span", p.span),
                ("root_chord", p.root_chord),
                ("tip_chord", p.tip_chord),
            ] {
                if !(v.is_finite() && v > 0.0) {
                    return bad(
                        f(name),
                        format!("must be a positive length in metres, got {v}"),
                    );
                }
            }
            for (name, v) in [("sweep_deg", p.sweep_deg), ("dihedral_deg", p.dihedral_deg)] {
                if !(v.is_finite() && v.abs() < 89.0
                    || name == "dihedral_deg" && v.is_finite() && v.abs() <= 180.0)
                {
                    return bad(f(name), format!("out of range: {v}"));
                }
            }
            for (name, v) in [
                ("twist_root_deg", p.twist_root_deg),
                ("twist_tip_deg", p.twist_tip_deg),
            ] {
                if !(v.is_finite() && v.abs() < 45.0) {
                    return bad(f(name), format!("must be within +-45 degrees, got {v}"));
                }
            }
            if p.offset.iter().any(|v| !v.is_finite()) {
                return bad(f("offset"), format!("must be finite, got {:?}", p.offset));
            }
            if p.panels_span == 0 {
                return bad(f("panels_span"), "must be at least 1".into());
            }
            if p.panels_chord == 0 {
                return bad(f("panels_chord"), "must be at least 1".into());
            }
            if p.panels_span * p.panels_chord > 20_000 {
                return bad(
                    f("panels_span"),
                    "more than 20000 panels in one partition".into(),
                );
            }
            if let Some(flap) = &p.flap {
                if !(flap.hinge.is_finite() && flap.hinge > 0.0 && flap.hinge < 1.0) {
                    return bad(
                        f("flap.hinge"),
                        format!(
                            "must be a chord fraction strictly between 0 and 1, got {}",
                            flap.hinge
                        ),
                    );
                }
                if p.panels_chord < 2 {
                    return bad(f("panels_chord"), "a partition with a flap needs at least 2 chordwise panels (one ahead of the hinge, one behind)".into());
                }
                if flap.left.is_none() && flap.right.is_none() {
                    return bad(
                        f("flap"),
                        "names neither a `left` nor a `right` surface".into(),
                    );
                }
                if flap.left.is_some() && flap.left == flap.right {
                    return bad(
                        f("flap.right"),
                        format!(
                            "surface `{}` is named twice (left and right must be independent surfaces)",
                            flap.left.as_deref().unwrap_or("")
                        ),
                    );
                }
                for (side, name) in [("left", &flap.left), ("right", &flap.right)] {
                    let Some(name) = name else { continue };
                    if name.trim().is_empty() {
                        return bad(f(&format!("flap.{side}")), "surface name is empty".into());
                    }
                    if let Some((_, other_side, other_k)) =
                        sides.iter().find(|(n, s, _)| n == name && *s != side)
                    {
                        return bad(
                            f(&format!("flap.{side}")),
                            format!(
                                "surface `{name}` is named twice: as the {other_side} surface of partition[{other_k}] and as the {side} surface here"
                            ),
                        );
                    }
                    if let Some((_, _, other_k)) = sides.iter().rev().find(|(n, _, _)| n == name)
                        && *other_k + 1 != k
                    {
                        return bad(
                            f(&format!("flap.{side}")),
                            format!(
                                "surface `{name}` is named twice: also on partition[{other_k}], which is not adjacent (one surface may only span neighbouring partitions)"
                            ),
                        );
                    }
                    sides.push((name.clone(), side, k));
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"
name = "t"
[[partition]]
span = 1.0
root_chord = 0.3
tip_chord = 0.2
panels_span = 4
panels_chord = 3
flap = { hinge = 0.75, left = "l", right = "r" }
"#;

    fn check(text: &str) -> Result<(), AeroError> {
        let p = Path::new("wing.toml");
        WingConfig::parse(text, p)?.validate(p)
    }

    #[test]
    fn accepts_minimal() {
        check(OK).unwrap();
    }

    #[test]
    fn errors_name_field_and_problem() {
        let cases = [
            (
                OK.replace("root_chord = 0.3", "root_chord = 0.0"),
                "partition[0].root_chord",
            ),
            (
                OK.replace("root_chord = 0.3", "root_chord = -0.3"),
                "partition[0].root_chord",
            ),
            (OK.replace("span = 1.0", "span = 0.0"), "partition[0].span"),
            (
                OK.replace("panels_span = 4", "panels_span = 0"),
                "partition[0].panels_span",
            ),
            (
                OK.replace("panels_chord = 3", "panels_chord = 0"),
                "partition[0].panels_chord",
            ),
            (OK.replace("right = \"r\"", "right = \"l\""), "named twice"),
            (OK.replace("hinge = 0.75", "hinge = 1.5"), "flap.hinge"),
            (
                OK.replace("span = 1.0", "span = 1.0\nsweeep_deg = 3"),
                "sweeep_deg",
            ),
            (
                OK.replace("name = \"t\"", "name = \"t\"\n[reference]\narea = -1"),
                "reference.area",
            ),
        ];
        for (text, needle) in cases {
            let msg = check(&text).unwrap_err().to_string();
            assert!(
                msg.contains(needle),
                "error `{msg}` should mention `{needle}`"
            );
            assert!(
                msg.contains("wing.toml"),
                "error `{msg}` should name the file"
            );
        }
    }

    #[test]
    fn aero_section_of_a_scenario() {
        let t: toml::Table = toml::from_str("force_velocity = \"freestream\"").unwrap();
        let o = crate::LoadOptions::from_table(Some(&t), Path::new("s.toml")).unwrap();
        assert_eq!(o.force_velocity, Some(crate::ForceVelocity::Freestream));
        assert_eq!(o.cg_vlm, None);
        let none = crate::LoadOptions::from_table(None, Path::new("s.toml")).unwrap();
        assert_eq!(none.force_velocity, None);
        for (text, needle) in [
            ("cg = [0.1, 0.0, 0.0]", "cg"),
            ("force_velocity = \"fast\"", "fast"),
        ] {
            let t: toml::Table = toml::from_str(text).unwrap();
            let msg = crate::LoadOptions::from_table(Some(&t), Path::new("s.toml"))
                .unwrap_err()
                .to_string();
            assert!(msg.contains("s.toml") && msg.contains(needle), "{msg}");
        }
    }

    #[test]
    fn same_surface_on_two_sides_is_an_error() {
        let text = format!(
            "{OK}\n[[partition]]\nspan = 1.0\nroot_chord = 0.2\ntip_chord = 0.1\npanels_span = 2\npanels_chord = 2\nflap = {{ hinge = 0.7, left = \"r\" }}\n"
        );
        let msg = check(&text).unwrap_err().to_string();
        assert!(
            msg.contains("partition[1].flap.left") && msg.contains("named twice"),
            "{msg}"
        );
        // The same name on the same side of the neighbouring partition is one surface spanning both.
        let text = text.replace("left = \"r\"", "right = \"r\"");
        check(&text).unwrap();
    }
}
