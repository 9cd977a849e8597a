//! A corpus of damaged tables: every reader (the Rust one, with or without
//! std, and the C one) must reject every file in it.

use lanecast::format::{HEADER_LEN, Table};

/// Re-seals a modified header so that its CRC matches again.
pub fn reseal(b: &mut [u8]) {
    let crc = crc32fast::hash(&b[..164]);
    b[164..168].copy_from_slice(&crc.to_le_bytes());
}

/// Re-seals the payload CRC (and then the header) after changing the payload.
pub fn reseal_payload(b: &mut [u8], payload_offset: usize) {
    let crc = crc32fast::hash(&b[payload_offset..]);
    b[156..160].copy_from_slice(&crc.to_le_bytes());
    reseal(b);
}

fn reseal_provenance(b: &mut [u8], len: usize) {
    let crc = crc32fast::hash(&b[HEADER_LEN..HEADER_LEN + len]);
    b[152..156].copy_from_slice(&crc.to_le_bytes());
    reseal(b);
}

/// Damaged variants of `t` (which must be valid, with a payload of at least
/// 12 bytes), each with a name saying what was done.
pub fn damaged(t: &Table) -> Vec<(String, Vec<u8>)> {
    let full = t.bytes();
    let h = t.header().clone();
    let (p_off, p_len) = (h.payload_offset as usize, h.payload_len as usize);
    let prov_len = h.provenance_len as usize;
    let mut out: Vec<(String, Vec<u8>)> = Vec::new();
    let mut edit = |name: String, f: &dyn Fn(&mut Vec<u8>)| {
        let mut b = full.to_vec();
        f(&mut b);
        out.push((name, b));
    };
    for at in 0..HEADER_LEN {
        edit(format!("header flip {at}"), &|b| b[at] ^= 0x5a);
    }
    for at in HEADER_LEN..HEADER_LEN + prov_len {
        edit(format!("provenance flip {at}"), &|b| b[at] ^= 0x01);
    }
    for k in 0..64 {
        let at = p_off + (k * 7919) % p_len;
        edit(format!("payload flip {at}"), &|b| b[at] ^= 1 << (k % 8));
    }
    type Edit = Box<dyn Fn(&mut Vec<u8>)>;
    let resealed: Vec<(&str, Edit)> = vec![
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
            "infinite mu",
            Box::new(|b| b[16..24].copy_from_slice(&f64::INFINITY.to_le_bytes())),
        ),
        (
            "negative sigma",
            Box::new(|b| b[32..40].copy_from_slice(&(-1.0f64).to_le_bytes())),
        ),
        (
            "d beyond 1",
            Box::new(|b| b[56..64].copy_from_slice(&0.5f64.to_le_bytes())),
        ),
        ("encoding 9", Box::new(|b| b[76] = 9)),
        // An encoding with another entry size (4 → unorm16, 2 or 1 → f32).
        (
            "encoding size mismatch",
            Box::new(|b| b[76] = if b[76] == 0 || b[76] == 3 { 2 } else { 0 }),
        ),
        (
            "samples 0",
            Box::new(|b| b[80..88].copy_from_slice(&0u64.to_le_bytes())),
        ),
        (
            "path end beyond samples",
            Box::new(|b| b[96..104].copy_from_slice(&u64::MAX.to_le_bytes())),
        ),
        ("partial range, not counts", Box::new(|b| b[88] = 1)),
        ("rng 7", Box::new(|b| b[112] = 7)),
        ("reserved 116", Box::new(|b| b[116] = 1)),
        ("reserved 160", Box::new(|b| b[160] = 1)),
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
    for (name, f) in resealed {
        edit(format!("resealed: {name}"), &|b| {
            f(b);
            reseal(b);
        });
    }
    // Bad bytes under valid CRCs.
    if HEADER_LEN + prov_len < p_off {
        edit("nonzero padding".into(), &|b| {
            b[HEADER_LEN + prov_len] = 1;
            reseal(b)
        });
    }
    if prov_len > 0 {
        edit("provenance not UTF-8".into(), &|b| {
            b[HEADER_LEN] = 0xff;
            reseal_provenance(b, prov_len)
        });
    }
    let entry = t.header().encoding.entry_size();
    let bad_value: Option<Vec<u8>> = match t.header().encoding.name() {
        "f32" => Some(1.5f32.to_le_bytes().to_vec()),
        "f16" => Some(half::f16::from_f32(-0.5).to_le_bytes().to_vec()),
        "counts" => Some((h.path_count() as u32 + 1).to_le_bytes().to_vec()),
        _ => None,
    };
    if let Some(v) = bad_value {
        edit("value out of range".into(), &|b| {
            b[p_off + entry..p_off + 2 * entry].copy_from_slice(&v);
            reseal_payload(b, p_off)
        });
    }
    for len in 0..full.len() {
        out.push((format!("truncated to {len}"), full[..len].to_vec()));
    }
    let mut longer = full.to_vec();
    longer.push(0);
    out.push(("one byte too long".into(), longer));
    out
}
