//! Assertions on error chains (`source()`), shared by the error tests of
//! the workspace's crates.

use std::error::Error;

/// The messages of `e` and of each of its sources, outermost first.
pub fn causes(e: &(dyn Error + 'static)) -> Vec<String> {
    let mut out = vec![e.to_string()];
    let mut c = e.source();
    while let Some(s) = c {
        out.push(s.to_string());
        c = s.source();
    }
    out
}

/// No message of lanecast's (the outermost `ours` levels) repeats the text
/// of its source (a chain printer would print it twice). Other crates'
/// errors further down are theirs.
/// Asserts that `e` has more than `ours` levels and that none of its
/// first `ours` messages repeats its source's.
pub fn assert_no_repeats_in(e: &(dyn Error + 'static), ours: usize) {
    let c = causes(e);
    assert!(c.len() > ours, "{c:?} has fewer than {} levels", ours + 1);
    for w in c.windows(2).take(ours) {
        assert!(
            !w[0].contains(&w[1]),
            "{:?} repeats its source {:?}",
            w[0],
            w[1]
        );
    }
}

/// [`assert_no_repeats_in`] for one level.
pub fn assert_no_repeats(e: &(dyn Error + 'static)) {
    assert_no_repeats_in(e, 1)
}
