//! Parameters of a wheeled base (TOML robot files) and the parameters that
//! identification and sensitivity analysis may vary.

use std::fmt;
use std::str::FromStr;

use serde::{Deserialize, Serialize};

use crate::DynError;

/// The bundled MiR250 file (Tables 3.1 and 3.5).
pub const MIR250_TOML: &str = include_str!("../data/mir250.toml");
/// The bundled TIAGo base file (Table 5.5 and PAL's published wheel data).
pub const TIAGO_BASE_TOML: &str = include_str!("../data/tiago_base.toml");

/// Dimensions of the base. Hinge of caster i at (±a, ±b) from the centre G
/// (x forward, y left), driving wheels at (0, ±b_d).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Geometry {
    /// Body length, m.
    pub length_m: f64,
    /// Body width, m.
    pub width_m: f64,
    /// Body height, m.
    pub height_m: f64,
    /// Distance between the driving wheels, m (2 b_d).
    pub drive_track_m: f64,
    /// Distance between the left and right caster hinges, m (2 b).
    pub caster_track_m: f64,
    /// Distance between the front and rear caster hinges, m (2 a).
    pub caster_wheelbase_m: f64,
    /// Swivel offset b_c between a caster hinge O_i and its wheel centre C_i, m.
    pub caster_offset_m: f64,
    /// Height h of the centre of mass above the floor, m.
    pub com_height_m: f64,
    /// Driving wheel radius r_d, m.
    pub drive_wheel_radius_m: f64,
    /// Driving wheel width (for its inertia), m.
    pub drive_wheel_width_m: f64,
    /// Caster wheel radius, m.
    pub caster_wheel_radius_m: f64,
}

/// Masses and inertias.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MassProps {
    /// Mass of the base with everything rigidly fixed on it, except a
    /// separately modelled arm, kg.
    pub body_kg: f64,
    /// Yaw inertia I_V about the vertical through G, kg·m².
    pub yaw_inertia_kgm2: f64,
    /// Density of the wheel material (solid cylinders), kg/m³.
    pub wheel_density_kgm3: f64,
}

/// The piecewise-linear tyre curves of section 3.3.2.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Friction {
    /// Friction coefficient f of the unstable (sliding) region.
    pub f: f64,
    /// Friction coefficient f_a of the stable (adherent) region.
    pub f_a: f64,
    /// Slip ratio s₁ where the longitudinal force peaks.
    pub s1: f64,
    /// Slip ratio s₂ from which the longitudinal force is constant.
    pub s2: f64,
    /// Slip angle a₁ where the lateral force peaks, rad.
    pub a1: f64,
    /// Slip angle a₂ from which the lateral force is constant, rad.
    pub a2: f64,
    /// Slip angle a_m1 where the self-aligning torque peaks, rad.
    pub am1: f64,
    /// Slip angle a_m2 from which the self-aligning torque is constant, rad.
    pub am2: f64,
    /// Lateral over longitudinal force scale (F_μ,st / F_λ,st).
    pub lateral_ratio: f64,
    /// Self-aligning torque over longitudinal peak force (M_st / F_λ,st), m.
    pub aligning_arm_m: f64,
    /// Speed below which slip ratio and slip angle are regularised, m/s.
    pub regularisation_speed_m_s: f64,
}

/// Caster wheels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Casters {
    /// Viscous friction c of each swivel joint (eq. 3.30), N·m·s/rad.
    pub swivel_damping_nms: f64,
    /// Viscous friction of each caster wheel's axle, N·m·s/rad.
    pub wheel_damping_nms: f64,
    /// Rolling-resistance coefficient of casters 1, 2, 5, 6 (a dragging
    /// caster has a large one); force = coefficient × normal load.
    pub rolling_resistance: [f64; 4],
}

/// DC motors and gearboxes of the driving wheels.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Drive {
    /// Gearbox reduction ratio (motor turns per wheel turn).
    pub gear_ratio: f64,
    /// Torque constant K_t, N·m/A (the back-EMF constant k_c equals it in SI units).
    pub torque_constant_nm_per_a: f64,
    /// Armature resistance R, Ω.
    pub resistance_ohm: f64,
    /// Armature inductance L, H.
    pub inductance_h: f64,
    /// Supply voltage limit of the drive, V.
    pub bus_voltage_v: f64,
    /// Current limit of the velocity loop's output, A.
    pub current_limit_a: f64,
    /// Rotor mass, kg.
    pub rotor_mass_kg: f64,
    /// Rotor diameter, m.
    pub rotor_diameter_m: f64,
    /// Viscous friction of the wheel joint, N·m·s/rad.
    pub wheel_damping_nms: f64,
}

/// Gains of one PI loop (Table 3.5's derivative gains are zero).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PiGains {
    /// Proportional gain.
    pub kp: f64,
    /// Integral gain.
    pub ki: f64,
}

