//! The generator's configuration: every randomised range is a field here, with defaults.
//!
//! Ranges are written `[min, max]` in TOML and sampled uniformly. Unknown keys are rejected and
//! [`PlantConfig::validate`] names the first offending field, so a typo never silently falls
//! back to a default. The README's "Generator defaults" table lists where each default comes from.

use serde::{Deserialize, Serialize};

/// A closed real interval `[min, max]`, sampled uniformly. In files it is `[min, max]`, or a
/// single number for a fixed value (handy as a sweep axis: `"plant.stem.height" = [0.8, 1.2]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Span(pub f64, pub f64);

impl<'de> Deserialize<'de> for Span {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let (a, b) = d.deserialize_any(PairVisitor::<f64>(std::marker::PhantomData))?;
        Ok(Span(a, b))
    }
}

impl<'de> Deserialize<'de> for CountSpan {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        let (a, b) = d.deserialize_any(PairVisitor::<u32>(std::marker::PhantomData))?;
        Ok(CountSpan(a, b))
    }
}

/// Conversion of a file number into a span bound.
trait Bound: Sized + Copy {
    const WHAT: &'static str;
    fn from_f64(x: f64) -> Option<Self>;
    fn from_i64(x: i64) -> Option<Self>;
}

impl Bound for f64 {
    const WHAT: &'static str = "a number or [min, max]";
    fn from_f64(x: f64) -> Option<Self> {
        Some(x)
    }
    fn from_i64(x: i64) -> Option<Self> {
        Some(x as f64)
    }
}

impl Bound for u32 {
    const WHAT: &'static str = "a non-negative integer or [min, max] of them";
    fn from_f64(_: f64) -> Option<Self> {
        None
    }
    fn from_i64(x: i64) -> Option<Self> {
        u32::try_from(x).ok()
    }
}

struct PairVisitor<T>(std::marker::PhantomData<T>);

impl<'de, T: Bound + Deserialize<'de>> serde::de::Visitor<'de> for PairVisitor<T> {
    type Value = (T, T);
    fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(T::WHAT)
    }
    fn visit_f64<E: serde::de::Error>(self, x: f64) -> Result<Self::Value, E> {
        T::from_f64(x).map(|v| (v, v)).ok_or_else(|| E::invalid_type(serde::de::Unexpected::Float(x), &self))
    }
    fn visit_i64<E: serde::de::Error>(self, x: i64) -> Result<Self::Value, E> {
        T::from_i64(x).map(|v| (v, v)).ok_or_else(|| E::invalid_value(serde::de::Unexpected::Signed(x), &self))
    }
    fn visit_u64<E: serde::de::Error>(self, x: u64) -> Result<Self::Value, E> {
        let v = i64::try_from(x).map_err(|_| E::invalid_value(serde::de::Unexpected::Unsigned(x), &self))?;
        self.visit_i64(v)
    }
    fn visit_seq<A: serde::de::SeqAccess<'de>>(self, mut seq: A) -> Result<Self::Value, A::Error> {
        use serde::de::Error;
        let a: T = seq.next_element()?.ok_or_else(|| A::Error::invalid_length(0, &self))?;
        let b: T = seq.next_element()?.ok_or_else(|| A::Error::invalid_length(1, &self))?;
        if seq.next_element::<T>()?.is_some() {
            return Err(A::Error::invalid_length(3, &self));
        }
        Ok((a, b))
    }
}

impl Span {
    /// Lower bound.
    pub fn min(&self) -> f64 {
        self.0
    }
    /// Upper bound.
    pub fn max(&self) -> f64 {
        self.1
    }
    /// Whether `x` lies in the interval (with a relative tolerance for float round-off).
    pub fn contains(&self, x: f64) -> bool {
        let tol = 1e-5 * self.1.abs().max(1e-3);
        x >= self.0 - tol && x <= self.1 + tol
    }
}

