//! The table artifact: round trips, and rejection of every kind of damage.

use crate::common::corpus::{reseal, reseal_payload};
use lanecast::format::{Encoding, FormatError, HEADER_LEN, Table, TableView, write_atomic};
use lanecast::generator::{Control, Counts, Workload, cpu};
use lanecast::grid::Grid;

fn small_counts() -> Counts {
    let work = Workload {
        grid: Grid::parse_spec("mu=-2:1:0.5;sigma=0:1:0.25;d=0:1:0.125").unwrap(),
        seed: 3,
        paths: 0..4000,
    };
    cpu::generate(&work, 1, &Control::new()).unwrap()
}

fn small_table(encoding: Encoding) -> Table {
    Table::from_counts(&small_counts(), 4000, encoding, "{\"test\": true}").unwrap()
}

#[test]
fn round_trip_every_encoding() {
    let counts = small_counts();
    for enc in [
        Encoding::F32,
        Encoding::F16,
        Encoding::Unorm16,
        Encoding::Counts,
    ] {
        let t = Table::from_counts(&counts, 4000, enc, "{}").unwrap();
        let back = Table::from_bytes(t.bytes().to_vec()).unwrap();
        let v = back.view();
        assert_eq!(v.header().encoding, enc);
        assert_eq!(v.grid(), &counts.grid);
        assert_eq!(v.header().seed, 3);
        assert_eq!(v.provenance(), "{}");
        let tol = enc.max_quantisation_error();
        for (i, &c) in counts.data.iter().enumerate() {
            let p = f64::from(c) / 4000.0;
            assert!(
                (v.get_flat(i) - p).abs() <= tol,
                "{enc:?} entry {i}: {} vs {p}",
                v.get_flat(i)
            );
            if enc == Encoding::Counts {
                assert_eq!(v.count_flat(i), Some(c));
            }
        }
        v.check_monotone().unwrap();
        assert_eq!(v.payload().len() % enc.entry_size(), 0);
        assert_eq!(v.header().payload_offset % 16, 0);
    }
}

#[test]
fn zero_copy_slices_match_the_entries() {
    let t = small_table(Encoding::Unorm16);
    // A Vec<u8> may be misaligned for u16; copy into u64 storage to get alignment.
    let mut words = vec![0u64; t.bytes().len().div_ceil(8)];
    bytemuck::cast_slice_mut::<u64, u8>(&mut words)[..t.bytes().len()].copy_from_slice(t.bytes());
    let bytes = &bytemuck::cast_slice::<u64, u8>(&words)[..t.bytes().len()];
    let v = TableView::parse(bytes).unwrap();
    let s = v.as_u16_slice().expect("aligned little-endian payload");
    for (i, &u) in s.iter().enumerate() {
        assert_eq!(lanecast::format::decode_unorm16(u), v.get_flat(i));
    }
    assert!(v.as_u32_slice().is_none());
}

#[test]
fn unorm16_rounds_exactly() {
    use lanecast::format::unorm16;
    assert_eq!(unorm16(0, 7), 0);
    assert_eq!(unorm16(7, 7), 65535);
    assert_eq!(unorm16(1, 2), 32768); // 32767.5 rounds up
    for c in 0..=1000u32 {
        let want = (f64::from(c) / 1000.0 * 65535.0).round() as u16;
        assert_eq!(unorm16(c, 1000), want, "count {c}");
    }
}

#[test]
fn every_header_byte_flip_is_rejected() {
    let t = small_table(Encoding::Unorm16);
    for at in 0..HEADER_LEN {
        let mut b = t.bytes().to_vec();
        b[at] ^= 0x5a;
        let err = TableView::parse(&b).expect_err(&format!("flip at {at} accepted"));
        let ok = match at {
            0..8 => err == FormatError::BadMagic,
            8..12 => matches!(err, FormatError::UnknownVersion(_)),
            _ => matches!(err, FormatError::CrcMismatch { part: "header", .. }),
        };
        assert!(ok, "flip at {at}: wrong error {err:?}");
    }
}

#[test]
fn payload_and_provenance_flips_are_rejected() {
    let t = small_table(Encoding::F32);
    let h = t.header().clone();
    let mut state = 0x1234_5678u32;
    for _ in 0..200 {
        state ^= state << 13;
        state ^= state >> 17;
        state ^= state << 5;
        let at = h.payload_offset as usize + state as usize % h.payload_len as usize;
        let mut b = t.bytes().to_vec();
        b[at] ^= 1 << (state % 8);
        let err = TableView::parse(&b).unwrap_err();
        assert!(
            matches!(
                err,
                FormatError::CrcMismatch {
                    part: "payload",
                    ..
                }
            ),
            "payload flip at {at}: {err:?}"
        );
    }
    for at in HEADER_LEN..HEADER_LEN + h.provenance_len as usize {
        let mut b = t.bytes().to_vec();
        b[at] ^= 0x01;
        let err = TableView::parse(&b).unwrap_err();
        assert!(
            matches!(
                err,
                FormatError::CrcMismatch {
                    part: "provenance",
                    ..
                }
            ),
            "flip at {at}: {err:?}"
        );
    }
}