/// Where an arm is mounted on the base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mount {
    /// Mount point T, forward of G, m.
    pub x_m: f64,
    /// Mount point T, left of G, m.
    pub y_m: f64,
    /// Height H of T above the floor, m.
    pub height_m: f64,
}

/// A wheeled base: everything the model needs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BaseParams {
    /// Robot name.
    pub name: String,
    /// Where the numbers come from.
    pub source: String,
    /// Dimensions.
    pub geometry: Geometry,
    /// Masses.
    pub mass: MassProps,
    /// Tyre curves.
    pub friction: Friction,
    /// Caster wheels.
    pub casters: Casters,
    /// Motors and gearboxes.
    pub drive: Drive,
    /// Current loop (V per A).
    pub current_loop: PiGains,
    /// Velocity loop (A per motor rad/s).
    pub velocity_loop: PiGains,
    /// Arm mount.
    pub mount: Mount,
}

impl BaseParams {
    /// Parses and validates a robot file.
    pub fn from_toml(text: &str) -> Result<Self, DynError> {
        let params: Self = toml::from_str(text).map_err(|e| DynError::Params(e.to_string()))?;
        params.validate()?;
        Ok(params)
    }

    /// A bundled robot by name: `mir250` or `tiago` (`tiago-base`).
    pub fn bundled(name: &str) -> Result<Self, DynError> {
        match name.to_ascii_lowercase().as_str() {
            "mir250" | "mir" => Self::from_toml(MIR250_TOML),
            "tiago" | "tiago-base" | "tiago_base" => Self::from_toml(TIAGO_BASE_TOML),
            other => Err(DynError::Params(format!("unknown robot '{other}' (bundled: mir250, tiago)"))),
        }
    }

