//! Start-of-run geometry checks: bodies that overlap (two pillars, a bead inside a
//! pillar, beads of two worms, non-adjacent beads of one worm) and bodies too wide for
//! the periodic box, which would overlap their own images. Each offending pillar or worm
//! gets one problem naming its first overlap and how many beads or pillars overlap in
//! all, so a badly placed scene yields a short list rather than a line per pair. Beads
//! find their near beads of earlier worms and their near pillars through cell lists, so
//! the checks cost time linear in the bead count.

use super::resolve::{Checker, Number, ResolvedPillar, ResolvedSphere, ResolvedWorm, separation};
use crate::Vec3;
use crate::geometry::CellList;

/// Report every overlap among `worms` and `pillars` (nearest images with a box) and
/// every body wider than the box.
pub(super) fn check_geometry(
    check: &mut Checker<'_>,
    worms: &[ResolvedWorm],
    pillars: &[ResolvedPillar],
    periodic_box: Option<[f64; 3]>,
) {
    if let Some(edges) = periodic_box {
        check_fit(check, worms, pillars, edges);
    }
    check_pillar_pairs(check, pillars, periodic_box);
    let largest_bead = worms.iter().map(|w| w.bead_radius).fold(0.0, f64::max);
    let largest_pillar = pillars.iter().map(|p| p.radius).fold(0.0, f64::max);
    let centres: Vec<Vec3> = pillars.iter().map(|p| Vec3::from(p.center)).collect();
    let pillar_cells = CellList::of(&centres, largest_bead + largest_pillar, periodic_box);
    let mut earlier = CellList::new(2.0 * largest_bead, periodic_box);
    // (worm, bead) of each bead inserted into `earlier`, by insertion index.
    let mut owners = Vec::new();
    for (w, worm) in worms.iter().enumerate() {
        check_inside_pillars(check, worm, pillars, &pillar_cells, periodic_box);
        check_self_overlap(check, worm, periodic_box);
        check_earlier_worms(check, worms, &owners, &earlier, worm, periodic_box);
        for (n, y) in worm.positions.iter().enumerate() {
            earlier.insert(owners.len(), *y);
            owners.push((w, n));
        }
    }
}

/// A point as `(x, y, z)` with a few digits; round-off far below the point's own scale
/// (a `sin` of pi) shows as zero.
fn show_point(p: &Vec3) -> String {
    let scale = p.amax();
    let tidy = |c: f64| if c.abs() < 1e-12 * scale { 0.0 } else { c };
    format!(
        "({}, {}, {})",
        show(tidy(p.x)),
        show(tidy(p.y)),
        show(tidy(p.z))
    )
}

/// A length with four decimals, or in scientific notation when far from 1.
fn show(x: f64) -> String {
    if x == 0.0 || (1e-3..1e6).contains(&x.abs()) {
        format!("{x:.4}")
    } else {
        format!("{x:.4e}")
    }
}

/// "; in all, N beads ..." when more than the first overlap was found.
fn in_all(count: usize, what: &str) -> String {
    if count > 1 {
        format!("; in all, {count} {what}")
    } else {
        String::new()
    }
}

fn check_fit(
    check: &mut Checker<'_>,
    worms: &[ResolvedWorm],
    pillars: &[ResolvedPillar],
    edges: [f64; 3],
) {
    let (axis, edge) =
        edges
            .iter()
            .copied()
            .enumerate()
            .fold((0, f64::INFINITY), |best, (axis, e)| {
                if e < best.1 { (axis, e) } else { best }
            });
    let reason = |diameter: f64| {
        format!(
            "the diameter {} exceeds the box edge periodic_box[{axis}] = {}, so the body \
             overlaps its own periodic image",
            show(diameter),
            show(edge)
        )
    };
    for (j, pillar) in pillars.iter().enumerate() {
        if 2.0 * pillar.radius > edge {
            check.fail(
                &format!("pillars[{j}].radius"),
                Number(pillar.radius),
                reason(2.0 * pillar.radius),
            );
        }
    }
    for worm in worms {
        if 2.0 * worm.bead_radius > edge {
            check.fail(
                &format!("{}.bead_radius", worm.names.spec),
                Number(worm.bead_radius),
                reason(2.0 * worm.bead_radius),
            );
        }
    }
}

