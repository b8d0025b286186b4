//! The selectors against brute-force definitions (sorting, allocating) on random swarms, plus
//! the edge cases: strict range, ties by index, skip, field-of-view bounds, periodic images.

use coflyers_abi::ArenaView;
use coflyers_neighbours::{Space, field_of_view, in_field_of_view, metric, topological};
use coflyers_testkit::SplitMix64;

fn cloud(n: usize, seed: u64) -> Vec<[f64; 3]> {
    let mut r = SplitMix64(seed);
    (0..n)
        .map(|_| {
            [
                r.uniform(0.0, 10.0),
                r.uniform(0.0, 10.0),
                r.uniform(0.0, 3.0),
            ]
        })
        .collect()
}

#[test]
fn metric_matches_the_definition_in_2d_and_3d() {
    let pts = cloud(200, 1);
    let mut out = vec![0; pts.len()];
    for space in [Space::PLANAR, Space::SPATIAL] {
        for i in [0, 17, 199] {
            let n = metric(&pts, pts[i], &space, 2.5, Some(i), &mut out);
            let want: Vec<u32> = (0..pts.len())
                .filter(|&j| j != i && space.distance(pts[i], pts[j]) < 2.5)
                .map(|j| j as u32)
                .collect();
            assert!(!want.is_empty());
            assert_eq!(&out[..n], &want[..]);
        }
    }
}

#[test]
fn metric_is_strict_and_keeps_the_centre_without_skip() {
    let pts = [[0.0, 0.0], [1.0, 0.0], [0.0, 0.999_999]];
    let mut out = [0; 3];
    let n = metric(&pts, [0.0; 3], &Space::PLANAR, 1.0, None, &mut out);
    assert_eq!(&out[..n], &[0, 2]);
    let n = metric(&pts, [0.0; 3], &Space::PLANAR, 1.0, Some(0), &mut out);
    assert_eq!(&out[..n], &[2]);
}

#[test]
fn planar_ignores_height() {
    let pts = [[0.0, 0.0, 0.0], [0.5, 0.0, 100.0]];
    let mut out = [0; 2];
    assert_eq!(
        metric(&pts, [0.0; 3], &Space::PLANAR, 1.0, Some(0), &mut out),
        1
    );
    assert_eq!(
        metric(&pts, [0.0; 3], &Space::SPATIAL, 1.0, Some(0), &mut out),
        0
    );
}

#[test]
fn topological_matches_a_stable_sort() {
    let pts = cloud(300, 2);
    let mut out = vec![0; 300];
    let mut dist = vec![0.0; 300];
    for k in [1, 6, 7, 50, 299, 400] {
        let i = 123;
        let n = topological(
            &pts,
            pts[i],
            &Space::SPATIAL,
            k,
            Some(i),
            &mut dist,
            &mut out,
        );
        let mut want: Vec<(f64, u32)> = (0..300)
            .filter(|&j| j != i)
            .map(|j| (Space::SPATIAL.distance(pts[i], pts[j]), j as u32))
            .collect();
        want.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        want.truncate(k);
        assert_eq!(n, want.len());
        assert_eq!(&out[..n], &want.iter().map(|w| w.1).collect::<Vec<_>>()[..]);
        assert_eq!(
            &dist[..n],
            &want.iter().map(|w| w.0).collect::<Vec<_>>()[..]
        );
    }
}

#[test]
fn topological_breaks_ties_by_index() {
    // Four points at distance 1, one at 0.5: k = 3 takes the near one, then indices 0 and 1.
    let pts = [[1.0, 0.0], [0.0, 1.0], [-1.0, 0.0], [0.5, 0.0], [0.0, -1.0]];
    let mut out = [0; 3];
    let mut dist = [0.0; 3];
    let n = topological(&pts, [0.0; 3], &Space::PLANAR, 3, None, &mut dist, &mut out);
    assert_eq!(&out[..n], &[3, 0, 1]);
    assert_eq!(
        topological(&pts, [0.0; 3], &Space::PLANAR, 0, None, &mut dist, &mut out),
        0
    );
}

#[test]
fn field_of_view_uses_the_half_angle_strictly() {
    let h = [1.0, 0.0, 0.0];
    assert!(in_field_of_view([1.0, 1.0, 0.0], h, 0.786));
    assert!(!in_field_of_view(
        [1.0, 1.0, 0.0],
        h,
        std::f64::consts::FRAC_PI_4 - 1e-12
    ));
    assert!(!in_field_of_view([-1.0, 0.0, 0.0], h, std::f64::consts::PI));
    assert!(in_field_of_view([-1.0, 1e-3, 0.0], h, std::f64::consts::PI));
    // Zero offset: undefined direction, not visible.
    assert!(!in_field_of_view([0.0; 3], h, 3.0));
}