    /// Checks every number: finite, positive where it must be, curves ordered.
    pub fn validate(&self) -> Result<(), DynError> {
        let g = &self.geometry;
        let positive = [
            ("geometry.length_m", g.length_m),
            ("geometry.width_m", g.width_m),
            ("geometry.height_m", g.height_m),
            ("geometry.drive_track_m", g.drive_track_m),
            ("geometry.caster_track_m", g.caster_track_m),
            ("geometry.caster_wheelbase_m", g.caster_wheelbase_m),
            ("geometry.caster_offset_m", g.caster_offset_m),
            ("geometry.com_height_m", g.com_height_m),
            ("geometry.drive_wheel_radius_m", g.drive_wheel_radius_m),
            ("geometry.drive_wheel_width_m", g.drive_wheel_width_m),
            ("geometry.caster_wheel_radius_m", g.caster_wheel_radius_m),
            ("mass.body_kg", self.mass.body_kg),
            ("mass.yaw_inertia_kgm2", self.mass.yaw_inertia_kgm2),
            ("mass.wheel_density_kgm3", self.mass.wheel_density_kgm3),
            ("friction.f", self.friction.f),
            ("friction.f_a", self.friction.f_a),
            ("friction.s1", self.friction.s1),
            ("friction.a1", self.friction.a1),
            ("friction.am1", self.friction.am1),
            ("friction.lateral_ratio", self.friction.lateral_ratio),
            ("friction.regularisation_speed_m_s", self.friction.regularisation_speed_m_s),
            ("drive.gear_ratio", self.drive.gear_ratio),
            ("drive.torque_constant_nm_per_a", self.drive.torque_constant_nm_per_a),
            ("drive.resistance_ohm", self.drive.resistance_ohm),
            ("drive.inductance_h", self.drive.inductance_h),
            ("drive.bus_voltage_v", self.drive.bus_voltage_v),
            ("drive.current_limit_a", self.drive.current_limit_a),
            ("drive.rotor_mass_kg", self.drive.rotor_mass_kg),
            ("drive.rotor_diameter_m", self.drive.rotor_diameter_m),
            ("mount.height_m", self.mount.height_m),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(DynError::Params(format!("{name} must be a positive number, got {v}")));
            }
        }
        let non_negative = [
            ("friction.aligning_arm_m", self.friction.aligning_arm_m),
            ("casters.swivel_damping_nms", self.casters.swivel_damping_nms),
            ("casters.wheel_damping_nms", self.casters.wheel_damping_nms),
            ("drive.wheel_damping_nms", self.drive.wheel_damping_nms),
            ("current_loop.kp", self.current_loop.kp),
            ("current_loop.ki", self.current_loop.ki),
            ("velocity_loop.kp", self.velocity_loop.kp),
            ("velocity_loop.ki", self.velocity_loop.ki),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(DynError::Params(format!("{name} must be a number ≥ 0, got {v}")));
            }
        }
        for (i, v) in self.casters.rolling_resistance.iter().enumerate() {
            if !(v.is_finite() && *v >= 0.0) {
                return Err(DynError::Params(format!("casters.rolling_resistance[{i}] must be ≥ 0, got {v}")));
            }
        }
        if !(self.mount.x_m.is_finite() && self.mount.y_m.is_finite()) {
            return Err(DynError::Params("mount.x_m and mount.y_m must be finite".into()));
        }
        let fr = &self.friction;
        for (lo, hi, name) in [(fr.s1, fr.s2, "s1 < s2 ≤ 1"), (fr.a1, fr.a2, "a1 < a2"), (fr.am1, fr.am2, "am1 < am2")]
        {
            if hi.partial_cmp(&lo) != Some(std::cmp::Ordering::Greater) || !hi.is_finite() {
                return Err(DynError::Params(format!("friction: need {name}, got {lo} and {hi}")));
            }
        }
        if fr.s2 > 1.0 || fr.a2 > std::f64::consts::FRAC_PI_2 || fr.am2 > std::f64::consts::FRAC_PI_2 {
            return Err(DynError::Params("friction: s2 must be ≤ 1 and a2, am2 ≤ π/2".into()));
        }
        if g.caster_offset_m >= 0.5 * g.caster_wheelbase_m {
            return Err(DynError::Params(
                "geometry.caster_offset_m must be less than half the caster wheelbase".into(),
            ));
        }
        Ok(())
    }

    /// Value of an identifiable parameter.
    pub fn get(&self, id: ParamId) -> f64 {
        match id {
            ParamId::F => self.friction.f,
            ParamId::FA => self.friction.f_a,
            ParamId::S1 => self.friction.s1,
            ParamId::S2 => self.friction.s2,
            ParamId::A1 => self.friction.a1,
            ParamId::A2 => self.friction.a2,
            ParamId::CurrentKi => self.current_loop.ki,
            ParamId::CurrentKp => self.current_loop.kp,
            ParamId::VelocityKp => self.velocity_loop.kp,
            ParamId::VelocityKi => self.velocity_loop.ki,
            ParamId::RotorMass => self.drive.rotor_mass_kg,
            ParamId::SwivelDamping => self.casters.swivel_damping_nms,
            ParamId::WheelDensity => self.mass.wheel_density_kgm3,
            ParamId::ComHeight => self.geometry.com_height_m,
            ParamId::YawInertia => self.mass.yaw_inertia_kgm2,
        }
    }

    /// Sets an identifiable parameter (no validation: call [`Self::validate`]).
    pub fn set(&mut self, id: ParamId, value: f64) {
        let slot = match id {
            ParamId::F => &mut self.friction.f,
            ParamId::FA => &mut self.friction.f_a,
            ParamId::S1 => &mut self.friction.s1,
            ParamId::S2 => &mut self.friction.s2,
            ParamId::A1 => &mut self.friction.a1,
            ParamId::A2 => &mut self.friction.a2,
            ParamId::CurrentKi => &mut self.current_loop.ki,
            ParamId::CurrentKp => &mut self.current_loop.kp,
            ParamId::VelocityKp => &mut self.velocity_loop.kp,
            ParamId::VelocityKi => &mut self.velocity_loop.ki,
            ParamId::RotorMass => &mut self.drive.rotor_mass_kg,
            ParamId::SwivelDamping => &mut self.casters.swivel_damping_nms,
            ParamId::WheelDensity => &mut self.mass.wheel_density_kgm3,
            ParamId::ComHeight => &mut self.geometry.com_height_m,
            ParamId::YawInertia => &mut self.mass.yaw_inertia_kgm2,
        };
        *slot = value;
    }
}

/// A parameter that identification or sensitivity analysis may vary.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum ParamId {
    /// Friction coefficient f (sliding).
    F,
    /// Friction coefficient f_a (adherent).
    FA,
    /// Slip ratio s₁.
    S1,
    /// Slip ratio s₂.
    S2,
    /// Slip angle a₁.
    A1,
    /// Slip angle a₂.
    A2,
    /// Current loop integral gain K_i,i.
    CurrentKi,
    /// Current loop proportional gain.
    CurrentKp,
    /// Velocity loop proportional gain.
    VelocityKp,
    /// Velocity loop integral gain.
    VelocityKi,
    /// Rotor mass.
    RotorMass,
    /// Caster swivel viscous friction c.
    SwivelDamping,
    /// Wheel material density.
    WheelDensity,
    /// Height of the centre of mass.
    ComHeight,
    /// Yaw inertia of the base.
    YawInertia,
}