/// A closed integer interval `[min, max]`, sampled uniformly (a single integer = fixed).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct CountSpan(pub u32, pub u32);

impl CountSpan {
    /// Lower bound.
    pub fn min(&self) -> u32 {
        self.0
    }
    /// Upper bound.
    pub fn max(&self) -> u32 {
        self.1
    }
}

/// Layout of the greenhouse strip.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RowConfig {
    /// Number of parallel rows.
    pub rows: CountSpan,
    /// Plants per row (one stem each unless `stem.training` gives plants several).
    pub stems_per_row: CountSpan,
    /// Distance between neighbouring plants of a row, metres (unless `plant_density` is set).
    pub stem_spacing: Span,
    /// Distance between rows, metres.
    pub row_spacing: Span,
    /// Uniform jitter added to each stem's base position in x and y, metres (±).
    pub position_jitter: f64,
    /// Double rows: rows come in pairs `row_spacing` apart with a path of this width (sampled
    /// once per scene) between pairs, and half a path beyond the outer rows (counted in the
    /// footprint). Absent: evenly spaced rows, whose footprint extends half the mean row spacing
    /// beyond the outer rows.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub path_width: Option<Span>,
    /// Plants per m² of footprint (sampled once per scene). When set, the plant spacing along
    /// every row is `rows / (density · strip width)` (strip width: all row gaps plus the outer
    /// margin), replacing `stem_spacing`. Absent: `stem_spacing` is sampled per gap.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub plant_density: Option<Span>,
    /// Staggered planting: every second row (rows 1, 3, …) starts this fraction of its plant
    /// spacing further along x, so the plants of a double row zigzag. Absent: rows start level.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub stagger: Option<f64>,
}

impl Default for RowConfig {
    fn default() -> Self {
        Self {
            rows: CountSpan(1, 2),
            stems_per_row: CountSpan(3, 6),
            stem_spacing: Span(0.25, 0.40),
            row_spacing: Span(0.45, 0.60),
            position_jitter: 0.02,
            path_width: None,
            plant_density: None,
            stagger: None,
        }
    }
}

/// Stems: tapered, slightly curved tubes with nodes along them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct StemConfig {
    /// Height of the stem tip above the ground, metres.
    pub height: Span,
    /// Radius at the base, metres.
    pub base_radius: Span,
    /// Radius at the tip, metres.
    pub tip_radius: Span,
    /// Distance between successive nodes along the stem, metres.
    pub internode: Span,
    /// Height of the lowest node, metres.
    pub first_node_height: Span,
    /// Largest lateral deviation of the stem axis from vertical, as a fraction of its height.
    pub curvature: Span,
    /// Phyllotactic angle between successive nodes, degrees.
    pub divergence_deg: Span,
    /// Multi-stem plants trained in a V from a common base. Absent: one upright stem per plant.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub training: Option<TrainingConfig>,
}

/// Multi-stem training (`[plant.stem.training]`): every plant grows several stems from one base,
/// each leaning away from vertical and fanned out, so that the two stems of a plant form a V
/// across the row (3 stems: a V plus one along the row).
///
/// Stem `k` of `n` leans toward azimuth `centre + fan_deg · (k/(n − 1) − ½)` plus a uniform
/// jitter, where `centre` is along the row, +x and −x from plant to plant (one stem: `centre`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrainingConfig {
    /// Stems per plant.
    pub stems_per_plant: CountSpan,
    /// Lean of each stem from vertical, degrees.
    pub lean_deg: Span,
    /// Azimuth between the first and the last stem of a plant, degrees.
    pub fan_deg: f64,
    /// Uniform jitter of each stem's lean azimuth, degrees (±).
    pub azimuth_jitter_deg: f64,
}

impl Default for TrainingConfig {
    fn default() -> Self {
        Self { stems_per_plant: CountSpan(2, 3), lean_deg: Span(8.0, 18.0), fan_deg: 180.0, azimuth_jitter_deg: 15.0 }
    }
}

