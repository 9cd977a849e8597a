//! Coverage-guided fuzzing of the table reader: any byte string is either
//! rejected with an error or yields a table whose every accessor works.
#![no_main]

use lanecast::format::{Table, TableView};
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let view = TableView::parse(data);
    let owned = Table::from_bytes(data.to_vec());
    // Both readers agree on what is valid.
    assert_eq!(view.is_ok(), owned.is_ok());
    if let Ok(v) = view {
        let n = v.grid().entries() as usize;
        assert!(n > 0);
        for i in [0, n / 2, n - 1] {
            let p = v.get_flat(i);
            assert!((0.0..=1.0).contains(&p));
        }
        let _ = v.check_monotone();
        let _ = v.counts();
        let _ = v.as_u16_slice();
        let _ = lanecast::interp::lookup(&v, -1.0, 0.5, 0.5);
        let _ = lanecast::interp::lookup(&v, 100.0, 100.0, 1.0);
        assert_eq!(owned.unwrap().view().payload(), v.payload());
    }
});