impl ParamId {
    /// Every parameter, in the order sensitivity analysis reports them.
    pub const ALL: [ParamId; 15] = [
        ParamId::F,
        ParamId::FA,
        ParamId::S1,
        ParamId::S2,
        ParamId::A1,
        ParamId::A2,
        ParamId::CurrentKi,
        ParamId::CurrentKp,
        ParamId::VelocityKp,
        ParamId::VelocityKi,
        ParamId::RotorMass,
        ParamId::SwivelDamping,
        ParamId::WheelDensity,
        ParamId::ComHeight,
        ParamId::YawInertia,
    ];

    /// The dissertation's identified set (section 3.5.3): f, f_a, K_i,i, rotor mass.
    pub const DEFAULT_IDENTIFIED: [ParamId; 4] = [ParamId::F, ParamId::FA, ParamId::CurrentKi, ParamId::RotorMass];

    /// Name as the CLI and files spell it.
    pub fn name(self) -> &'static str {
        match self {
            ParamId::F => "f",
            ParamId::FA => "f_a",
            ParamId::S1 => "s1",
            ParamId::S2 => "s2",
            ParamId::A1 => "a1",
            ParamId::A2 => "a2",
            ParamId::CurrentKi => "ki_current",
            ParamId::CurrentKp => "kp_current",
            ParamId::VelocityKp => "kp_velocity",
            ParamId::VelocityKi => "ki_velocity",
            ParamId::RotorMass => "rotor_mass",
            ParamId::SwivelDamping => "swivel_damping",
            ParamId::WheelDensity => "wheel_density",
            ParamId::ComHeight => "com_height",
            ParamId::YawInertia => "yaw_inertia",
        }
    }

    /// Physical bounds used by identification and as the default sampling
    /// range of the sensitivity analysis (lower, upper).
    pub fn bounds(self) -> (f64, f64) {
        match self {
            ParamId::F => (0.05, 1.2),
            ParamId::FA => (0.05, 1.5),
            ParamId::S1 => (0.01, 0.6),
            ParamId::S2 => (0.65, 1.0),
            ParamId::A1 => (0.01, 0.3),
            ParamId::A2 => (0.35, 1.2),
            ParamId::CurrentKi => (0.1, 100.0),
            ParamId::CurrentKp => (1.0, 200.0),
            ParamId::VelocityKp => (1.0, 200.0),
            ParamId::VelocityKi => (0.0, 10.0),
            ParamId::RotorMass => (0.1, 10.0),
            ParamId::SwivelDamping => (0.0, 1.0),
            ParamId::WheelDensity => (10.0, 2000.0),
            ParamId::ComHeight => (0.05, 0.6),
            ParamId::YawInertia => (0.5, 50.0),
        }
    }
}

impl fmt::Display for ParamId {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for ParamId {
    type Err = DynError;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let key = s.trim().to_ascii_lowercase();
        let alias = match key.as_str() {
            "fa" => "f_a",
            "k_i" | "ki" | "ki_i" | "k_ii" => "ki_current",
            "m_rotor" | "rotor_mass_kg" => "rotor_mass",
            "c" => "swivel_damping",
            other => other,
        };
        ParamId::ALL.into_iter().find(|p| p.name() == alias).ok_or_else(|| {
            let names: Vec<&str> = ParamId::ALL.iter().map(|p| p.name()).collect();
            DynError::Params(format!("unknown parameter '{s}' (known: {})", names.join(", ")))
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bundled_footprints_are_the_catalogs() {
        for (name, spec) in [("mir250", recell_core::bases::MIR250), ("tiago", recell_core::bases::TIAGO)] {
            let g = BaseParams::bundled(name).unwrap().geometry;
            assert_eq!((g.length_m, g.width_m), (spec.footprint_length_m, spec.footprint_width_m), "{name}");
        }
    }

    #[test]
    fn bundled_files_load() {
        let mir = BaseParams::bundled("mir250").unwrap();
        assert_eq!(mir.mass.body_kg, 83.0);
        assert_eq!(mir.drive.gear_ratio, 10.167);
        assert_eq!(mir.friction.f, 0.3);
        let tiago = BaseParams::bundled("tiago").unwrap();
        assert_eq!(tiago.mass.body_kg, 40.0);
    }

    #[test]
    fn bad_field_is_named() {
        let text = MIR250_TOML.replace("body_kg = 83.0", "body_kg = -1.0");
        let err = BaseParams::from_toml(&text).unwrap_err().to_string();
        assert!(err.contains("mass.body_kg"), "{err}");
    }

    #[test]
    fn param_names_round_trip() {
        for p in ParamId::ALL {
            assert_eq!(p.name().parse::<ParamId>().unwrap(), p);
            let mut params = BaseParams::bundled("mir250").unwrap();
            let v = params.get(p) * 1.1 + 0.01;
            params.set(p, v);
            assert_eq!(params.get(p), v);
        }
        assert!("nonsense".parse::<ParamId>().is_err());
    }
}
