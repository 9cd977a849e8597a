//! Counts the operations per headway of the GPU walk from the compiled
//! SPIR-V (naga, the compiler wgpu uses), for the performance model in
//! docs/BENCHMARKS.md:
//!
//! ```sh
//! cargo run --release --example shader_cost [-- int64|emulated]
//! ```
//!
//! The shader is assembled as the generator assembles it (math, the mul-hi
//! variant, Philox, the generator) and written as SPIR-V. Each value
//! instruction counts once per component (a `vec2<u32>` add is two integer
//! operations); loads, stores, access chains and atomics count as memory;
//! branches, labels, merges and calls as control; composite moves and
//! bitcasts as free. Per headway the walk executes:
//!
//! * the outer loop of `walk_block` once (its blocks minus the inner loop's
//!   body, which runs once per window crossing, and minus the block that
//!   fetches a new normal block, which runs every fourth headway);
//! * `exp_p` once, with its callees;
//! * a quarter of `normals_of` → `path_normals` (one Philox4x32-10 block,
//!   its 10 rounds counted 10 times, and four Box–Muller normals), when the
//!   normals are computed rather than read from the cache.

use std::collections::HashMap;

const MATH: &str = include_str!("../shaders/math.wgsl");
const MULHI_INT64: &str = include_str!("../shaders/mulhi_int64.wgsl");
const MULHI_EMULATED: &str = include_str!("../shaders/mulhi_emulated.wgsl");
const PHILOX: &str = include_str!("../shaders/philox.wgsl");
const GENERATE: &str = include_str!("../shaders/generate.wgsl");

/// Operation counts by class. Memory is split by where the pointer points:
/// function variables (naga writes every `var`/`let` through one; drivers
/// keep them in registers), uniform (the fence's zero, the parameters),
/// storage buffers and workgroup memory.
#[derive(Clone, Copy, Debug, Default)]
struct Cost {
    int: f64,
    float: f64,
    memory: f64,
    local: f64,
    uniform: f64,
    control: f64,
}

impl Cost {
    fn add(&mut self, o: Cost, times: f64) {
        self.int += o.int * times;
        self.float += o.float * times;
        self.memory += o.memory * times;
        self.local += o.local * times;
        self.uniform += o.uniform * times;
        self.control += o.control * times;
    }
    fn alu(&self) -> f64 {
        self.int + self.float
    }
}

/// One basic block: its cost, the functions it calls, whether it heads a
/// loop (with its merge label), and its label.
#[derive(Clone, Debug, Default)]
struct Block {
    label: u32,
    cost: Cost,
    calls: Vec<u32>,
    loop_merge: Option<u32>,
    atomics: usize,
}