impl Default for StemConfig {
    fn default() -> Self {
        Self {
            height: Span(0.6, 1.4),
            base_radius: Span(0.006, 0.010),
            tip_radius: Span(0.0025, 0.004),
            internode: Span(0.05, 0.09),
            first_node_height: Span(0.12, 0.22),
            curvature: Span(0.0, 0.06),
            divergence_deg: Span(120.0, 160.0),
            training: None,
        }
    }
}

/// Leaves: a short petiole and an ovate or lanceolate blade.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LeafConfig {
    /// Leaves per node.
    pub per_node: CountSpan,
    /// Blade length along the midrib, metres.
    pub blade_length: Span,
    /// Blade width over length for ovate blades.
    pub ovate_width_ratio: Span,
    /// Blade width over length for lanceolate blades.
    pub lanceolate_width_ratio: Span,
    /// Probability that a blade is lanceolate rather than ovate.
    pub lanceolate_probability: f64,
    /// Petiole length, metres.
    pub petiole_length: Span,
    /// Petiole radius, metres.
    pub petiole_radius: Span,
    /// Angle of the petiole above the horizontal, degrees.
    pub elevation_deg: Span,
    /// Total downward bend of the midrib from base to tip, degrees.
    pub midrib_curvature_deg: Span,
    /// Extra downward rotation of the whole blade at its base, degrees.
    pub droop_deg: Span,
    /// Twist of the blade about its midrib from base to tip, degrees (signed).
    pub twist_deg: Span,
    /// Upward curl of the blade margins, as a fraction of the half-width.
    pub cupping: Span,
    /// Random deviation of a leaf's azimuth from its node's phyllotactic azimuth, degrees (±).
    pub azimuth_jitter_deg: f64,
    /// The leaves kept on each node's side shoot after pruning. Absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub side_shoot: Option<SideShootConfig>,
}

/// Side-shoot leaves (`[plant.leaf.side_shoot]`): a pruned crop keeps the first leaf (or two) of
/// the side shoot at every node, beside the node's own leaf. Each is a leaf whose petiole carries
/// the shoot stub, turned away from the node's leaf.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SideShootConfig {
    /// Side-shoot leaves per node.
    pub leaves: CountSpan,
    /// Azimuth of a side-shoot leaf from its node's first leaf, degrees; the first side-shoot
    /// leaf turns to a random side, a second one to the other side.
    pub azimuth_offset_deg: Span,
    /// Length of the pruned shoot stub, added to the leaf's petiole, metres.
    pub stub_length: Span,
}

impl Default for SideShootConfig {
    fn default() -> Self {
        Self { leaves: CountSpan(1, 2), azimuth_offset_deg: Span(50.0, 110.0), stub_length: Span(0.01, 0.04) }
    }
}

impl Default for LeafConfig {
    fn default() -> Self {
        Self {
            per_node: CountSpan(1, 2),
            blade_length: Span(0.06, 0.18),
            ovate_width_ratio: Span(0.40, 0.60),
            lanceolate_width_ratio: Span(0.22, 0.35),
            lanceolate_probability: 0.3,
            petiole_length: Span(0.02, 0.05),
            petiole_radius: Span(0.0012, 0.002),
            elevation_deg: Span(15.0, 55.0),
            midrib_curvature_deg: Span(10.0, 50.0),
            droop_deg: Span(0.0, 35.0),
            twist_deg: Span(-25.0, 25.0),
            cupping: Span(0.0, 0.3),
            azimuth_jitter_deg: 25.0,
            side_shoot: None,
        }
    }
}

