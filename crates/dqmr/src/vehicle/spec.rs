//! The `[vehicle]` table of a scenario (or a vehicle file): a preset with its overrides, or
//! rotors of one's own, and the vehicles built from it.

use super::{Rotor, Spin, Vehicle};
use crate::error::{finite, positive, Error, Result};
use nalgebra::{Matrix3, Unit, Vector3};
use serde::{Deserialize, Serialize};

/// The AscTec Neo 11 of RotorS (docs/vehicles.md).
pub mod neo11 {
    #![allow(missing_docs)]
    pub const MASS: f64 = 3.42;
    /// RotorS' principal moments, kg m². Jzz > Jxx + Jyy: no rigid body has them (the
    /// triangle inequality of principal moments), and MuJoCo refuses them.
    pub const ROTORS_INERTIA: [f64; 3] = [0.0609, 0.0688, 0.1489];
    /// The presets' moments: RotorS' with Jzz lowered to Jxx + Jyy, the nearest rigid body's.
    pub const INERTIA: [f64; 3] = [0.0609, 0.0688, 0.0609 + 0.0688];
    pub const ARM: f64 = 0.2895;
    pub const ARM_ANGLES_DEG: [f64; 6] = [30.0, 90.0, 150.0, -150.0, -90.0, -30.0];
    pub const K_F: f64 = 1.269e-5;
    pub const K_M: f64 = 0.016754;
    pub const W_MAX: f64 = 1047.2;
    pub const TAU: f64 = 0.0182;
    pub const DRAG: f64 = 2.0673e-4;
    /// RotorS' own cant, alternating ±5° about each arm.
    pub const CANT_DEG: f64 = 5.0;
    /// Default cant of `neo11-tilted`: see [`super::VehicleSpec`] and docs/vehicles.md.
    pub const TILTED_CANT_DEG: f64 = 20.0;
}

/// A flat quadrotor's published numbers, the presets `crazyflie` and `x500` (docs/vehicles.md).
#[derive(Clone, Copy, Debug)]
pub struct Quadrotor {
    /// kg.
    pub mass: f64,
    /// Principal moments, kg m².
    pub inertia: [f64; 3],
    /// Centre to hub, m.
    pub arm: f64,
    /// Each arm's direction from the body x axis, rotor by rotor, degrees.
    pub arm_angles_deg: [f64; 4],
    /// Each rotor's spin.
    pub spins: [Spin; 4],
    /// Thrust coefficient, N s².
    pub k_f: f64,
    /// Drag torque per thrust, m.
    pub k_m: f64,
    /// rad/s.
    pub w_max: f64,
    /// Motor time constants speeding up and slowing down, s.
    pub tau_up: f64,
    #[allow(missing_docs)]
    pub tau_down: f64,
    /// Rotor drag, N/(rad/s · m/s).
    pub drag: f64,
}

/// The Crazyflie 2.x as RotorPy ships it (`rotorpy/vehicles/crazyflie_params.py`: Förster,
/// "System Identification of the Crazyflie 2.0 Nano Quadrocopter", 2015, and Bitcraze's thrust
/// measurements; docs/vehicles.md): an X quadrotor of 30 g.
pub mod crazyflie {
    use super::{Quadrotor, Spin};

    /// RotorPy's principal moments, kg m². Jzz > Jxx + Jyy, as the Neo 11's: no rigid body has
    /// them, and MuJoCo refuses them.
    pub const ROTORPY_INERTIA: [f64; 3] = [1.43e-5, 1.43e-5, 2.89e-5];

    /// RotorPy's numbers, its rotors 1 to 4 front left, front right, back right, back left; its
    /// `rotor_directions` [1, −1, 1, −1] make +z yaw torque on rotors 1 and 3, the reaction of a
    /// clockwise rotor. The moments are RotorPy's with Jzz lowered to Jxx + Jyy (1% less), the
    /// nearest rigid body's; `k_m` is RotorPy's `k_m / k_eta`.
    pub const AIRFRAME: Quadrotor = Quadrotor {
        mass: 0.03,
        inertia: [1.43e-5, 1.43e-5, 1.43e-5 + 1.43e-5],
        arm: 0.043,
        arm_angles_deg: [45.0, -45.0, -135.0, 135.0],
        spins: [Spin::Cw, Spin::Ccw, Spin::Cw, Spin::Ccw],
        k_f: 2.3e-8,
        k_m: 7.8e-10 / 2.3e-8,
        w_max: 2500.0,
        tau_up: 0.072,
        tau_down: 0.072,
        drag: 10.2506e-7,
    };
}

