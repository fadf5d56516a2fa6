//! Swarms: many worms from one declaration ([`SwarmSpec`]). Each member copies the
//! swarm's worm, takes its varied phase, heading, worm number or gait (a list entry or a
//! seeded draw), and is placed by the layout: on a grid, or at random without overlaps in
//! the periodic box or along the channels of a square lattice. A random layout redraws a
//! member at most [`MAX_PLACEMENT_TRIES`] times before it reports that the swarm does not
//! fit, and a swarm that cannot fit by area or by channel length, or whose worm is longer
//! than the box, is refused before any draw, so the placer never hangs. Overlaps are
//! found with cell lists of the beads placed so far and of the pillars. Members are then
//! resolved like listed worms, and problems name the swarm's fields.

use super::resolve::{
    Checker, Number, ResolvedLattice, ResolvedPillar, ResolvedWorm, WormNames, initial_shape,
    resolve_worm, separation,
};
use super::schema::*;
use crate::Vec3;
use crate::geometry::CellList;
use std::f64::consts::PI;

/// Random draws per member at most before a random layout gives up.
pub const MAX_PLACEMENT_TRIES: usize = 10_000;

/// What the scene around the swarms provides.
pub(super) struct Surroundings<'a> {
    pub scene: &'a Scene,
    pub lattice: Option<&'a ResolvedLattice>,
    pub periodic_box: Option<[f64; 3]>,
    pub pillars: &'a [ResolvedPillar],
}

/// Append every valid swarm's members to `worms` (the listed worms).
pub(super) fn add_swarms(
    check: &mut Checker<'_>,
    around: &Surroundings<'_>,
    worms: &mut Vec<ResolvedWorm>,
) {
    let mut placed = Placed::new(around, worms);
    for (s, swarm) in around.scene.swarms.iter().enumerate() {
        if !check_swarm(check, s, swarm, around) {
            continue;
        }
        let mut draws = Stream::new(swarm.seed, 1);
        let mut spots = Stream::new(swarm.seed, 2);
        for k in 0..swarm.count {
            let (spec, heading) = member_spec(swarm, k, &mut draws);
            let shape = Shape::of(&spec);
            let placement = match &swarm.layout {
                LayoutSpec::Grid {
                    columns,
                    spacing,
                    origin,
                } => {
                    let (column, row) = ((k % columns) as f64, (k / columns) as f64);
                    let centre =
                        Vec3::from(*origin) + Vec3::new(column * spacing[0], row * spacing[1], 0.0);
                    let heading = heading.unwrap_or(spec.placement.heading_degrees.to_radians());
                    Some((shape.head_for(centre, heading), heading))
                }
                LayoutSpec::Random { height } => {
                    placed.random(&shape, *height, heading, &mut spots)
                }
                LayoutSpec::Channels => placed.in_channel(&shape, around.lattice, &mut spots),
            };
            let Some((head, heading)) = placement else {
                check.fail(
                    &format!("swarms[{s}].count"),
                    swarm.count,
                    format!(
                        "more worms than fit: member {k} overlapped an earlier worm or a pillar \
                         in each of {MAX_PLACEMENT_TRIES} random placements; place fewer \
                         worms or give them more room"
                    ),
                );
                break;
            };
            let spec = WormSpec {
                placement: PlacementSpec {
                    head: head.into(),
                    heading_degrees: heading.to_degrees(),
                    ..spec.placement.clone()
                },
                ..spec
            };
            let path = |name: &str| format!("swarms[{s}].worm.{name}");
            let Some(worm) = resolve_worm(check, &path, &spec, around.scene, around.lattice, true)
            else {
                break;
            };
            placed.add(&worm);
            let names = WormNames::member(s, k, worms.len());
            worms.push(ResolvedWorm { names, ..worm });
        }
    }
}