fn main() {
    let int64 = std::env::args().nth(1).as_deref() != Some("emulated");
    let mulhi = if int64 { MULHI_INT64 } else { MULHI_EMULATED };
    let source = [MATH, mulhi, PHILOX, GENERATE].join("\n");
    let module = naga::front::wgsl::parse_str(&source).expect("the shaders parse");
    let info = naga::valid::Validator::new(
        naga::valid::ValidationFlags::all(),
        naga::valid::Capabilities::all(),
    )
    .validate(&module)
    .expect("the shaders validate");
    // DEBUG: OpName for every function, which the counts go by.
    let mut options = naga::back::spv::Options::default();
    options.flags |= naga::back::spv::WriterFlags::DEBUG;
    let words = naga::back::spv::write_vec(&module, &info, &options, None).expect("SPIR-V out");

    // Pass 1: names, vector widths, GLSL.std.450 instructions.
    let mut names: HashMap<u32, String> = HashMap::new();
    let mut width: HashMap<u32, f64> = HashMap::new();
    // Storage class of every pointer (OpVariable, then access chains).
    let mut class: HashMap<u32, u32> = HashMap::new();
    let mut i = 5;
    while i < words.len() {
        let (n, op) = ((words[i] >> 16) as usize, words[i] & 0xffff);
        let w = &words[i..i + n];
        match op {
            5 => {
                let bytes: Vec<u8> = w[2..]
                    .iter()
                    .flat_map(|x| x.to_le_bytes())
                    .take_while(|&b| b != 0)
                    .collect();
                names.insert(w[1], String::from_utf8_lossy(&bytes).into_owned());
            }
            23 => {
                width.insert(w[1], f64::from(w[3]));
            }
            59 => {
                class.insert(w[2], w[3]);
            }
            65 | 66 => {
                if let Some(&c) = class.get(&w[3]) {
                    class.insert(w[2], c);
                }
            }
            _ => {}
        }
        i += n;
    }

    // Pass 2: functions as lists of blocks.
    let mut functions: HashMap<String, Vec<Block>> = HashMap::new();
    let mut current: Option<(String, Vec<Block>)> = None;
    let mut i = 5;
    while i < words.len() {
        let (n, op) = ((words[i] >> 16) as usize, words[i] & 0xffff);
        let w = &words[i..i + n];
        i += n;
        match op {
            54 => current = Some((names.get(&w[2]).cloned().unwrap_or_default(), Vec::new())),
            56 => {
                if let Some((name, blocks)) = current.take() {
                    functions.insert(name, blocks);
                }
            }
            248 => {
                if let Some((_, blocks)) = current.as_mut() {
                    blocks.push(Block {
                        label: w[1],
                        ..Block::default()
                    });
                }
            }
            _ => {
                let Some((_, blocks)) = current.as_mut() else {
                    continue;
                };
                let Some(b) = blocks.last_mut() else { continue };
                // Components of the result type (w[1] for value instructions).
                let lanes = w.get(1).and_then(|t| width.get(t)).copied().unwrap_or(1.0);
                match op {
                    // float arithmetic, conversions, comparisons
                    109..=112
                    | 127
                    | 129
                    | 131
                    | 133
                    | 136
                    | 140
                    | 141
                    | 142
                    | 148
                    | 156
                    | 157
                    | 180..=191 => b.cost.float += lanes,
                    // integer arithmetic, bit operations, comparisons, logic, select
                    113
                    | 114
                    | 126
                    | 128
                    | 130
                    | 132
                    | 134
                    | 135
                    | 137..=139
                    | 149..=152
                    | 164..=179
                    | 194..=200 => b.cost.int += lanes,
                    // GLSL.std.450: float min/max/clamp/floor/fma, integer min/max/clamp
                    12 => match w.get(4) {
                        Some(38 | 39 | 41 | 42 | 44 | 45) => b.cost.int += lanes,
                        _ => b.cost.float += lanes,
                    },
                    61 | 62 => {
                        // OpLoad's pointer is word 3, OpStore's word 1.
                        let ptr = if op == 61 { w[3] } else { w[1] };
                        match class.get(&ptr) {
                            Some(7) | Some(6) => b.cost.local += 1.0,
                            Some(2) => b.cost.uniform += 1.0,
                            _ => b.cost.memory += 1.0,
                        }
                    }
                    65 | 66 => {} // address arithmetic, folded into the access
                    227..=242 => {
                        b.cost.memory += 1.0;
                        b.atomics += 1;
                    }
                    57 => {
                        b.cost.control += 1.0;
                        b.calls.push(w[3]);
                    }
                    246 => {
                        b.cost.control += 1.0;
                        b.loop_merge = Some(w[1]);
                    }
                    245 | 247 | 249..=254 => b.cost.control += 1.0,
                    _ => {} // composites, bitcasts, copies: moves
                }
            }
        }
    }

    // Inclusive cost of a function: every block once, except loop bodies,
    // which count `trips` times (Philox's ten rounds; no other loop is on
    // the per-headway path outside walk_block).
    fn inclusive(
        name: &str,
        f: &HashMap<String, Vec<Block>>,
        names: &HashMap<u32, String>,
    ) -> Cost {
        let blocks = &f[name];
        let mut c = Cost::default();
        let mut trips = 1.0;
        let mut merge = None;
        for b in blocks {
            if Some(b.label) == merge {
                trips = 1.0;
                merge = None;
            }
            if let Some(m) = b.loop_merge {
                merge = Some(m);
                trips = if name == "philox4x32_10" { 10.0 } else { 1.0 };
            }
            c.add(b.cost, trips);
            for callee in &b.calls {
                c.add(inclusive(&names[callee], f, names), trips);
            }
        }
        c
    }

    // walk_block: the outer loop's blocks, minus the inner loop's body and
    // the block that calls normals_of (1 in 4 headways).
    let walk = &functions["walk_block"];
    let outer = walk
        .iter()
        .position(|b| b.loop_merge.is_some())
        .expect("the outer loop");
    let outer_merge = walk[outer].loop_merge.unwrap();
    let mut glue = Cost::default();
    let mut inner_merge = None;
    let mut in_inner_body = false;
    for b in &walk[outer..] {
        if b.label == outer_merge {
            break;
        }
        if Some(b.label) == inner_merge {
            in_inner_body = false;
            inner_merge = None;
        }
        if in_inner_body {
            continue;
        }
        let calls_normals = b.calls.iter().any(|c| names[c] == "normals_of");
        if calls_normals {
            continue;
        }
        if b.label != walk[outer].label
            && let Some(m) = b.loop_merge
        {
            // The inner loop's header runs every headway; its body does not.
            inner_merge = Some(m);
            in_inner_body = true;
        }
        glue.add(b.cost, 1.0);
        for callee in &b.calls {
            glue.add(inclusive(&names[callee], &functions, &names), 1.0);
        }
    }
    let exp = inclusive("exp_p", &functions, &names);
    let normals = inclusive("path_normals", &functions, &names);
    let philox = inclusive("philox4x32_10", &functions, &names);
    let show = |what: &str, c: &Cost| {
        println!(
            "{what:<38} int {:>6.1}  float {:>6.1}  ALU {:>6.1} | memory {:>5.2}  uniform {:>5.1}  function vars {:>5.1}  control {:>5.1}",
            c.int,
            c.float,
            c.alu(),
            c.memory,
            c.uniform,
            c.local,
            c.control,
        );
    };
    println!(
        "SPIR-V from naga 30 ({} words), mul-hi {}",
        words.len(),
        if int64 { "int64" } else { "emulated" }
    );
    show("walk loop glue (per headway)", &glue);
    show("exp_p (per headway)", &exp);
    show("path_normals (per 4 headways)", &normals);
    show("  of which philox4x32_10", &philox);
    let mut computed = glue;
    computed.add(exp, 1.0);
    computed.add(normals, 0.25);
    let mut cached = glue;
    cached.add(exp, 1.0);
    cached.memory += 0.25; // one vec4 load of the cache per four headways
    show("per headway, normals computed", &computed);
    show("per headway, normals from the cache", &cached);
}