fn check_pillar_pairs(
    check: &mut Checker<'_>,
    pillars: &[ResolvedPillar],
    periodic_box: Option<[f64; 3]>,
) {
    for (j, q) in pillars.iter().enumerate() {
        let mut first = None;
        let mut count = 0;
        for (i, p) in pillars[..j].iter().enumerate() {
            let r = separation(Vec3::from(q.center), Vec3::from(p.center), periodic_box).norm();
            if r < p.radius + q.radius {
                count += 1;
                first.get_or_insert((i, r, p.radius + q.radius));
            }
        }
        if let Some((i, r, contact)) = first {
            check.fail(
                &format!("pillars[{j}]"),
                format!("center {}", show_point(&Vec3::from(q.center))),
                format!(
                    "overlaps pillars[{i}] (centre distance {} < R_i + R_j = {}){}",
                    show(r),
                    show(contact),
                    in_all(count, "earlier pillars overlap it")
                ),
            );
        }
    }
}

/// Report each sphere that overlaps a pillar, a bead, an earlier sphere, or its own
/// periodic image.
pub(super) fn check_spheres(
    check: &mut Checker<'_>,
    spheres: &[ResolvedSphere],
    worms: &[ResolvedWorm],
    pillars: &[ResolvedPillar],
    periodic_box: Option<[f64; 3]>,
) {
    let smallest_edge = periodic_box.map(|e| e.iter().copied().fold(f64::INFINITY, f64::min));
    for (s, sphere) in spheres.iter().enumerate() {
        let field = format!("spheres[{s}]");
        if let Some(edge) = smallest_edge.filter(|e| 2.0 * sphere.radius > *e) {
            check.fail(
                &format!("{field}.radius"),
                Number(sphere.radius),
                format!(
                    "the diameter {} exceeds the smallest box edge {}",
                    show(2.0 * sphere.radius),
                    show(edge)
                ),
            );
            continue;
        }
        let centre = Vec3::from(sphere.center);
        let bodies = pillars
            .iter()
            .enumerate()
            .map(|(j, p)| (format!("pillars[{j}]"), Vec3::from(p.center), p.radius))
            .chain(worms.iter().flat_map(|worm| {
                worm.positions.iter().enumerate().map(move |(n, y)| {
                    (
                        format!("bead {n} of {}", worm.names.label),
                        *y,
                        worm.bead_radius,
                    )
                })
            }))
            .chain(
                spheres[..s]
                    .iter()
                    .enumerate()
                    .map(|(t, o)| (format!("spheres[{t}]"), Vec3::from(o.center), o.radius)),
            );
        for (name, other, radius) in bodies {
            let r = separation(centre, other, periodic_box).norm();
            if r < sphere.radius + radius {
                check.fail(
                    &format!("{field}.center"),
                    show_point(&centre),
                    format!(
                        "overlaps {name} (distance {} < {})",
                        show(r),
                        show(sphere.radius + radius)
                    ),
                );
                break;
            }
        }
    }
}

fn check_inside_pillars(
    check: &mut Checker<'_>,
    worm: &ResolvedWorm,
    pillars: &[ResolvedPillar],
    pillar_cells: &CellList,
    periodic_box: Option<[f64; 3]>,
) {
    let mut first = None;
    let mut count = 0;
    let mut near = Vec::new();
    for (n, y) in worm.positions.iter().enumerate() {
        pillar_cells.sorted_candidates(*y, &mut near);
        let inside = near.iter().find_map(|&j| {
            let p = &pillars[j];
            let r = separation(*y, Vec3::from(p.center), periodic_box).norm();
            (r < worm.bead_radius + p.radius).then_some((j, r, worm.bead_radius + p.radius))
        });
        if let Some(hit) = inside {
            count += 1;
            first.get_or_insert((n, hit));
        }
    }
    if let Some((n, (j, r, contact))) = first {
        check.fail(
            &worm.names.placement,
            worm.names.bead(n, &show_point(&worm.positions[n])),
            format!(
                "starts inside pillars[{j}] (distance {} < a + R = {}){}{}",
                show(r),
                show(contact),
                in_all(count, "beads start inside pillars"),
                narrowest_gap(pillars, j, worm.bead_radius, periodic_box)
            ),
        );
    }
}