/// Member `k`'s worm (gait, phase and worm number varied) and its varied heading in
/// radians, if the heading is varied.
fn member_spec(swarm: &SwarmSpec, k: usize, draws: &mut Stream) -> (WormSpec, Option<f64>) {
    let mut spec = swarm.worm.clone();
    let vary = &swarm.vary;
    if let Some(gaits) = &vary.gait {
        spec.gait = gaits[k % gaits.len()].clone();
    }
    if let Some(phase) = &vary.phase
        && let GaitSpec::Wave(wave) = &mut spec.gait
    {
        wave.phase = draw(phase, k, draws);
    }
    let heading = vary
        .heading_degrees
        .as_ref()
        .map(|h| draw(h, k, draws).to_radians());
    if let Some(w) = &vary.worm_number {
        spec.bending = BendingSpec::WormNumber(draw(w, k, draws));
    }
    (spec, heading)
}

/// Member `k`'s value of a varied field.
fn draw(distribution: &DistributionSpec, k: usize, draws: &mut Stream) -> f64 {
    match distribution {
        DistributionSpec::List(values) => values[k % values.len()],
        DistributionSpec::Uniform(low, high) => low + (high - low) * draws.uniform(),
    }
}

/// A member's outline: bead count, link length, radius and the curvature of its shape.
struct Shape {
    beads: usize,
    link_length: f64,
    radius: f64,
    curvature: f64,
}

impl Shape {
    fn of(spec: &WormSpec) -> Self {
        Self {
            beads: spec.beads,
            link_length: spec.link_length,
            radius: spec.bead_radius,
            curvature: match spec.placement.shape {
                ShapeSpec::Straight => 0.0,
                ShapeSpec::Arc { curvature } => curvature,
            },
        }
    }

    /// The head position that puts the mean of the bead centres at `centre`.
    fn head_for(&self, centre: Vec3, heading: f64) -> Vec3 {
        let (at_origin, _) = self.beads_at(Vec3::zeros(), heading);
        centre - at_origin.iter().sum::<Vec3>() / self.beads as f64
    }

    fn beads_at(&self, head: Vec3, heading: f64) -> (Vec<Vec3>, Vec<Vec3>) {
        initial_shape(self.beads, self.link_length, head, heading, self.curvature)
    }
}

/// A derived length as a reader wants it: round-off below 1e-9 dropped.
fn tidy(x: f64) -> Number {
    Number((x * 1e9).round() / 1e9)
}

/// The end-to-end extent (N - 1) dL + 2a of a straight worm: no shape is longer.
fn extent(spec: &WormSpec) -> f64 {
    (spec.beads.max(1) - 1) as f64 * spec.link_length + 2.0 * spec.bead_radius
}

/// The beads placed so far (listed worms and earlier members) and the pillars, binned.
struct Placed {
    beads: CellList,
    bead_at: Vec<(Vec3, f64)>,
    pillars: CellList,
    pillar_at: Vec<(Vec3, f64)>,
    periodic_box: Option<[f64; 3]>,
}

impl Placed {
    fn new(around: &Surroundings<'_>, worms: &[ResolvedWorm]) -> Self {
        let largest_bead = worms
            .iter()
            .map(|w| w.bead_radius)
            .chain(around.scene.swarms.iter().map(|s| s.worm.bead_radius))
            .filter(|a| a.is_finite())
            .fold(0.0, f64::max);
        let pillar_at: Vec<(Vec3, f64)> = around
            .pillars
            .iter()
            .map(|p| (Vec3::from(p.center), p.radius))
            .collect();
        let largest_pillar = pillar_at.iter().map(|(_, r)| *r).fold(0.0, f64::max);
        let centres: Vec<Vec3> = pillar_at.iter().map(|(y, _)| *y).collect();
        let mut placed = Self {
            beads: CellList::new(2.0 * largest_bead, around.periodic_box),
            bead_at: Vec::new(),
            pillars: CellList::of(&centres, largest_bead + largest_pillar, around.periodic_box),
            pillar_at,
            periodic_box: around.periodic_box,
        };
        worms.iter().for_each(|w| placed.add(w));
        placed
    }

    fn add(&mut self, worm: &ResolvedWorm) {
        for y in &worm.positions {
            self.beads.insert(self.bead_at.len(), *y);
            self.bead_at.push((*y, worm.bead_radius));
        }
    }