#[test]
fn field_of_view_filters_in_place_in_order() {
    let pts = [[0.0, 0.0], [1.0, 0.1], [-1.0, 0.0], [2.0, -0.5], [0.0, 3.0]];
    let mut idx = [0, 1, 2, 3, 4];
    let alpha = 135f64.to_radians();
    let n = field_of_view(
        &pts,
        [0.0; 3],
        [1.0, 0.0, 0.0],
        &Space::PLANAR,
        alpha,
        &mut idx,
        5,
    );
    assert_eq!(&idx[..n], &[1, 3, 4]);
}

#[test]
fn periodic_space_takes_the_nearest_image() {
    let arena = ArenaView {
        min_m: [0.0; 3],
        max_m: [10.0, 10.0, 2.0],
        walled_axes: 0,
        periodic_axes: 0b011,
    };
    let s = Space::PLANAR.periodic_in(&arena);
    let d = s.offset([0.5, 9.8, 0.0], [9.7, 0.1, 0.0]);
    assert!(
        (d[0] + 0.8).abs() < 1e-12 && (d[1] - 0.3).abs() < 1e-12,
        "{d:?}"
    );
    let pts = [[0.5, 5.0], [9.7, 5.0]];
    let mut out = [0; 2];
    assert_eq!(metric(&pts, [0.5, 5.0, 0.0], &s, 1.0, Some(0), &mut out), 1);
    assert_eq!(
        metric(
            &pts,
            [0.5, 5.0, 0.0],
            &Space::PLANAR,
            1.0,
            Some(0),
            &mut out
        ),
        0
    );
}

/// Any finite coordinates (huge ones included, e.g. a pose of 1e21 m from a bad packet), any
/// cell size and radius: the grid neither panics nor loses a neighbour.
mod hostile_coordinates {
    use coflyers_neighbours::{Grid2, Space, metric, metric_in_grid};
    use proptest::prelude::*;

    fn coordinate() -> impl Strategy<Value = f64> {
        prop_oneof![
            -20.0..20.0f64,
            prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO,
            Just(1e21),
            Just(-1e21),
            Just(f64::MAX),
            Just(-f64::MAX),
        ]
    }

    fn points() -> impl Strategy<Value = Vec<[f64; 3]>> {
        prop::collection::vec([coordinate(), coordinate(), coordinate()], 0..40)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        #[test]
        fn grid_matches_all_pairs_on_any_finite_input(
            pts in points(),
            cell_m in prop_oneof![0.01..10.0f64, prop::num::f64::POSITIVE, Just(0.0)],
            r_m in prop_oneof![0.0..50.0f64, prop::num::f64::POSITIVE],
            centre in [coordinate(), coordinate(), coordinate()],
        ) {
            let mut grid = Grid2::with_capacity(pts.len());
            grid.rebuild(pts.iter().map(|p| [p[0], p[1]]), cell_m);
            let (mut want, mut got) = (vec![0; pts.len()], vec![0; pts.len()]);
            let mut scratch = Vec::with_capacity(pts.len());
            let centres = pts.iter().copied().chain(std::iter::once(centre));
            for c in centres {
                let n = metric(&pts, c, &Space::PLANAR, r_m, None, &mut want);
                let m = metric_in_grid(&grid, &pts, c, &Space::PLANAR, r_m, None, &mut scratch, &mut got);
                prop_assert_eq!(&want[..n], &got[..m]);
            }
        }
    }

    #[test]
    fn a_pose_of_1e21_m_is_a_neighbour_only_of_itself() {
        // The probe's case: grid.rs indexed out of bounds (the cell count wrapped a usize).
        let pts = [[0.0, 0.0, 0.0], [1e21, 0.0, 0.0], [0.5, 0.0, 0.0]];
        let mut grid = Grid2::with_capacity(3);
        grid.rebuild(pts.iter().map(|p| [p[0], p[1]]), 1.0);
        let (mut out, mut scratch) = ([0; 3], Vec::with_capacity(3));
        let n = metric_in_grid(
            &grid,
            &pts,
            pts[0],
            &Space::PLANAR,
            1.0,
            None,
            &mut scratch,
            &mut out,
        );
        assert_eq!(&out[..n], &[0, 2]);
        let n = metric_in_grid(
            &grid,
            &pts,
            pts[1],
            &Space::PLANAR,
            1.0,
            Some(1),
            &mut scratch,
            &mut out,
        );
        assert_eq!(n, 0);
    }
}