/// Peduncles and the fruits hanging from them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FruitConfig {
    /// Probability that a node in the fruiting zone carries a peduncle with a fruit.
    pub probability_per_node: f64,
    /// Fruiting zone as fractions of the stem height `[low, high]`.
    pub zone: Span,
    /// Fruits per stem at most.
    pub max_per_stem: u32,
    /// Probability that a fruit is the elongated variant.
    pub elongated_probability: f64,
    /// Height of a blocky (bell) fruit, metres.
    pub height: Span,
    /// Width (largest diameter) of a blocky fruit, metres.
    pub width: Span,
    /// Height of an elongated fruit, metres.
    pub elongated_height: Span,
    /// Width of an elongated fruit, metres.
    pub elongated_width: Span,
    /// Number of lobes of a fruit.
    pub lobes: CountSpan,
    /// Relative radial depth of the lobes.
    pub lobe_depth: Span,
    /// Tilt of the fruit axis from the vertical, degrees.
    pub tilt_deg: Span,
    /// Peduncle length along its curve, metres.
    pub peduncle_length: Span,
    /// Peduncle radius, metres.
    pub peduncle_radius: Span,
}

impl Default for FruitConfig {
    fn default() -> Self {
        Self {
            probability_per_node: 0.45,
            zone: Span(0.15, 0.75),
            max_per_stem: 4,
            elongated_probability: 0.2,
            height: Span(0.06, 0.11),
            width: Span(0.05, 0.09),
            elongated_height: Span(0.10, 0.16),
            elongated_width: Span(0.035, 0.055),
            lobes: CountSpan(3, 4),
            lobe_depth: Span(0.03, 0.10),
            tilt_deg: Span(0.0, 20.0),
            peduncle_length: Span(0.03, 0.06),
            peduncle_radius: Span(0.003, 0.005),
        }
    }
}

/// Collision checking of organ placements.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlacementConfig {
    /// Attempts per organ (the first included) before it is dropped.
    pub max_attempts: u32,
}

impl Default for PlacementConfig {
    fn default() -> Self {
        Self { max_attempts: 8 }
    }
}

/// All parameters of the procedural pepper-row generator.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlantConfig {
    /// Strip layout.
    pub row: RowConfig,
    /// Stems.
    pub stem: StemConfig,
    /// Leaves.
    pub leaf: LeafConfig,
    /// Peduncles and fruits.
    pub fruit: FruitConfig,
    /// Collision checks.
    pub placement: PlacementConfig,
}