    /// Whether beads of radius `radius` at `positions` overlap nothing placed.
    fn clear(&self, positions: &[Vec3], radius: f64) -> bool {
        let mut near = Vec::new();
        positions.iter().all(|y| {
            near.clear();
            self.beads.candidates(*y, &mut near);
            let beads_clear = near.iter().all(|&k| {
                let (z, a) = self.bead_at[k];
                separation(*y, z, self.periodic_box).norm() >= radius + a
            });
            near.clear();
            self.pillars.candidates(*y, &mut near);
            beads_clear
                && near.iter().all(|&p| {
                    let (z, r) = self.pillar_at[p];
                    separation(*y, z, self.periodic_box).norm() >= radius + r
                })
        })
    }

    /// Draw centres in the box's x-y extent (plane z = `height`) and headings (unless
    /// given) until the worm is clear; the head and heading, or `None` after
    /// [`MAX_PLACEMENT_TRIES`].
    fn random(
        &self,
        shape: &Shape,
        height: f64,
        heading: Option<f64>,
        spots: &mut Stream,
    ) -> Option<(Vec3, f64)> {
        let edges = self.periodic_box?;
        self.first_clear(shape, || {
            let centre = Vec3::new(
                spots.uniform() * edges[0],
                spots.uniform() * edges[1],
                height,
            );
            (
                centre,
                heading.unwrap_or_else(|| 2.0 * PI * spots.uniform()),
            )
        })
    }

    /// Draw channels of the square `lattice`, positions along them and directions until
    /// the worm is clear.
    fn in_channel(
        &self,
        shape: &Shape,
        lattice: Option<&ResolvedLattice>,
        spots: &mut Stream,
    ) -> Option<(Vec3, f64)> {
        let lattice = lattice?;
        let [columns, rows] = lattice.cells;
        self.first_clear(shape, || {
            let along_x = spots.uniform() < 0.5;
            let backwards = if spots.uniform() < 0.5 { PI } else { 0.0 };
            let (u, v, heading) = if along_x {
                let row = spots.below(rows) as f64 + 0.5;
                (spots.uniform() * columns as f64, row, backwards)
            } else {
                let column = spots.below(columns) as f64 + 0.5;
                (column, spots.uniform() * rows as f64, 0.5 * PI + backwards)
            };
            (lattice.point(u, v), heading)
        })
    }

    /// The first of up to [`MAX_PLACEMENT_TRIES`] drawn (centre, heading) at which the
    /// worm is clear, as (head, heading).
    fn first_clear(
        &self,
        shape: &Shape,
        mut next: impl FnMut() -> (Vec3, f64),
    ) -> Option<(Vec3, f64)> {
        (0..MAX_PLACEMENT_TRIES).find_map(|_| {
            let (centre, heading) = next();
            let head = shape.head_for(centre, heading);
            let (positions, _) = shape.beads_at(head, heading);
            self.clear(&positions, shape.radius)
                .then_some((head, heading))
        })
    }
}

/// Validate swarm `s`: its count, its worm (once, as the template), its variations and
/// its layout, including whether the layout can hold the count at all.
fn check_swarm(
    check: &mut Checker<'_>,
    s: usize,
    swarm: &SwarmSpec,
    around: &Surroundings<'_>,
) -> bool {
    let before = check.problem_count();
    let field = |name: &str| format!("swarms[{s}].{name}");
    check.at_least(&field("count"), swarm.count, 1);
    let template = &swarm.worm;
    let placement = &template.placement;
    if placement.head != [0.0; 3] || placement.lattice_position.is_some() {
        check.fail(
            &field("worm.placement"),
            format!("head {:?}", placement.head),
            "the layout places each member: leave placement.head and lattice_position out",
        );
    }
    let random = !matches!(swarm.layout, LayoutSpec::Grid { .. });
    if random && placement.heading_degrees != 0.0 {
        check.fail(
            &field("worm.placement.heading_degrees"),
            Number(placement.heading_degrees),
            "a random layout draws each member's heading (vary.heading_degrees sets it for Random)",
        );
    }
    let path = |name: &str| field(&format!("worm.{name}"));
    // Validates the worm once; members are laid out only if it passes.
    resolve_worm(check, &path, template, around.scene, around.lattice, false);
    check_variation(check, s, swarm, around);
    if check.problem_count() > before {
        return false;
    }
    check_layout(check, s, swarm, around);
    check.problem_count() == before
}