#[test]
fn every_truncation_is_rejected() {
    let t = small_table(Encoding::Unorm16);
    let full = t.bytes();
    for len in 0..full.len() {
        let err =
            TableView::parse(&full[..len]).expect_err(&format!("truncation to {len} accepted"));
        assert!(
            matches!(err, FormatError::Truncated { .. }),
            "truncated to {len}: {err:?}"
        );
    }
    let mut longer = full.to_vec();
    longer.push(0);
    assert!(matches!(
        TableView::parse(&longer),
        Err(FormatError::Inconsistent(_))
    ));
}

/// A named change to a table's bytes.
type Edit = Box<dyn Fn(&mut Vec<u8>)>;

#[test]
fn inconsistent_headers_are_rejected_even_with_a_valid_crc() {
    let t = small_table(Encoding::Unorm16);
    let cases: Vec<(&str, Edit)> = vec![
        (
            "mu count 0",
            Box::new(|b| b[64..68].copy_from_slice(&0u32.to_le_bytes())),
        ),
        ("d count + 1", Box::new(|b| b[72] += 1)),
        (
            "nan step",
            Box::new(|b| b[24..32].copy_from_slice(&f64::NAN.to_le_bytes())),
        ),
        (
            "negative sigma",
            Box::new(|b| b[32..40].copy_from_slice(&(-1.0f64).to_le_bytes())),
        ),
        ("encoding 9", Box::new(|b| b[76] = 9)),
        ("encoding f32 (size mismatch)", Box::new(|b| b[76] = 0)),
        (
            "samples 0",
            Box::new(|b| b[80..88].copy_from_slice(&0u64.to_le_bytes())),
        ),
        (
            "path end beyond samples",
            Box::new(|b| b[96..104].copy_from_slice(&5000u64.to_le_bytes())),
        ),
        ("rng 7", Box::new(|b| b[112] = 7)),
        ("reserved", Box::new(|b| b[116] = 1)),
        ("provenance offset", Box::new(|b| b[120] = 0)),
        (
            "huge provenance",
            Box::new(|b| b[128..136].copy_from_slice(&u64::MAX.to_le_bytes())),
        ),
        ("payload offset", Box::new(|b| b[136] += 16)),
        (
            "payload len",
            Box::new(|b| b[144..152].copy_from_slice(&u64::MAX.to_le_bytes())),
        ),
        ("header len", Box::new(|b| b[12] = 0)),
    ];
    for (name, f) in cases {
        let mut b = t.bytes().to_vec();
        f(&mut b);
        reseal(&mut b);
        let err = TableView::parse(&b).expect_err(name);
        assert!(
            matches!(
                err,
                FormatError::Inconsistent(_) | FormatError::Truncated { .. }
            ),
            "{name}: {err:?}"
        );
    }
}

#[test]
fn out_of_range_values_are_rejected() {
    let t = small_table(Encoding::F32);
    let off = t.header().payload_offset as usize;
    for bad in [f32::NAN, -0.25, 1.5, f32::INFINITY] {
        let mut b = t.bytes().to_vec();
        b[off + 8..off + 12].copy_from_slice(&bad.to_le_bytes());
        reseal_payload(&mut b, off);
        let err = TableView::parse(&b).unwrap_err();
        assert!(
            matches!(err, FormatError::BadValue { index: 2, .. }),
            "{bad}: {err:?}"
        );
    }
    // A count above the number of paths.
    let t = small_table(Encoding::Counts);
    let off = t.header().payload_offset as usize;
    let mut b = t.bytes().to_vec();
    b[off..off + 4].copy_from_slice(&4001u32.to_le_bytes());
    reseal_payload(&mut b, off);
    assert!(matches!(
        TableView::parse(&b),
        Err(FormatError::BadValue { index: 0, .. })
    ));
}

#[test]
fn random_garbage_never_panics() {
    let t = small_table(Encoding::F16);
    let mut state = 0x9e37_79b9_7f4a_7c15u64;
    for len in [0usize, 7, 8, 100, 167, 168, 300, t.bytes().len()] {
        for _ in 0..300 {
            let mut b = t.bytes()[..len.min(t.bytes().len())].to_vec();
            for x in b.iter_mut() {
                state = state
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1);
                if (state >> 60) == 0 {
                    *x = (state >> 32) as u8;
                }
            }
            let _ = TableView::parse(&b);
        }
    }
}

#[test]
fn atomic_write_replaces_and_leaves_no_temporary() {
    let dir = crate::common::scratch::Scratch::new("format-test");
    let path = dir.join("t.lct");
    let t = small_table(Encoding::Unorm16);
    t.write_atomic(&path).unwrap();
    write_atomic(&path, t.bytes()).unwrap();
    let back = Table::load(&path).unwrap();
    assert_eq!(back.bytes(), t.bytes());
    let names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name())
        .collect();
    assert_eq!(names.len(), 1, "left behind: {names:?}");
    // Writing into a missing folder fails and creates nothing.
    assert!(write_atomic(&dir.join("missing/t.lct"), t.bytes()).is_err());
}
