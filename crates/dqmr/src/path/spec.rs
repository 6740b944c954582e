//! The `[path]` table of a scenario and the paths built from it.

use super::{shapes, AttitudeSpec, Circle, Lemniscate, Path, Segment, Shape, Spiral, Spline};
use crate::error::{Error, Result};
use nalgebra::Vector3;
use serde::{Deserialize, Deserializer, Serialize};
use std::sync::OnceLock;

/// A path as written in TOML (the `[path]` table of a scenario): a geometry, one of several
/// shapes each with its own keys (a key the shape does not take is an error), and the attitude
/// along it.
///
/// ```toml
/// shape = "spiral"       # spiral | circle | helix | lemniscate | segment | spline
/// r = 1.0                # spiral: r, kappa, zeta, theta_in_deg, center
/// kappa = 0.05
/// zeta = 0.5
/// center = [0.0, 0.0, 1.0]
/// duration = 40.0        # s of nominal flight (segment and spline: implied)
/// [attitude]
/// roll_amp_deg = 5.0
/// roll_freq = 0.8
/// pitch_amp_deg = 5.0
/// pitch_freq = 0.8
/// ```
///
/// circle and helix: radius, zeta, phase_deg, center, climb (helix); lemniscate: a, zeta,
/// center; segment: start, end, speed; spline: waypoints = [[t, x, y, z(, yaw_deg)], ...].
///
/// ```
/// use dqmr::path::{CircleSpec, PathSpec, ShapeSpec};
/// let spec: PathSpec = toml::from_str("shape = \"circle\"\nradius = 2\nzeta = 0.5\nduration = 10").unwrap();
/// assert!(matches!(spec.shape, ShapeSpec::Circle(CircleSpec { radius: 2.0, phase_deg: 0.0, .. })));
/// let err = toml::from_str::<PathSpec>("shape = \"circle\"\nradius = 2\nzeta = 0.5").unwrap_err();
/// assert!(err.to_string().contains("path.duration = missing: expected a value for shape 'circle'"));
/// ```
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PathSpec {
    /// The geometry.
    #[serde(flatten)]
    pub shape: ShapeSpec,
    /// `[path.attitude]`: roll, pitch and yaw along the path.
    pub attitude: AttitudeSpec,
}

/// The geometry of a [`PathSpec`], tagged by its `shape` key.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(tag = "shape", rename_all = "lowercase")]
pub enum ShapeSpec {
    /// The paper's outward spiral, eq. (33).
    Spiral(SpiralSpec),
    /// A horizontal circle.
    Circle(CircleSpec),
    /// A circle climbing at a constant vertical speed.
    Helix(HelixSpec),
    /// The lemniscate of Gerono a [sin ζs, sin ζs cos ζs], a figure eight.
    Lemniscate(LemniscateSpec),
    /// A straight segment at constant speed (its duration is its length over the speed).
    Segment(SegmentSpec),
    /// A C² cubic through timed waypoints, natural ends (its duration is the last time).
    Spline(SplineSpec),
}

/// `shape = "spiral"`: the paper's outward spiral, eq. (33).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SpiralSpec {
    /// Initial radius r.
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub r: f64,
    /// Growth rate κ of the radius, r (1 + κ s).
    #[schemars(extend("unit" = "1/s"))]
    pub kappa: f64,
    /// Angular rate ζ (negative: clockwise seen from above).
    #[schemars(extend("unit" = "rad/s"))]
    pub zeta: f64,
    /// Angle θ_in at s = 0.
    #[serde(default)]
    #[schemars(extend("unit" = "deg"))]
    pub theta_in_deg: f64,
    /// Centre; each coordinate within ±1e6 m, as every point of the path.
    #[serde(default)]
    #[schemars(extend("unit" = "m"))]
    pub center: [f64; 3],
    /// Nominal flight time along the path.
    #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
    pub duration: f64,
}