/// The variations: lists not empty, values finite (worm numbers positive), uniform
/// ranges ordered, and a `Wave` gait wherever a phase or worm number is varied.
fn check_variation(
    check: &mut Checker<'_>,
    s: usize,
    swarm: &SwarmSpec,
    around: &Surroundings<'_>,
) {
    let vary = &swarm.vary;
    let field = |name: &str| format!("swarms[{s}].vary.{name}");
    for (name, distribution, positive) in [
        ("phase", &vary.phase, false),
        ("heading_degrees", &vary.heading_degrees, false),
        ("worm_number", &vary.worm_number, true),
    ] {
        let Some(distribution) = distribution else {
            continue;
        };
        let values = match distribution {
            DistributionSpec::List(values) if values.is_empty() => {
                check.fail(&field(name), "List([])", "give at least one value");
                continue;
            }
            DistributionSpec::List(values) => values.clone(),
            DistributionSpec::Uniform(low, high) => {
                if !(low.is_finite() && high.is_finite() && low < high) {
                    check.fail(
                        &field(name),
                        format!("Uniform({}, {})", Number(*low), Number(*high)),
                        "must be finite numbers with low < high",
                    );
                    continue;
                }
                vec![*low, *high]
            }
        };
        if let Some(bad) = values
            .iter()
            .find(|v| !v.is_finite() || positive && **v <= 0.0)
        {
            check.fail(
                &field(name),
                Number(*bad),
                if positive {
                    "worm numbers must be finite numbers greater than zero"
                } else {
                    "must be finite"
                },
            );
        }
    }
    if matches!(swarm.layout, LayoutSpec::Channels) && vary.heading_degrees.is_some() {
        check.fail(
            &field("heading_degrees"),
            "Some(..)",
            "the Channels layout heads each member along its channel",
        );
    }
    let gaits: Vec<&GaitSpec> = match &vary.gait {
        Some(list) if list.is_empty() => {
            check.fail(&field("gait"), "[]", "give at least one gait");
            return;
        }
        Some(list) => list.iter().collect(),
        None => vec![&swarm.worm.gait],
    };
    if let Some(list) = &vary.gait {
        for (i, gait) in list.iter().enumerate() {
            let worm = WormSpec {
                gait: gait.clone(),
                ..swarm.worm.clone()
            };
            let path = |name: &str| match name.strip_prefix("gait") {
                Some(rest) => field(&format!("gait[{i}]{rest}")),
                None => format!("swarms[{s}].worm.{name}"),
            };
            resolve_worm(check, &path, &worm, around.scene, around.lattice, false);
        }
    }
    for (name, varied) in [
        ("phase", vary.phase.is_some()),
        ("worm_number", vary.worm_number.is_some()),
    ] {
        if varied && gaits.iter().any(|g| !matches!(g, GaitSpec::Wave(_))) {
            check.fail(
                &field(name),
                "Some(..)",
                "needs every member's gait to be a Wave (a phase and a frequency)",
            );
        }
    }
}

