//! Splitting a long tape into functions ("chunks") compiled in parallel,
//! and the registers that cross a chunk boundary through the spill buffer.

use crate::ir::tape::{Inst, Reg, Tape};
use rustc_hash::FxHashMap;

/// A contiguous piece of a tape compiled as one function, and the
/// registers it receives from earlier chunks / hands to later ones through
/// the spill buffer (register → spill index).
pub(super) struct Chunk {
    pub(super) range: std::ops::Range<usize>,
    pub(super) live_in: FxHashMap<Reg, u32>,
    pub(super) live_out: FxHashMap<Reg, u32>,
}

/// Splits a tape into chunks of at most `chunk_len` instructions and
/// assigns spill-buffer indices to the registers used in a later chunk
/// than the one defining them. Returns the chunks and the spill count.
pub(super) fn plan_chunks(tape: &Tape, chunk_len: usize) -> (Vec<Chunk>, u32) {
    let insts = tape.insts();
    let n = insts.len();
    let chunk_len = chunk_len.max(1);
    let n_chunks = n.div_ceil(chunk_len).max(1);
    let mut chunks: Vec<Chunk> = (0..n_chunks)
        .map(|c| Chunk {
            range: c * chunk_len..((c + 1) * chunk_len).min(n),
            live_in: FxHashMap::default(),
            live_out: FxHashMap::default(),
        })
        .collect();
    if n_chunks == 1 {
        return (chunks, 0);
    }
    const NONE: u32 = u32::MAX;
    let mut def_chunk = vec![NONE; tape.num_regs()];
    let mut spill = vec![NONE; tape.num_regs()];
    let mut n_spill = 0u32;
    for c in 0..n_chunks {
        for inst in &insts[chunks[c].range.clone()] {
            for u in uses(inst).into_iter().flatten() {
                let dc = def_chunk.get(u as usize).copied().unwrap_or(NONE);
                if dc == NONE || dc as usize == c {
                    continue;
                }
                let k = &mut spill[u as usize];
                if *k == NONE {
                    *k = n_spill;
                    n_spill += 1;
                    chunks[dc as usize].live_out.insert(u, *k);
                }
                let k = *k;
                chunks[c].live_in.insert(u, k);
            }
            if let Some(d) = inst.dst()
                && let Some(cell) = def_chunk.get_mut(d as usize)
            {
                *cell = c as u32;
            }
        }
    }
    (chunks, n_spill)
}

/// The registers an instruction reads.
fn uses(inst: &Inst) -> [Option<Reg>; 3] {
    match *inst {
        Inst::Load { .. } | Inst::LoadBool { .. } | Inst::Const { .. } | Inst::ConstBool { .. } => {
            [None; 3]
        }
        Inst::Unary { a, .. }
        | Inst::PowI { a, .. }
        | Inst::Not { a, .. }
        | Inst::ToBool { a, .. }
        | Inst::FromBool { a, .. } => [Some(a), None, None],
        Inst::Spline { x, .. } => [Some(x), None, None],
        Inst::Store { src, .. } => [Some(src), None, None],
        Inst::Binary { a, b, .. }
        | Inst::Cmp { a, b, .. }
        | Inst::And { a, b, .. }
        | Inst::Or { a, b, .. } => [Some(a), Some(b), None],
        Inst::Select { cond, a, b, .. } => [Some(cond), Some(a), Some(b)],
    }
}