/// `shape = "circle"`: a horizontal circle.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CircleSpec {
    /// Radius.
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub radius: f64,
    /// Angular rate ζ (negative: clockwise seen from above).
    #[schemars(extend("unit" = "rad/s"))]
    pub zeta: f64,
    /// Angle at s = 0.
    #[serde(default)]
    #[schemars(extend("unit" = "deg"))]
    pub phase_deg: f64,
    /// Centre; each coordinate within ±1e6 m, as every point of the path.
    #[serde(default)]
    #[schemars(extend("unit" = "m"))]
    pub center: [f64; 3],
    /// Nominal flight time along the path.
    #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
    pub duration: f64,
}

/// `shape = "helix"`: a circle climbing at a constant vertical speed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct HelixSpec {
    /// Radius.
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub radius: f64,
    /// Angular rate ζ (negative: clockwise seen from above).
    #[schemars(extend("unit" = "rad/s"))]
    pub zeta: f64,
    /// Angle at s = 0.
    #[serde(default)]
    #[schemars(extend("unit" = "deg"))]
    pub phase_deg: f64,
    /// Centre of the first turn; each coordinate within ±1e6 m, as every point of the path.
    #[serde(default)]
    #[schemars(extend("unit" = "m"))]
    pub center: [f64; 3],
    /// Vertical speed.
    #[schemars(extend("unit" = "m/s"))]
    pub climb: f64,
    /// Nominal flight time along the path.
    #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
    pub duration: f64,
}

/// `shape = "lemniscate"`: the lemniscate of Gerono a [sin ζs, sin ζs cos ζs], a figure eight.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LemniscateSpec {
    /// Half width along x.
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub a: f64,
    /// Angular rate ζ.
    #[schemars(extend("unit" = "rad/s"))]
    pub zeta: f64,
    /// Centre (the crossing); each coordinate within ±1e6 m, as every point of the path.
    #[serde(default)]
    #[schemars(extend("unit" = "m"))]
    pub center: [f64; 3],
    /// Nominal flight time along the path.
    #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
    pub duration: f64,
}

/// `shape = "segment"`: a straight segment at constant speed (its duration is its length over the speed).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SegmentSpec {
    /// First point (each coordinate within ±1e6 m).
    #[schemars(extend("unit" = "m"))]
    pub start: [f64; 3],
    /// Last point (each coordinate within ±1e6 m).
    #[schemars(extend("unit" = "m"))]
    pub end: [f64; 3],
    /// Constant speed.
    #[schemars(extend("unit" = "m/s", "exclusiveMinimum" = 0.0))]
    pub speed: f64,
}

/// `shape = "spline"`: a C² cubic through timed waypoints, natural ends (its duration is the last time).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SplineSpec {
    /// Rows [t, x, y, z] or [t, x, y, z, yaw_deg], times increasing. In a scenario file,
    /// `waypoints = "file.csv"` reads them from a CSV file next to it.
    #[schemars(extend("unit" = "[s, m, m, m, deg]"))]
    pub waypoints: Vec<Vec<f64>>,
}

/// A shape's name, its keys and those of them it needs.
type ShapeKeys = (String, Vec<String>, Vec<String>);

/// Each shape's keys in the order the schema lists them, and which of them must be given: read
/// from [`ShapeSpec`]'s schema, so that the messages below name what serde reads.
fn shape_keys() -> &'static [ShapeKeys] {
    static KEYS: OnceLock<Vec<ShapeKeys>> = OnceLock::new();
    KEYS.get_or_init(|| {
        let schema = serde_json::to_value(schemars::schema_for!(ShapeSpec)).expect("a schema is JSON");
        let names = |v: &serde_json::Value| -> Vec<String> {
            match v {
                serde_json::Value::Object(m) => m.keys().filter(|k| *k != "shape").cloned().collect(),
                serde_json::Value::Array(a) => a.iter().filter_map(|k| k.as_str()).filter(|k| *k != "shape").map(String::from).collect(),
                _ => Vec::new(),
            }
        };
        schema["oneOf"]
            .as_array()
            .expect("ShapeSpec is one of several shapes")
            .iter()
            .map(|alt| (alt["properties"]["shape"]["const"].as_str().expect("tagged by shape").to_string(), names(&alt["properties"]), names(&alt["required"])))
            .collect()
    })
}

