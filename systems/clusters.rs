//! Contact clusters for the implicit step's Jacobian model (MODEL.md section 4): worms
//! whose beads are near each other at the step's start are modelled together, so that
//! the stiff barrier and the strong hydrodynamic coupling between them are in Broyden's
//! initial Jacobian instead of being learnt by rank-one updates (each a mobility
//! solve). Worms are joined pair by pair, closest pair first, into clusters of at most a
//! given number of worms; a pair that would make a larger cluster stays out of the
//! model (Broyden's updates still find it). The partition is deterministic: it depends
//! only on the pairs' order.

use crate::systems::barrier::WormPair;

/// How near two worms' beads must come at the step's start, in units of the barrier's
/// range R_ref, for the worms to share a Jacobian model: twice the barrier's range, so
/// that worms near contact are modelled together through their hydrodynamics as well
/// (100 of the paper's worms on its lattice, `scenes/scaling/lattice_100.ron` over steps
/// 21-30: 15.2 mobility solves per step with each worm modelled alone, 8.1 with clusters
/// of worms within 1.25 R_ref, 6.4 within 2 R_ref; 10 worms, none near another: 5.4).
pub const CLUSTER_REACH: f64 = 2.0;

/// The most worms one Jacobian model holds: its cost grows as the square of its worms
/// (finite differences over all of their unknowns).
pub const MAX_CLUSTER_WORMS: usize = 4;

/// The partition of `worms` worms into clusters joined by `pairs` (closest first), each
/// of at most `largest` worms: clusters in order of their first worm, each's worms in
/// increasing order; a worm in no pair is a cluster of its own.
pub fn contact_clusters(worms: usize, pairs: &[WormPair], largest: usize) -> Vec<Vec<usize>> {
    let mut root: Vec<usize> = (0..worms).collect();
    let mut size = vec![1; worms];
    fn find(root: &mut [usize], mut w: usize) -> usize {
        while root[w] != w {
            root[w] = root[root[w]];
            w = root[w];
        }
        w
    }
    for pair in pairs {
        let (a, b) = (find(&mut root, pair.worms.0), find(&mut root, pair.worms.1));
        if a == b || size[a] + size[b] > largest {
            continue;
        }
        let (keep, join) = (a.min(b), a.max(b));
        root[join] = keep;
        size[keep] += size[join];
    }
    let mut clusters: Vec<Vec<usize>> = Vec::new();
    let mut cluster_of_root = vec![usize::MAX; worms];
    for w in 0..worms {
        let r = find(&mut root, w);
        if cluster_of_root[r] == usize::MAX {
            cluster_of_root[r] = clusters.len();
            clusters.push(Vec::new());
        }
        clusters[cluster_of_root[r]].push(w);
    }
    clusters
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pair(w: usize, v: usize, separation_over_reach: f64) -> WormPair {
        WormPair {
            worms: (w, v),
            separation_over_reach,
        }
    }

    /// Pairs join clusters closest first; a pair that would exceed the size limit is left
    /// out, and worms in no pair stay alone, in worm order.
    #[test]
    fn pairs_join_closest_first_up_to_the_limit() {
        let pairs = [
            pair(1, 4, 0.8),
            pair(4, 5, 0.9),
            pair(0, 1, 1.0),
            pair(2, 3, 1.1),
        ];
        assert_eq!(
            contact_clusters(7, &pairs, 3),
            vec![vec![0], vec![1, 4, 5], vec![2, 3], vec![6]]
        );
        assert_eq!(
            contact_clusters(7, &pairs, 4),
            vec![vec![0, 1, 4, 5], vec![2, 3], vec![6]]
        );
        assert_eq!(contact_clusters(3, &[], 4), vec![vec![0], vec![1], vec![2]]);
    }
}
