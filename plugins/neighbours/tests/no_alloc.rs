//! The selectors allocate nothing.

use coflyers_neighbours::{Space, field_of_view, metric, topological};
use coflyers_testkit::{CountingAllocator, SplitMix64, allocations};

#[global_allocator]
static GLOBAL: CountingAllocator = CountingAllocator;

#[test]
fn selectors_do_not_allocate() {
    let mut r = SplitMix64(9);
    let pts: Vec<[f64; 3]> = (0..500)
        .map(|_| {
            [
                r.uniform(0.0, 20.0),
                r.uniform(0.0, 20.0),
                r.uniform(0.0, 2.0),
            ]
        })
        .collect();
    let mut out = vec![0u32; 500];
    let mut dist = vec![0.0; 500];
    let before = allocations();
    let mut total = 0;
    for i in 0..500 {
        let n = metric(&pts, pts[i], &Space::SPATIAL, 3.0, Some(i), &mut out);
        total += field_of_view(
            &pts,
            pts[i],
            [1.0, 0.0, 0.0],
            &Space::SPATIAL,
            2.0,
            &mut out,
            n,
        );
        total += topological(
            &pts,
            pts[i],
            &Space::PLANAR,
            7,
            Some(i),
            &mut dist,
            &mut out,
        );
    }
    assert_eq!(allocations() - before, 0);
    assert!(total > 3500);
}