/// PX4's X500 in its Gazebo simulation (`PX4-gazebo-models`, `models/x500` and `x500_base`):
/// the 2 kg class of quadrotor PX4 flies (docs/vehicles.md).
pub mod x500 {
    use super::{Quadrotor, Spin};

    /// The base link's mass and moments (the four 16 g rotor links left out), rotors 0 to 3 at
    /// (±0.174, ∓0.174) m as the model places them, its motor model's constants
    /// (`motorConstant`, `momentConstant`, `maxRotVelocity`, `timeConstantUp`/`Down`,
    /// `rotorDragCoefficient`).
    pub const AIRFRAME: Quadrotor = Quadrotor {
        mass: 2.0,
        inertia: [0.02166666666666667, 0.02166666666666667, 0.04],
        arm: 0.24607315985291906, // 0.174 √2
        arm_angles_deg: [-45.0, 135.0, 45.0, -135.0],
        spins: [Spin::Ccw, Spin::Ccw, Spin::Cw, Spin::Cw],
        k_f: 8.54858e-6,
        k_m: 0.016,
        w_max: 1000.0,
        tau_up: 0.0125,
        tau_down: 0.025,
        drag: 8.06428e-5,
    };
}

/// Inertia as given in a file: the diagonal `[Jxx, Jyy, Jzz]`, the full matrix, or `"rotors"`
/// for RotorS' Neo 11 moments as published (not a rigid body's: see [`VehicleSpec`]).
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum InertiaSpec {
    /// Principal moments.
    Diagonal([f64; 3]),
    /// Full symmetric matrix, row by row.
    Full([[f64; 3]; 3]),
    /// `"rotors"`: RotorS' Neo 11 moments, [`neo11::ROTORS_INERTIA`].
    Rotors(RotorsInertia),
}

/// The string `"rotors"` of [`InertiaSpec::Rotors`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RotorsInertia;

impl Serialize for RotorsInertia {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str("rotors")
    }
}

const INERTIA_EXPECTED: &str = "[Jxx, Jyy, Jzz], a 3×3 matrix [[...], [...], [...]] in kg m², or \"rotors\" (RotorS' Neo 11 moments)";

impl schemars::JsonSchema for InertiaSpec {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "InertiaSpec".into()
    }
    fn json_schema(_: &mut schemars::SchemaGenerator) -> schemars::Schema {
        schemars::json_schema!({
            "description": INERTIA_EXPECTED,
            "unit": "kg m²",
            "oneOf": [
                {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3},
                {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 3, "maxItems": 3}, "minItems": 3, "maxItems": 3},
                {"const": "rotors"}
            ]
        })
    }
}

// Through a TOML value, so that a wrong one says what an inertia is (serde's untagged enum says
// only "data did not match any variant").
impl<'de> Deserialize<'de> for InertiaSpec {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let value = toml::Value::deserialize(d)?;
        let number = |v: &toml::Value| v.as_float().or_else(|| v.as_integer().map(|i| i as f64));
        let row = |v: &toml::Value| -> Option<[f64; 3]> {
            let a = v.as_array().filter(|a| a.len() == 3)?;
            Some([number(&a[0])?, number(&a[1])?, number(&a[2])?])
        };
        let rows = value.as_array().filter(|a| a.len() == 3);
        if let Some(d) = row(&value) {
            return Ok(InertiaSpec::Diagonal(d));
        }
        if let Some([a, b, c]) = rows.and_then(|r| Some([row(&r[0])?, row(&r[1])?, row(&r[2])?])) {
            return Ok(InertiaSpec::Full([a, b, c]));
        }
        if value.as_str() == Some("rotors") {
            return Ok(InertiaSpec::Rotors(RotorsInertia));
        }
        Err(serde::de::Error::custom(format!("inertia = {value}: expected {INERTIA_EXPECTED}")))
    }
}

impl InertiaSpec {
    fn matrix(&self) -> Matrix3<f64> {
        match self {
            InertiaSpec::Diagonal(d) => Matrix3::from_diagonal(&Vector3::from(*d)),
            InertiaSpec::Full(m) => Matrix3::from_fn(|i, j| m[i][j]),
            InertiaSpec::Rotors(_) => Matrix3::from_diagonal(&Vector3::from(neo11::ROTORS_INERTIA)),
        }
    }
}

/// One rotor (`[[vehicle.rotors]]`). Motor constants left out fall back to the vehicle's.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RotorSpec {
    /// Hub position from the centre of mass, body frame.
    #[schemars(extend("unit" = "m"))]
    pub position: [f64; 3],
    /// Thrust direction, body frame (normalized; non-zero).
    pub axis: [f64; 3],
    /// Spin seen from above along the axis: "ccw" (reaction torque along −axis) or "cw".
    pub spin: Option<Spin>,
    #[serde(flatten)]
    #[allow(missing_docs)]
    pub motor: MotorSpec,
}

