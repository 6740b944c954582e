//! The `[path]` table of a scenario and the paths built from it.

use super::{shapes, AttitudeSpec, Circle, Lemniscate, Path, Segment, Shape, Spiral, Spline};
use crate::error::{Error, Result};
use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

/// A path as written in TOML (the `[path]` table of a scenario). Each shape takes its own keys;
/// a key that the shape does not use is an error.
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
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
#[schemars(transform = per_shape)]
pub struct PathSpec {
    /// The geometry; each takes the keys listed under it.
    pub shape: String,
    /// Nominal flight time along the path (segment and spline: implied by speed or waypoints).
    #[schemars(extend("unit" = "s", "exclusiveMinimum" = 0.0))]
    pub duration: Option<f64>,
    /// Spiral (33): initial radius r.
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub r: Option<f64>,
    /// Spiral (33): growth rate κ of the radius, r (1 + κ s).
    #[schemars(extend("unit" = "1/s"))]
    pub kappa: Option<f64>,
    /// Angular rate ζ (negative: clockwise seen from above).
    #[schemars(extend("unit" = "rad/s"))]
    pub zeta: Option<f64>,
    /// Spiral (33): angle θ_in at s = 0.
    #[schemars(extend("unit" = "deg"))]
    pub theta_in_deg: Option<f64>,
    /// Centre of the spiral, circle, helix or lemniscate (default: the origin); each coordinate
    /// within ±1e6 m, as every point of the path.
    #[schemars(extend("unit" = "m"))]
    pub center: Option<[f64; 3]>,
    /// Circle and helix radius.
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub radius: Option<f64>,
    /// Circle and helix: angle at s = 0.
    #[schemars(extend("unit" = "deg"))]
    pub phase_deg: Option<f64>,
    /// Helix: vertical speed.
    #[schemars(extend("unit" = "m/s"))]
    pub climb: Option<f64>,
    /// Lemniscate of Gerono a [sin ζs, sin ζs cos ζs]: half width along x.
    #[schemars(extend("unit" = "m", "exclusiveMinimum" = 0.0))]
    pub a: Option<f64>,
    /// Segment: first point (each coordinate within ±1e6 m).
    #[schemars(extend("unit" = "m"))]
    pub start: Option<[f64; 3]>,
    /// Segment: last point (each coordinate within ±1e6 m).
    #[schemars(extend("unit" = "m"))]
    pub end: Option<[f64; 3]>,
    /// Segment: constant speed.
    #[schemars(extend("unit" = "m/s", "exclusiveMinimum" = 0.0))]
    pub speed: Option<f64>,
    /// Spline: rows [t, x, y, z] or [t, x, y, z, yaw_deg], times increasing (a C² cubic
    /// through them, natural ends). In a scenario file, `waypoints = "file.csv"` reads them
    /// from a CSV file next to it.
    #[schemars(extend("unit" = "[s, m, m, m, deg]"))]
    pub waypoints: Option<Vec<Vec<f64>>>,
    /// `[path.attitude]`: roll, pitch and yaw along the path.
    #[serde(default)]
    pub attitude: AttitudeSpec,
}

/// Each shape with the keys it takes (all but `center`, `theta_in_deg` and `phase_deg`
/// required), in the order the reference page lists them.
pub const SHAPES: [(&str, &[&str]); 6] = [
    ("spiral", &["r", "kappa", "zeta", "theta_in_deg", "center", "duration"]),
    ("circle", &["radius", "zeta", "phase_deg", "center", "duration"]),
    ("helix", &["radius", "zeta", "phase_deg", "center", "climb", "duration"]),
    ("lemniscate", &["a", "zeta", "center", "duration"]),
    ("segment", &["start", "end", "speed"]),
    ("spline", &["waypoints"]),
];

const OPTIONAL_SHAPE_KEYS: [&str; 3] = ["center", "theta_in_deg", "phase_deg"];

/// The schema of a path: one alternative per shape, each with its own keys and `attitude`.
fn per_shape(schema: &mut schemars::Schema) {
    let properties = schema.get("properties").cloned().unwrap_or_default();
    let one_of: Vec<serde_json::Value> = SHAPES
        .iter()
        .map(|(shape, keys)| {
            let mut props = serde_json::Map::new();
            props.insert("shape".into(), serde_json::json!({"const": shape}));
            for k in keys.iter().chain(&["attitude"]) {
                props.insert(k.to_string(), properties[k].clone());
            }
            let required: Vec<&str> = std::iter::once("shape").chain(keys.iter().copied().filter(|k| !OPTIONAL_SHAPE_KEYS.contains(k))).collect();
            serde_json::json!({"title": shape, "type": "object", "properties": props, "required": required, "additionalProperties": false})
        })
        .collect();
    let description = schema.get("description").cloned();
    *schema = schemars::json_schema!({"oneOf": one_of});
    if let Some(d) = description {
        schema.insert("description".into(), d);
    }
}