/// The layout's own fields, and whether it can hold `count` members at all.
fn check_layout(check: &mut Checker<'_>, s: usize, swarm: &SwarmSpec, around: &Surroundings<'_>) {
    let field = |name: &str| format!("swarms[{s}].{name}");
    let length = extent(&swarm.worm);
    let worm = &swarm.worm;
    match &swarm.layout {
        LayoutSpec::Grid {
            columns,
            spacing,
            origin,
        } => {
            check.at_least(&field("layout.columns"), *columns, 1);
            for (axis, x) in spacing.iter().enumerate() {
                check.finite(&field(&format!("layout.spacing[{axis}]")), *x);
            }
            for (axis, x) in origin.iter().enumerate() {
                check.finite(&field(&format!("layout.origin[{axis}]")), *x);
            }
        }
        LayoutSpec::Random { height } => {
            check.finite(&field("layout.height"), *height);
            let Some(edges) = around.periodic_box else {
                check.fail(
                    &field("layout"),
                    "Random",
                    "draws in the periodic box: give periodic_box or a pillar Lattice",
                );
                return;
            };
            let shortest = edges[0].min(edges[1]);
            if length >= shortest {
                check.fail(
                    &field("worm.beads"),
                    worm.beads,
                    format!(
                        "the worm's length (N - 1) dL + 2a = {} is not below the box's shorter \
                         edge in x-y ({}): a randomly headed worm would overlap its own \
                         periodic image",
                        tidy(length),
                        tidy(shortest)
                    ),
                );
                return;
            }
            let pillar_area: f64 = around.pillars.iter().map(|p| PI * p.radius.powi(2)).sum();
            let free = edges[0] * edges[1] - pillar_area;
            let needed = swarm.count as f64 * length * 2.0 * worm.bead_radius;
            if needed > free {
                check.fail(
                    &field("count"),
                    swarm.count,
                    format!(
                        "more worms than fit: {} worms cover at least {} ({} each, length by \
                         bead diameter) but the box has {} outside the pillars",
                        swarm.count,
                        tidy(needed),
                        tidy(length * 2.0 * worm.bead_radius),
                        tidy(free)
                    ),
                );
            }
        }
        LayoutSpec::Channels => check_channels(check, s, swarm, around.lattice, length),
    }
}

/// Channels need a square lattice, straight worms shorter than the lattice's periods, and
/// room for the count along the channels.
fn check_channels(
    check: &mut Checker<'_>,
    s: usize,
    swarm: &SwarmSpec,
    lattice: Option<&ResolvedLattice>,
    length: f64,
) {
    let field = |name: &str| format!("swarms[{s}].{name}");
    let Some(lattice) = lattice.filter(|l| l.kind == LatticeKind::Square) else {
        check.fail(
            &field("layout"),
            "Channels",
            "places worms along the channels of a square pillar Lattice; the scene has none",
        );
        return;
    };
    if swarm.worm.placement.shape != ShapeSpec::Straight {
        check.fail(
            &field("worm.placement.shape"),
            format!("{:?}", swarm.worm.placement.shape),
            "the Channels layout lays straight worms along the channels",
        );
    }
    let [columns, rows] = lattice.cells;
    let along = [
        columns as f64 * lattice.spacing,
        rows as f64 * lattice.spacing,
    ];
    let shortest = along[0].min(along[1]);
    if length >= shortest {
        check.fail(
            &field("worm.beads"),
            swarm.worm.beads,
            format!(
                "the worm's length (N - 1) dL + 2a = {} is not below the lattice's shorter \
                 period ({}): it would overlap its own periodic image along a channel",
                tidy(length),
                tidy(shortest)
            ),
        );
        return;
    }
    let capacity = rows * (along[0] / length).floor() as usize
        + columns * (along[1] / length).floor() as usize;
    if swarm.count > capacity {
        check.fail(
            &field("count"),
            swarm.count,
            format!(
                "more worms than fit: {rows} channels along x and {columns} along y hold at \
                 most {capacity} worms of length {} end to end",
                tidy(length)
            ),
        );
    }
}

/// A reproducible stream of numbers (splitmix64).
struct Stream(u64);

impl Stream {
    /// The stream `salt` of `seed`.
    fn new(seed: u64, salt: u64) -> Self {
        Self(seed ^ salt.wrapping_mul(0xd1b5_4a32_d192_ed03))
    }

    /// A number uniform on [0, 1).
    fn uniform(&mut self) -> f64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^= z >> 31;
        (z >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A whole number uniform on 0..n (n at least 1).
    fn below(&mut self, n: usize) -> usize {
        ((self.uniform() * n as f64) as usize).min(n.saturating_sub(1))
    }
}