/// Rotor and motor constants, each optional so that a file can give them once for all rotors.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MotorSpec {
    /// Thrust coefficient: thrust = k_f ω².
    #[schemars(extend("unit" = "N s²/rad²", "exclusiveMinimum" = 0.0))]
    pub k_f: Option<f64>,
    /// Drag torque per thrust: torque = k_m k_f ω².
    #[schemars(extend("unit" = "m", "minimum" = 0.0))]
    pub k_m: Option<f64>,
    /// Lowest rotor speed.
    #[schemars(extend("unit" = "rad/s", "minimum" = 0.0))]
    pub w_min: Option<f64>,
    /// Highest rotor speed (> w_min).
    #[schemars(extend("unit" = "rad/s", "exclusiveMinimum" = 0.0))]
    pub w_max: Option<f64>,
    /// Motor time constant, speeding up.
    #[schemars(extend("unit" = "s", "minimum" = 0.0))]
    pub tau_up: Option<f64>,
    /// Motor time constant, slowing down.
    #[schemars(extend("unit" = "s", "minimum" = 0.0))]
    pub tau_down: Option<f64>,
    /// Rotor drag: force −drag ω v_⊥ against the air-relative velocity across the axis.
    #[schemars(extend("unit" = "N s²/(m rad)", "minimum" = 0.0))]
    pub drag: Option<f64>,
}

impl MotorSpec {
    /// `self` where given, else `base`.
    fn or(&self, base: &MotorSpec) -> MotorSpec {
        MotorSpec {
            k_f: self.k_f.or(base.k_f),
            k_m: self.k_m.or(base.k_m),
            w_min: self.w_min.or(base.w_min),
            w_max: self.w_max.or(base.w_max),
            tau_up: self.tau_up.or(base.tau_up),
            tau_down: self.tau_down.or(base.tau_down),
            drag: self.drag.or(base.drag),
        }
    }
}

/// A vehicle as written in TOML: a preset with overrides, or rotors given one by one.
///
/// ```toml
/// preset = "neo11-tilted"
/// cant_deg = 25.0
/// mass = 3.6
/// ```
/// or
/// ```toml
/// name = "my-hex"
/// mass = 2.0
/// inertia = [0.02, 0.02, 0.04]
/// k_f = 1e-5
/// k_m = 0.016
/// w_max = 1000.0
/// [[rotors]]
/// position = [0.25, 0.0, 0.0]
/// axis = [0.0, 0.34, 0.94]
/// spin = "ccw"
/// # ... five more
/// ```
///
/// Presets: `neo11` (RotorS' Neo 11, rotors canted ±5° about their arms, alternating),
/// `neo11-tilted` (the same airframe with `cant_deg`, default 20°) and `hex-coplanar` (no cant,
/// so not fully actuated). `neo11-tilted` defaults to 20° because at 20° the vehicle can hold
/// about 10.7° of roll or pitch at hover (18.6% of its weight sideways in every direction),
/// twice the 5° attitude profile of the paper's experiment, while hovering costs only 6% more
/// thrust than a flat hexarotor (1/cos 20°) and the thrust-to-weight ratio stays above 2.3.
///
/// The presets' inertia is RotorS' with Jzz lowered to Jxx + Jyy ([`neo11::INERTIA`]):
/// RotorS' own moments ([`neo11::ROTORS_INERTIA`], `inertia = "rotors"`) break the triangle
/// inequality every rigid body satisfies, so MuJoCo refuses them (docs/vehicles.md).
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// A name for reports (default: the preset's, or "custom").
    pub name: Option<String>,
    /// A preset airframe to start from; every other key overrides it. Either `preset` or
    /// `rotors`.
    #[schemars(extend("enum" = PRESETS))]
    pub preset: Option<String>,
    /// Cant of each rotor about its arm, alternating with the spin (`neo11-tilted` only;
    /// default 20).
    #[schemars(extend("unit" = "deg", "minimum" = 0.0, "exclusiveMaximum" = 90.0))]
    pub cant_deg: Option<f64>,
    /// Distance from the centre to each hub (presets only; the Neo 11s' 0.2895, the Crazyflie's
    /// 0.043, the X500's 0.246).
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub arm_length: Option<f64>,
    /// Mass (presets: the Neo 11s' 3.42, the Crazyflie's 0.03, the X500's 2.0).
    #[schemars(extend("unit" = "kg", "exclusiveMinimum" = 0.0))]
    pub mass: Option<f64>,
    /// Inertia about the centre of mass, body frame (presets: the Neo 11s' [0.0609, 0.0688,
    /// 0.1297], the Crazyflie's [1.43e-5, 1.43e-5, 2.86e-5], the X500's [0.0217, 0.0217, 0.04]).
    pub inertia: Option<InertiaSpec>,
    #[serde(flatten)]
    #[allow(missing_docs)]
    pub motor: MotorSpec,
    /// The rotors one by one, instead of a preset.
    pub rotors: Option<Vec<RotorSpec>>,
}