impl ShapeSpec {
    /// The shape from its TOML table, naming a missing or unknown shape, a key the shape does
    /// not take and a key it needs.
    fn from_table(table: toml::Table) -> Result<Self> {
        let known = shape_keys();
        let one_of = || format!("one of {}", known.iter().map(|(n, ..)| n.as_str()).collect::<Vec<_>>().join(", "));
        let shape = match table.get("shape") {
            None => return Err(Error::field("path.shape", "missing", one_of())),
            Some(toml::Value::String(s)) => s.clone(),
            Some(v) => return Err(Error::field("path.shape", v, one_of())),
        };
        let Some((_, keys, required)) = known.iter().find(|(n, ..)| *n == shape) else {
            return Err(Error::field("path.shape", &shape, one_of()));
        };
        if let Some(key) = table.keys().find(|k| *k != "shape" && !keys.contains(k)) {
            return Err(Error::field(format!("path.{key}"), "given", format!("no `{key}` for shape '{shape}' (it takes {})", keys.join(", "))));
        }
        if let Some(key) = required.iter().find(|k| !table.contains_key(*k)) {
            let what = match key.as_str() {
                "start" | "end" => "a point [x, y, z] in m",
                "waypoints" => "rows [t, x, y, z] or [t, x, y, z, yaw_deg]",
                _ => "a value",
            };
            return Err(Error::field(format!("path.{key}"), "missing", format!("{what} for shape '{shape}'")));
        }
        let mut rest = table;
        rest.remove("shape");
        Ok(match shape.as_str() {
            "spiral" => ShapeSpec::Spiral(body(rest, "path")?),
            "circle" => ShapeSpec::Circle(body(rest, "path")?),
            "helix" => ShapeSpec::Helix(body(rest, "path")?),
            "lemniscate" => ShapeSpec::Lemniscate(body(rest, "path")?),
            "segment" => ShapeSpec::Segment(body(rest, "path")?),
            _ => ShapeSpec::Spline(body(rest, "path")?),
        })
    }
}

/// The table `field` read as `T`, a type error naming its key (`path.kappa: invalid type ...`):
/// each shape is read as its own struct, since through the tagged enum toml would not name it.
fn body<T: serde::de::DeserializeOwned>(keys: toml::Table, field: &str) -> Result<T> {
    toml::Value::Table(keys).try_into().map_err(|e: toml::de::Error| {
        let text = e.to_string();
        let key = text.trim_end().rsplit_once("\nin `").map(|(_, k)| k.trim_end_matches('`'));
        Error::Parse(match key {
            Some(k) => format!("{field}.{k}: {}", e.message()),
            None => format!("{field}: {}", e.message()),
        })
    })
}

impl PathSpec {
    /// The spec from its TOML table, with the errors of [`ShapeSpec`]'s checks as they are
    /// (through serde they would come back as text).
    pub fn from_table(mut table: toml::Table) -> Result<Self> {
        let attitude = match table.remove("attitude") {
            None => AttitudeSpec::default(),
            Some(toml::Value::Table(t)) => body::<AttitudeSpec>(t, "path.attitude")?,
            Some(v) => return Err(Error::field("path.attitude", v, "a table [path.attitude]")),
        };
        Ok(PathSpec { shape: ShapeSpec::from_table(table)?, attitude })
    }
}

impl<'de> Deserialize<'de> for PathSpec {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> std::result::Result<Self, D::Error> {
        PathSpec::from_table(toml::Table::deserialize(deserializer)?).map_err(serde::de::Error::custom)
    }
}