/// Paths built last, by their specs: a sweep or a batch of episodes builds the same path for
/// every run, and building it (the R*-tree of its chords, the arc-length table) cost as much as
/// a second of flight. Built paths are immutable and their clones share everything.
static BUILT: crate::recent::Recent<PathSpec, Path, 4> = crate::recent::Recent::new();

impl PathSpec {
    /// Builds the path, naming any missing, extra or invalid field (a spec built before gives
    /// the path built then).
    pub fn build(&self) -> Result<Path> {
        BUILT.get_or_build(self, || self.build_anew())
    }

    fn build_anew(&self) -> Result<Path> {
        let names = SHAPES.map(|(n, _)| n);
        let Some((_, allowed)) = SHAPES.iter().find(|(n, _)| *n == self.shape) else {
            return Err(Error::field("path.shape", &self.shape, format!("one of {}", names.join(", "))));
        };
        let given = [
            ("duration", self.duration.is_some()),
            ("r", self.r.is_some()),
            ("kappa", self.kappa.is_some()),
            ("zeta", self.zeta.is_some()),
            ("theta_in_deg", self.theta_in_deg.is_some()),
            ("center", self.center.is_some()),
            ("radius", self.radius.is_some()),
            ("phase_deg", self.phase_deg.is_some()),
            ("climb", self.climb.is_some()),
            ("a", self.a.is_some()),
            ("start", self.start.is_some()),
            ("end", self.end.is_some()),
            ("speed", self.speed.is_some()),
            ("waypoints", self.waypoints.is_some()),
        ];
        if let Some((key, _)) = given.iter().find(|(k, g)| *g && !allowed.contains(k)) {
            return Err(Error::field(format!("path.{key}"), "given", format!("no `{key}` for shape '{}' (it takes {})", self.shape, allowed.join(", "))));
        }
        let need = |v: Option<f64>, key: &str| v.ok_or_else(|| Error::field(format!("path.{key}"), "missing", format!("a value for shape '{}'", self.shape)));
        let center = self.center.unwrap_or([0.0; 3]);
        let (shape, duration) = match self.shape.as_str() {
            "spiral" => (
                Shape::Spiral(Spiral {
                    r: need(self.r, "r")?,
                    kappa: need(self.kappa, "kappa")?,
                    zeta: need(self.zeta, "zeta")?,
                    theta_in: self.theta_in_deg.unwrap_or(0.0).to_radians(),
                    center,
                }),
                need(self.duration, "duration")?,
            ),
            "circle" | "helix" => (
                Shape::Circle(Circle {
                    radius: need(self.radius, "radius")?,
                    zeta: need(self.zeta, "zeta")?,
                    phase: self.phase_deg.unwrap_or(0.0).to_radians(),
                    center,
                    climb: if self.shape == "helix" { need(self.climb, "climb")? } else { 0.0 },
                }),
                need(self.duration, "duration")?,
            ),
            "lemniscate" => (Shape::Lemniscate(Lemniscate { a: need(self.a, "a")?, zeta: need(self.zeta, "zeta")?, center }), need(self.duration, "duration")?),
            "segment" => {
                let missing = |key: &str| Error::field(format!("path.{key}"), "missing", "a point [x, y, z] in m");
                let g = Segment { start: self.start.ok_or_else(|| missing("start"))?, end: self.end.ok_or_else(|| missing("end"))?, speed: need(self.speed, "speed")? };
                shapes::validate(&Shape::Segment(g.clone()))?;
                let len = (Vector3::from(g.end) - Vector3::from(g.start)).norm();
                let duration = len / g.speed;
                (Shape::Segment(g), duration)
            }
            _ => {
                let rows = self.waypoints.as_ref().ok_or_else(|| Error::field("path.waypoints", "missing", "rows [t, x, y, z] or [t, x, y, z, yaw_deg]"))?;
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
        let has_yaw = matches!(&self.waypoints, Some(r) if r.first().is_some_and(|w| w.len() == 5));
        Path::new(shape, self.attitude.build(has_yaw)?, duration)
    }
}