/// The preset airframes, by name.
pub const PRESETS: [&str; 5] = ["neo11", "neo11-tilted", "hex-coplanar", "crazyflie", "x500"];

impl VehicleSpec {
    /// Parses a TOML vehicle description: a vehicle file's keys, or a file holding a
    /// `[vehicle]` table (a scenario file), whose table is read.
    pub fn from_toml(text: &str) -> Result<Self> {
        let parse = |e: toml::de::Error| Error::Parse(format!("vehicle TOML: {e}"));
        let table: toml::Table = toml::from_str(text).map_err(parse)?;
        match table.get("vehicle") {
            Some(toml::Value::Table(vehicle)) => vehicle.clone().try_into().map_err(parse),
            // Parsed as text again, so that an error keeps its line.
            _ => toml::from_str(text).map_err(parse),
        }
    }

    /// Builds the vehicle, validating every field.
    pub fn build(&self) -> Result<Vehicle> {
        let (default_name, rotors, mass, inertia) = match (&self.preset, &self.rotors) {
            (Some(_), Some(_)) => return Err(Error::field("vehicle.rotors", "a rotor list", "either `preset` or `rotors`, not both")),
            (None, None) => return Err(Error::field("vehicle", "no preset and no rotors", "`preset = \"...\"` or a `[[rotors]]` list")),
            (Some(p), None) => self.preset_parts(p)?,
            (None, Some(rs)) => {
                let mass = self.mass.ok_or_else(|| Error::field("vehicle.mass", "missing", "the mass in kg"))?;
                let inertia = self.inertia.as_ref().ok_or_else(|| Error::field("vehicle.inertia", "missing", "[Jxx, Jyy, Jzz] or a 3×3 matrix in kg m²"))?.matrix();
                let rotors = rs.iter().enumerate().map(|(i, r)| custom_rotor(i, r, &r.motor.or(&self.motor))).collect::<Result<Vec<_>>>()?;
                ("custom".to_string(), rotors, mass, inertia)
            }
        };
        let name = self.name.clone().unwrap_or(default_name);
        Vehicle::new(&name, mass, inertia, rotors)
    }

    fn preset_parts(&self, preset: &str) -> Result<(String, Vec<Rotor>, f64, Matrix3<f64>)> {
        match preset {
            "crazyflie" => return self.quadrotor_parts(preset, &crazyflie::AIRFRAME),
            "x500" => return self.quadrotor_parts(preset, &x500::AIRFRAME),
            _ => {}
        }
        let cant_deg = match preset {
            "neo11" | "hex-coplanar" if self.cant_deg.is_some() => {
                return Err(Error::field(
                    "vehicle.cant_deg",
                    self.cant_deg.unwrap_or_default(),
                    format!("no cant_deg for preset '{preset}' (its cant is fixed); use preset 'neo11-tilted'"),
                ))
            }
            "neo11" => neo11::CANT_DEG,
            "neo11-tilted" => self.cant_deg.unwrap_or(neo11::TILTED_CANT_DEG),
            "hex-coplanar" => 0.0,
            other => return Err(Error::field("vehicle.preset", other, format!("one of {}", PRESETS.map(|p| format!("'{p}'")).join(", ")))),
        };
        if !(cant_deg.is_finite() && (0.0..90.0).contains(&cant_deg)) {
            return Err(Error::field("vehicle.cant_deg", cant_deg, "an angle in [0, 90) degrees"));
        }
        let arm = positive("vehicle.arm_length", self.arm_length.unwrap_or(neo11::ARM))?;
        let mass = self.mass.unwrap_or(neo11::MASS);
        let inertia = self.inertia.as_ref().map(InertiaSpec::matrix).unwrap_or_else(|| Matrix3::from_diagonal(&Vector3::from(neo11::INERTIA)));
        let m = &self.motor;
        let rotors = hexarotor(arm, cant_deg.to_radians(), &m.or(&neo11_motor()))?;
        Ok((preset.to_string(), rotors, mass, inertia))
    }
}