impl PlantConfig {
    /// The `greenhouse` preset: a section of a commercial, V-trained sweet-pepper crop. Every
    /// range with its source; `choice` marks a value nobody measured for us, picked to look like
    /// such a crop and to meet the canopy targets of docs/design.md ("Canopies") (tuned on dataset
    /// seed 7, reported on another):
    ///
    /// * One double row (2 rows), the rows of the pair `row_spacing` 0.45–0.55 m apart, a path of
    ///   `path_width` 0.55–0.70 m to the next pair (choice; a glasshouse pepper density trial
    ///   used 0.80 m between single rows: Turkish J. Agric. For. 27(1), article 5), the second
    ///   row staggered by half a plant spacing (`stagger` 0.5, choice).
    /// * `plant_density` 3.0–3.8 plants/m² (the two upper densities, 3.0 and 3.8 plants/m², of
    ///   the V-trellised crop in Jovicich, Cantliffe & Stoffella, "Fruit yield and quality of
    ///   greenhouse-grown bell pepper as influenced by density, container, and trellis
    ///   system"); 3 plants per row (choice: the scene's length).
    /// * `stem.training`: 2–3 stems per plant from one base (the two-stem V-system of Jovicich
    ///   et al.; one to four shoots per plant in the Turkish trial), leaning 8–18° from vertical
    ///   in a V across the row (choice), so 6–11 stems/m² (a Belgian bell-pepper crop ran
    ///   7.1 stems/m²: "The effect of low-haze diffuse glass on greenhouse tomato and bell pepper
    ///   production and light distribution properties").
    /// * Stems 1.0–1.4 m (choice: the working section of a crop that grows 3–4 m in a season),
    ///   base radius 8–12 mm, internodes 0.05–0.08 m, curvature ≤ 3 % (choice).
    /// * One leaf per node plus 1–2 side-shoot leaves kept after pruning (`leaf.side_shoot`), so
    ///   2–3 leaves per node (choice, after the usual pruning of side shoots above their first
    ///   leaf); stub 0.01–0.04 m (choice).
    /// * Ovate blades only, 0.12–0.22 m long, width 0.45–0.60 of the length (choice: mature
    ///   bell-pepper leaves are ovate, 5–15 cm, larger on big-fruited plants; greenhouse leaves
    ///   sit at the large end), petioles 0.04–0.08 m (choice; petioles reach 10 cm), held a
    ///   little flatter than the default's (petiole 5–45° above horizontal, midrib bend 10–40°,
    ///   droop 0–25°, choice).
    /// * Fruits at nodes between 25 % and 85 % of the stem height (the harvest zone, choice),
    ///   with probability 0.25 per node, at most 3 per stem (choice; fewer fruits also keep the
    ///   labelling cost down).
    pub fn greenhouse() -> Self {
        let d = Self::default();
        Self {
            row: RowConfig {
                rows: CountSpan(2, 2),
                stems_per_row: CountSpan(3, 3),
                row_spacing: Span(0.45, 0.55),
                path_width: Some(Span(0.55, 0.70)),
                plant_density: Some(Span(3.0, 3.8)),
                stagger: Some(0.5),
                ..d.row
            },
            stem: StemConfig {
                height: Span(1.0, 1.4),
                base_radius: Span(0.008, 0.012),
                tip_radius: Span(0.003, 0.005),
                internode: Span(0.05, 0.08),
                first_node_height: Span(0.15, 0.25),
                curvature: Span(0.0, 0.03),
                training: Some(TrainingConfig::default()),
                ..d.stem
            },
            leaf: LeafConfig {
                per_node: CountSpan(1, 1),
                blade_length: Span(0.12, 0.22),
                ovate_width_ratio: Span(0.45, 0.60),
                lanceolate_probability: 0.0,
                petiole_length: Span(0.04, 0.08),
                elevation_deg: Span(5.0, 45.0),
                midrib_curvature_deg: Span(10.0, 40.0),
                droop_deg: Span(0.0, 25.0),
                side_shoot: Some(SideShootConfig::default()),
                ..d.leaf
            },
            fruit: FruitConfig { probability_per_node: 0.25, zone: Span(0.25, 0.85), max_per_stem: 3, ..d.fruit },
            placement: d.placement,
        }
    }
}

/// Collects range checks and reports the first failure with its dotted field path.
struct Check<'a> {
    prefix: &'a str,
    error: Option<String>,
}

impl Check<'_> {
    fn fail(&mut self, field: &str, msg: String) {
        if self.error.is_none() {
            self.error = Some(format!("field `{}.{field}`: {msg}", self.prefix));
        }
    }
    fn scalar(&mut self, field: &str, x: f64, lo: f64, hi: f64) {
        if !x.is_finite() {
            self.fail(field, format!("{x} is not a finite number"));
        } else if x < lo || x > hi {
            self.fail(field, format!("{x} is outside the allowed [{lo}, {hi}]"));
        }
    }
    fn span(&mut self, field: &str, s: Span, lo: f64, hi: f64) {
        self.scalar(field, s.0, lo, hi);
        self.scalar(field, s.1, lo, hi);
        if s.0.is_finite() && s.1.is_finite() && s.0 > s.1 {
            self.fail(field, format!("min {} > max {}", s.0, s.1));
        }
    }
    fn positive_span(&mut self, field: &str, s: Span, hi: f64) {
        self.span(field, s, 0.0, hi);
        if s.0 == 0.0 {
            self.fail(field, "min must be > 0".into());
        }
    }
    fn count(&mut self, field: &str, s: CountSpan, lo: u32, hi: u32) {
        if s.0 > s.1 {
            self.fail(field, format!("min {} > max {}", s.0, s.1));
        } else if s.0 < lo || s.1 > hi {
            self.fail(field, format!("[{}, {}] is outside the allowed [{lo}, {hi}]", s.0, s.1));
        }
    }
}