/// Why no bead can pass pillar `j`, if the gap between it and its nearest neighbour,
/// centre distance minus both radii, is narrower than a bead: "; ..." or "".
fn narrowest_gap(
    pillars: &[ResolvedPillar],
    j: usize,
    bead_radius: f64,
    periodic_box: Option<[f64; 3]>,
) -> String {
    let centre = Vec3::from(pillars[j].center);
    let nearest = pillars
        .iter()
        .enumerate()
        .filter(|&(k, _)| k != j)
        .map(|(k, p)| {
            let r = separation(centre, Vec3::from(p.center), periodic_box).norm();
            (k, r - pillars[j].radius - p.radius)
        })
        .min_by(|a, b| a.1.total_cmp(&b.1));
    match nearest {
        Some((k, gap)) if gap < 2.0 * bead_radius => format!(
            "; the gap between pillars[{j}] and pillars[{k}], {}, is narrower than a bead \
             (2 a = {}): no worm fits between them, so this spacing cannot be run with these \
             radii",
            show(gap),
            show(2.0 * bead_radius)
        ),
        _ => String::new(),
    }
}

fn check_self_overlap(
    check: &mut Checker<'_>,
    worm: &ResolvedWorm,
    periodic_box: Option<[f64; 3]>,
) {
    let contact = 2.0 * worm.bead_radius;
    let mut first = None;
    let mut count = 0;
    for (m, z) in worm.positions.iter().enumerate() {
        let hit = worm.positions[..m.saturating_sub(1)]
            .iter()
            .enumerate()
            .find_map(|(n, y)| {
                let r = separation(*z, *y, periodic_box).norm();
                (r < contact).then_some((n, r))
            });
        if let Some(hit) = hit {
            count += 1;
            first.get_or_insert((m, hit));
        }
    }
    if let Some((m, (n, r))) = first {
        check.fail(
            &worm.names.placement,
            worm.names.bead(m, &show_point(&worm.positions[m])),
            format!(
                "overlaps bead {n} of the same worm (distance {} < 2a = {}): the initial \
                 shape folds onto itself{}{}",
                show(r),
                show(contact),
                if periodic_box.is_some() {
                    " or onto its periodic image"
                } else {
                    ""
                },
                in_all(count, "beads overlap earlier beads")
            ),
        );
    }
}

/// Report the first bead of `worm` that overlaps a bead of an earlier worm: `earlier`
/// holds the earlier worms' beads, `owners` each one's (worm, bead).
fn check_earlier_worms(
    check: &mut Checker<'_>,
    worms: &[ResolvedWorm],
    owners: &[(usize, usize)],
    earlier: &CellList,
    worm: &ResolvedWorm,
    periodic_box: Option<[f64; 3]>,
) {
    let mut first = None;
    let mut count = 0;
    let mut near = Vec::new();
    for (m, z) in worm.positions.iter().enumerate() {
        earlier.sorted_candidates(*z, &mut near);
        let hit = near.iter().find_map(|&k| {
            let (w, n) = owners[k];
            let other = &worms[w];
            let r = separation(*z, other.positions[n], periodic_box).norm();
            (r < worm.bead_radius + other.bead_radius).then_some((w, n, r))
        });
        if let Some(hit) = hit {
            count += 1;
            first.get_or_insert((m, hit));
        }
    }
    if let Some((m, (w, n, r))) = first {
        check.fail(
            &worm.names.placement,
            worm.names.bead(m, &show_point(&worm.positions[m])),
            format!(
                "overlaps bead {n} of {} (distance {} < a + a' = {}){}",
                worms[w].names.label,
                show(r),
                show(worm.bead_radius + worms[w].bead_radius),
                in_all(count, "beads overlap earlier worms")
            ),
        );
    }
}
