//! Disjoint sets of indices (union-find): the one copy that perception's segmentations and the
//! simulator's mesh parts share. A set is a forest in a `parent` slice, each index first its own
//! root (`(0..n).collect()`).

/// The root of `i`'s set, halving the path on the way.
pub fn root(parent: &mut [usize], mut i: usize) -> usize {
    while parent[i] != i {
        parent[i] = parent[parent[i]];
        i = parent[i];
    }
    i
}

/// Joins the sets of `a` and `b` under the smaller of their roots.
pub fn join(parent: &mut [usize], a: usize, b: usize) {
    let (ra, rb) = (root(parent, a), root(parent, b));
    if ra != rb {
        parent[ra.max(rb)] = ra.min(rb);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joined_indices_share_the_smaller_root() {
        let mut parent: Vec<usize> = (0..6).collect();
        join(&mut parent, 4, 2);
        join(&mut parent, 2, 5);
        join(&mut parent, 0, 1);
        let roots: Vec<usize> = (0..6).map(|i| root(&mut parent, i)).collect();
        assert_eq!(roots, [0, 0, 2, 3, 2, 2]);
    }
}