impl PlantConfig {
    /// Checks every field; the error names the first bad field as `plant.section.field`.
    pub fn validate(&self) -> Result<(), String> {
        let mut c = Check { prefix: "plant.row", error: None };
        let r = &self.row;
        c.count("rows", r.rows, 1, 8);
        c.count("stems_per_row", r.stems_per_row, 1, 32);
        c.positive_span("stem_spacing", r.stem_spacing, 5.0);
        c.positive_span("row_spacing", r.row_spacing, 5.0);
        c.scalar("position_jitter", r.position_jitter, 0.0, 1.0);
        if let Some(p) = r.path_width {
            c.positive_span("path_width", p, 10.0);
        }
        if let Some(d) = r.plant_density {
            c.positive_span("plant_density", d, 100.0);
        }
        if let Some(f) = r.stagger {
            c.scalar("stagger", f, 0.0, 1.0);
        }
        let mut err = c.error.take();

        let mut c = Check { prefix: "plant.stem", error: None };
        let s = &self.stem;
        c.positive_span("height", s.height, 5.0);
        c.positive_span("base_radius", s.base_radius, 0.1);
        c.positive_span("tip_radius", s.tip_radius, 0.1);
        c.positive_span("internode", s.internode, 1.0);
        c.span("first_node_height", s.first_node_height, 0.0, 5.0);
        c.span("curvature", s.curvature, 0.0, 0.5);
        c.span("divergence_deg", s.divergence_deg, 0.0, 360.0);
        err = err.or(c.error.take());
        if let Some(t) = &s.training {
            let mut c = Check { prefix: "plant.stem.training", error: None };
            c.count("stems_per_plant", t.stems_per_plant, 1, 6);
            c.span("lean_deg", t.lean_deg, 0.0, 45.0);
            c.scalar("fan_deg", t.fan_deg, 0.0, 360.0);
            c.scalar("azimuth_jitter_deg", t.azimuth_jitter_deg, 0.0, 180.0);
            err = err.or(c.error.take());
        }

        let mut c = Check { prefix: "plant.leaf", error: None };
        let l = &self.leaf;
        c.count("per_node", l.per_node, 0, 4);
        c.positive_span("blade_length", l.blade_length, 1.0);
        c.positive_span("ovate_width_ratio", l.ovate_width_ratio, 2.0);
        c.positive_span("lanceolate_width_ratio", l.lanceolate_width_ratio, 2.0);
        c.scalar("lanceolate_probability", l.lanceolate_probability, 0.0, 1.0);
        c.positive_span("petiole_length", l.petiole_length, 0.5);
        c.positive_span("petiole_radius", l.petiole_radius, 0.02);
        c.span("elevation_deg", l.elevation_deg, -90.0, 90.0);
        c.span("midrib_curvature_deg", l.midrib_curvature_deg, 0.0, 180.0);
        c.span("droop_deg", l.droop_deg, 0.0, 90.0);
        c.span("twist_deg", l.twist_deg, -180.0, 180.0);
        c.span("cupping", l.cupping, 0.0, 1.0);
        c.scalar("azimuth_jitter_deg", l.azimuth_jitter_deg, 0.0, 180.0);
        err = err.or(c.error.take());
        if let Some(side) = &l.side_shoot {
            let mut c = Check { prefix: "plant.leaf.side_shoot", error: None };
            c.count("leaves", side.leaves, 0, 3);
            c.span("azimuth_offset_deg", side.azimuth_offset_deg, 0.0, 180.0);
            c.span("stub_length", side.stub_length, 0.0, 0.5);
            err = err.or(c.error.take());
        }

        let mut c = Check { prefix: "plant.fruit", error: None };
        let f = &self.fruit;
        c.scalar("probability_per_node", f.probability_per_node, 0.0, 1.0);
        c.span("zone", f.zone, 0.0, 1.0);
        c.scalar("max_per_stem", f.max_per_stem as f64, 0.0, 64.0);
        c.scalar("elongated_probability", f.elongated_probability, 0.0, 1.0);
        c.positive_span("height", f.height, 0.5);
        c.positive_span("width", f.width, 0.5);
        c.positive_span("elongated_height", f.elongated_height, 0.5);
        c.positive_span("elongated_width", f.elongated_width, 0.5);
        c.count("lobes", f.lobes, 2, 8);
        c.span("lobe_depth", f.lobe_depth, 0.0, 0.5);
        c.span("tilt_deg", f.tilt_deg, 0.0, 90.0);
        c.positive_span("peduncle_length", f.peduncle_length, 0.5);
        c.positive_span("peduncle_radius", f.peduncle_radius, 0.05);
        err = err.or(c.error.take());

        let mut c = Check { prefix: "plant.placement", error: None };
        if self.placement.max_attempts == 0 {
            c.fail("max_attempts", "must be at least 1".into());
        }
        err = err.or(c.error.take());
        match err {
            Some(e) => Err(e),
            None => Ok(()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spans_read_as_pairs_or_single_values() {
        let c: PlantConfig =
            toml::from_str("[row]\nstems_per_row = 4\nstem_spacing = 0.3\n[stem]\nheight = [1, 1.2]\n").unwrap();
        assert_eq!(c.row.stems_per_row, CountSpan(4, 4));
        assert_eq!(c.row.stem_spacing, Span(0.3, 0.3));
        assert_eq!(c.stem.height, Span(1.0, 1.2));
        for bad in [
            "[row]\nstems_per_row = 2.5\n",
            "[row]\nstems_per_row = [1, 2, 3]\n",
            "[stem]\nheight = \"tall\"\n",
            "[row]\nrows = -1\n",
        ] {
            assert!(toml::from_str::<PlantConfig>(bad).is_err(), "{bad}");
        }
        // Serialised form is always [min, max] and reads back equal.
        let d = PlantConfig::default();
        assert_eq!(toml::from_str::<PlantConfig>(&toml::to_string(&d).unwrap()).unwrap(), d);
    }

    #[test]
    fn defaults_are_valid() {
        PlantConfig::default().validate().unwrap();
        PlantConfig::greenhouse().validate().unwrap();
        let g = PlantConfig::greenhouse();
        assert_eq!(toml::from_str::<PlantConfig>(&toml::to_string(&g).unwrap()).unwrap(), g);
        // The default serialises none of the optional features, so its files stay as they were.
        let text = toml::to_string(&PlantConfig::default()).unwrap();
        for key in ["path_width", "plant_density", "training", "side_shoot"] {
            assert!(!text.contains(key), "{key} in {text}");
        }
    }

    #[test]
    fn bad_values_name_their_field() {
        let mut c = PlantConfig::default();
        c.stem.height = Span(1.4, 0.6);
        assert!(c.validate().unwrap_err().contains("plant.stem.height"));
        let mut c = PlantConfig::default();
        c.leaf.blade_length = Span(f64::NAN, 0.1);
        assert!(c.validate().unwrap_err().contains("plant.leaf.blade_length"));
        let mut c = PlantConfig::default();
        c.row.position_jitter = -0.1;
        assert!(c.validate().unwrap_err().contains("plant.row.position_jitter"));
        let mut c = PlantConfig::default();
        c.row.rows = CountSpan(3, 2);
        assert!(c.validate().unwrap_err().contains("plant.row.rows"));
    }
}