impl VehicleSpec {
    /// A flat quadrotor preset: its rotors on an X, every override but a cant taken.
    fn quadrotor_parts(&self, preset: &str, q: &Quadrotor) -> Result<(String, Vec<Rotor>, f64, Matrix3<f64>)> {
        if let Some(cant) = self.cant_deg {
            return Err(Error::field("vehicle.cant_deg", cant, format!("no cant_deg for preset '{preset}' (its rotors are flat)")));
        }
        let arm = positive("vehicle.arm_length", self.arm_length.unwrap_or(q.arm))?;
        let mass = self.mass.unwrap_or(q.mass);
        let inertia = self.inertia.as_ref().map(InertiaSpec::matrix).unwrap_or_else(|| Matrix3::from_diagonal(&Vector3::from(q.inertia)));
        let motor = self.motor.or(&MotorSpec {
            k_f: Some(q.k_f),
            k_m: Some(q.k_m),
            w_min: Some(0.0),
            w_max: Some(q.w_max),
            tau_up: Some(q.tau_up),
            tau_down: Some(q.tau_down),
            drag: Some(q.drag),
        });
        let rotors = q
            .arm_angles_deg
            .iter()
            .zip(q.spins)
            .enumerate()
            .map(|(i, (deg, spin))| {
                let th = deg.to_radians();
                motor_rotor(&format!("vehicle.rotors[{i}]"), Vector3::new(th.cos(), th.sin(), 0.0) * arm, Vector3::z(), spin, &motor)
            })
            .collect::<Result<Vec<_>>>()?;
        Ok((preset.to_string(), rotors, mass, inertia))
    }
}

fn neo11_motor() -> MotorSpec {
    MotorSpec {
        k_f: Some(neo11::K_F),
        k_m: Some(neo11::K_M),
        w_min: Some(0.0),
        w_max: Some(neo11::W_MAX),
        tau_up: Some(neo11::TAU),
        tau_down: Some(neo11::TAU),
        drag: Some(neo11::DRAG),
    }
}

/// A star hexarotor: arms at 30°, 90°, ..., spins alternating from ccw, each rotor canted by
/// `cant` about its own arm, the sign alternating with the spin (ccw rotors toward −tangent).
fn hexarotor(arm: f64, cant: f64, m: &MotorSpec) -> Result<Vec<Rotor>> {
    neo11::ARM_ANGLES_DEG
        .iter()
        .enumerate()
        .map(|(i, deg)| {
            let th = deg.to_radians();
            let spin = if i % 2 == 0 { Spin::Ccw } else { Spin::Cw };
            let radial = Vector3::new(th.cos(), th.sin(), 0.0);
            let tangent = Vector3::new(-th.sin(), th.cos(), 0.0);
            let axis = Vector3::z() * cant.cos() - tangent * (spin.sign() * cant.sin());
            motor_rotor(&format!("vehicle.rotors[{i}]"), radial * arm, axis, spin, m)
        })
        .collect()
}

fn custom_rotor(i: usize, r: &RotorSpec, m: &MotorSpec) -> Result<Rotor> {
    let field = format!("vehicle.rotors[{i}]");
    let spin = r.spin.ok_or_else(|| Error::field(format!("{field}.spin"), "missing", "\"ccw\" or \"cw\""))?;
    let axis = Vector3::from(r.axis);
    finite(&format!("{field}.axis"), axis.as_slice())?;
    if axis.norm() < 1e-9 {
        return Err(Error::field(format!("{field}.axis"), format!("{:?}", r.axis), "a non-zero vector"));
    }
    motor_rotor(&field, Vector3::from(r.position), axis.normalize(), spin, m)
}

fn motor_rotor(field: &str, position: Vector3<f64>, axis: Vector3<f64>, spin: Spin, m: &MotorSpec) -> Result<Rotor> {
    let need = |v: Option<f64>, name: &str| v.ok_or_else(|| Error::field(format!("{field}.{name}"), "missing", "a value (per rotor or for the whole vehicle)"));
    Ok(Rotor {
        position,
        axis: Unit::new_unchecked(axis),
        spin,
        k_f: need(m.k_f, "k_f")?,
        k_m: need(m.k_m, "k_m")?,
        w_min: m.w_min.unwrap_or(0.0),
        w_max: need(m.w_max, "w_max")?,
        tau_up: m.tau_up.unwrap_or(0.0),
        tau_down: m.tau_down.unwrap_or(0.0),
        drag: m.drag.unwrap_or(0.0),
    })
}