/// The schema of a path: one alternative per shape, each with its own keys and `attitude`.
impl schemars::JsonSchema for PathSpec {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "PathSpec".into()
    }

    fn json_schema(generator: &mut schemars::SchemaGenerator) -> schemars::Schema {
        let mut attitude = serde_json::to_value(generator.subschema_for::<AttitudeSpec>()).expect("a schema is JSON");
        attitude["description"] = "`[path.attitude]`: roll, pitch and yaw along the path.".into();
        let mut schema = serde_json::to_value(ShapeSpec::json_schema(generator)).expect("a schema is JSON");
        for alt in schema["oneOf"].as_array_mut().expect("ShapeSpec is one of several shapes") {
            alt["title"] = alt["properties"]["shape"]["const"].clone();
            alt["properties"]["attitude"] = attitude.clone();
        }
        schema["description"] = "A path: its `shape`, the keys that shape takes (one alternative each below), and `[path.attitude]`.".into();
        schema.try_into().expect("an object is a schema")
    }
}

/// Paths built last, by their specs: a sweep or a batch of episodes builds the same path for
/// every run, and building it (the R*-tree of its chords, the arc-length table) cost as much as
/// a second of flight. Built paths are immutable and their clones share everything.
static BUILT: crate::recent::Recent<PathSpec, Path, 4> = crate::recent::Recent::new();

impl PathSpec {
    /// Builds the path, naming any invalid field (a spec built before gives the path built then).
    pub fn build(&self) -> Result<Path> {
        BUILT.get_or_build(self, || self.build_anew())
    }

    fn build_anew(&self) -> Result<Path> {
        let (shape, duration) = match &self.shape {
            &ShapeSpec::Spiral(SpiralSpec { r, kappa, zeta, theta_in_deg, center, duration }) => {
                (Shape::Spiral(Spiral { r, kappa, zeta, theta_in: theta_in_deg.to_radians(), center }), duration)
            }
            &ShapeSpec::Circle(CircleSpec { radius, zeta, phase_deg, center, duration }) => {
                (Shape::Circle(Circle { radius, zeta, phase: phase_deg.to_radians(), center, climb: 0.0 }), duration)
            }
            &ShapeSpec::Helix(HelixSpec { radius, zeta, phase_deg, center, climb, duration }) => {
                (Shape::Circle(Circle { radius, zeta, phase: phase_deg.to_radians(), center, climb }), duration)
            }
            &ShapeSpec::Lemniscate(LemniscateSpec { a, zeta, center, duration }) => (Shape::Lemniscate(Lemniscate { a, zeta, center }), duration),
            &ShapeSpec::Segment(SegmentSpec { start, end, speed }) => {
                let g = Segment { start, end, speed };
                shapes::validate(&Shape::Segment(g.clone()))?;
                let duration = (Vector3::from(end) - Vector3::from(start)).norm() / speed;
                (Shape::Segment(g), duration)
            }
            ShapeSpec::Spline(SplineSpec { waypoints: rows }) => {
                let width = rows.first().map_or(4, Vec::len);
                if let Some(i) = rows.iter().position(|r| r.len() != width || !(width == 4 || width == 5)) {
                    return Err(Error::field(format!("path.waypoints[{i}]"), format!("{:?}", rows[i]), "all rows [t, x, y, z] or all [t, x, y, z, yaw_deg]"));
                }
                let times: Vec<f64> = rows.iter().map(|r| r[0]).collect();
                let points: Vec<[f64; 3]> = rows.iter().map(|r| [r[1], r[2], r[3]]).collect();
                let yaw: Option<Vec<f64>> = (width == 5).then(|| rows.iter().map(|r| r[4].to_radians()).collect());
                let sp = Spline::new(&times, &points, yaw.as_deref())?;
                let duration = sp.duration();
                (Shape::Spline(sp), duration)
            }
        };
        let has_yaw = matches!(&self.shape, ShapeSpec::Spline(SplineSpec { waypoints }) if waypoints.first().is_some_and(|w| w.len() == 5));
        Path::new(shape, self.attitude.build(has_yaw)?, duration)
    }
}
