//! Scheduling an expression DAG into per-stage straight-line tapes over one
//! flat f64 data buffer.
//!
//! A compiled model runs in stages (position-, velocity-, acceleration-
//! dependent …) on the same `&mut [f64]` buffer, whose layout the caller
//! owns: `Node::Input(slot)` reads `data[slot]`, and each stage stores its
//! outputs into the slots the caller names.
//!
//! Guarantees of [`schedule`]:
//! - Stages run in order; running stage k assumes stages 0..k ran since the
//!   inputs last changed. [`schedule_with_reuse`] relaxes this per stage:
//!   an on-demand stage ([`StageReuse::OutputsOf`]) relies only on stages
//!   0..p, reads only what they store anyway (their outputs and the carries
//!   other stages asked for) and recomputes the rest, so it adds no
//!   instruction to the stages before it and may be skipped.
//! - Nothing is computed twice: a non-trivial node (not a constant, not an
//!   input) is computed in the first stage that needs it; if a later stage
//!   needs it too, the computing stage stores it into a *carry slot*
//!   (allocated from `carry_base` upward) right after computing it, and the
//!   later stage loads it from there.
//! - Only nodes reachable from a stage's outputs are scheduled in it.
//! - Each tape is straight-line SSA over virtual registers: every register
//!   is written by exactly one instruction, before any use. Instructions
//!   are in DFS post-order from the outputs, with constants and loads
//!   emitted at their first use and stores right after the stored value is
//!   computed, which keeps live ranges (register pressure) short.
//! - Registers are typed: numeric (f64) or boolean. Booleans are stored to
//!   the buffer as 1.0/0.0 and a carried boolean is reloaded as
//!   `data[slot] != 0`.

use crate::ir::expr::{BinaryOp, CmpOp, ExprId, Graph, Node, UnaryOp, num};
use crate::spline::Spline;
use rustc_hash::FxHashMap;
use std::sync::Arc;

/// A virtual register of a tape.
pub type Reg = u32;

/// One tape instruction. `dst` registers are numbered in definition order
/// (the i-th defining instruction writes register i).
#[derive(Copy, Clone, Debug, PartialEq)]
pub enum Inst {
    /// `dst ← data[slot]` (numeric).
    Load { dst: Reg, slot: u32 },
    /// `dst ← data[slot] ≠ 0` (boolean, for a carried boolean).
    LoadBool { dst: Reg, slot: u32 },
    /// `dst ← value` (numeric).
    Const { dst: Reg, value: f64 },
    /// `dst ← value` (boolean).
    ConstBool { dst: Reg, value: bool },
    /// `dst ← op(a)`.
    Unary { dst: Reg, op: UnaryOp, a: Reg },
    /// `dst ← op(a, b)`.
    Binary {
        dst: Reg,
        op: BinaryOp,
        a: Reg,
        b: Reg,
    },
    /// `dst ← a^n` by [`num::powi`].
    PowI { dst: Reg, a: Reg, n: i32 },
    /// `dst ← op(a, b)` (boolean).
    Cmp { dst: Reg, op: CmpOp, a: Reg, b: Reg },
    /// `dst ← a ∧ b`.
    And { dst: Reg, a: Reg, b: Reg },
    /// `dst ← a ∨ b`.
    Or { dst: Reg, a: Reg, b: Reg },
    /// `dst ← ¬a`.
    Not { dst: Reg, a: Reg },
    /// `dst ← if cond { a } else { b }` (`a`, `b`, `dst` share one type).
    Select { dst: Reg, cond: Reg, a: Reg, b: Reg },
    /// `dst ← d^deriv s/dx^deriv (x)` for spline index `spline`.
    Spline {
        dst: Reg,
        spline: u32,
        deriv: u8,
        x: Reg,
    },
    /// `dst ← (a ≠ 0)`: a numeric value used as a boolean.
    ToBool { dst: Reg, a: Reg },
    /// `dst ← if a { 1.0 } else { 0.0 }`: a boolean used as a number.
    FromBool { dst: Reg, a: Reg },
    /// `data[slot] ← src`; a boolean register is stored as 1.0/0.0.
    Store { slot: u32, src: Reg },
}

impl Inst {
    /// The register this instruction defines, if any.
    pub fn dst(&self) -> Option<Reg> {
        match *self {
            Inst::Store { .. } => None,
            Inst::Load { dst, .. }
            | Inst::LoadBool { dst, .. }
            | Inst::Const { dst, .. }
            | Inst::ConstBool { dst, .. }
            | Inst::Unary { dst, .. }
            | Inst::Binary { dst, .. }
            | Inst::PowI { dst, .. }
            | Inst::Cmp { dst, .. }
            | Inst::And { dst, .. }
            | Inst::Or { dst, .. }
            | Inst::Not { dst, .. }
            | Inst::Select { dst, .. }
            | Inst::Spline { dst, .. }
            | Inst::ToBool { dst, .. }
            | Inst::FromBool { dst, .. } => Some(dst),
        }
    }

    /// Whether this instruction computes something (not a load, constant,
    /// store or type conversion).
    pub fn is_op(&self) -> bool {
        !matches!(
            self,
            Inst::Load { .. }
                | Inst::LoadBool { .. }
                | Inst::Const { .. }
                | Inst::ConstBool { .. }
                | Inst::Store { .. }
                | Inst::ToBool { .. }
                | Inst::FromBool { .. }
        )
    }
}

/// The outputs of one stage: each expression is stored into its data slot.
#[derive(Clone, Debug, Default)]
pub struct StageSpec {
    pub name: String,
    pub outputs: Vec<(ExprId, u32)>,
}

/// A straight-line SSA program for one stage.
#[derive(Clone, Debug)]
pub struct Tape {
    name: String,
    insts: Vec<Inst>,
    reg_is_bool: Vec<bool>,
}

impl Tape {
    /// The stage name from its [`StageSpec`].
    pub fn name(&self) -> &str {
        &self.name
    }

    /// Number of instructions.
    pub fn len(&self) -> usize {
        self.insts.len()
    }

    /// Whether the tape does nothing.
    pub fn is_empty(&self) -> bool {
        self.insts.is_empty()
    }

    /// The instructions in execution order.
    pub fn insts(&self) -> &[Inst] {
        &self.insts
    }

    /// Number of registers (= number of defining instructions).
    pub fn num_regs(&self) -> usize {
        self.reg_is_bool.len()
    }

    /// Whether register `r` holds a boolean.
    pub fn is_bool_reg(&self, r: Reg) -> bool {
        self.reg_is_bool[r as usize]
    }

    /// Number of computing instructions ([`Inst::is_op`]).
    pub fn op_count(&self) -> usize {
        self.insts.iter().filter(|i| i.is_op()).count()
    }

    /// Number of carry or output stores.
    pub fn store_count(&self) -> usize {
        self.insts
            .iter()
            .filter(|i| matches!(i, Inst::Store { .. }))
            .count()
    }
}

/// A scheduled multi-stage program.
#[derive(Clone, Debug)]
pub struct Program {
    /// One tape per [`StageSpec`], in order.
    pub stages: Vec<Tape>,
    /// The graph's splines; `Inst::Spline::spline` indexes this.
    pub splines: Arc<[Spline]>,
    /// Minimum length of the data buffer: covers every input and output
    /// slot and the carry region `carry_base .. carry_base + n_carry`.
    pub data_len: u32,
}

impl Program {
    /// Total number of instructions over all stages.
    pub fn len(&self) -> usize {
        self.stages.iter().map(Tape::len).sum()
    }

    /// Whether no stage has any instruction.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

const UNSET: u32 = u32::MAX;

/// Schedules the stages' outputs of `graph` into tapes (see the module
/// docs). Carry slots are allocated from `carry_base` upward.
///
/// Contract (checked with `assert!`, these are programming errors): no
/// input or output slot may fall inside the carry region, and a stage may
/// not store into a slot it also reads as an input (later stages may read
/// it).
pub fn schedule(graph: &Graph, stages: &[StageSpec], carry_base: u32) -> Program {
    let reuse = vec![StageReuse::Carried; stages.len()];
    schedule_with_reuse(graph, stages, &reuse, carry_base)
}

/// How a stage may use what earlier stages computed.
#[derive(Copy, Clone, PartialEq, Eq, Debug)]
pub enum StageReuse {
    /// Relies on every earlier stage: any value one of them computed is
    /// loaded, and stored into a carry slot for it if need be.
    Carried,
    /// Relies on stages `0..p` only (`p ≤` its own index) and asks nothing
    /// of them: it loads a value they computed only if they store it anyway
    /// (as an output, or as a carry for another stage), and recomputes the
    /// rest. An on-demand stage: the stages before it are the same
    /// instructions whether it exists or not, and it may run right after
    /// stage `p − 1`.
    OutputsOf(usize),
}

/// [`schedule`] with a [`StageReuse`] per stage (`reuse[k]` for stage k).
///
/// Panics (a programming error) if `reuse` has the wrong length or a
/// stage relies on itself or a later one.
pub fn schedule_with_reuse(
    graph: &Graph,
    stages: &[StageSpec],
    reuse: &[StageReuse],
    carry_base: u32,
) -> Program {
    assert_eq!(reuse.len(), stages.len(), "one reuse policy per stage");
    for (k, r) in reuse.iter().enumerate() {
        if let StageReuse::OutputsOf(p) = *r {
            assert!(p <= k, "stage {k} cannot rely on stage {p} or later ones");
        }
    }
    let n = graph.len();
    // The first output slot each node is stored to, and by which stage.
    let mut stored_as_output: FxHashMap<ExprId, (u32, u32)> = FxHashMap::default();
    for (k, spec) in stages.iter().enumerate() {
        for &(root, slot) in &spec.outputs {
            stored_as_output.entry(root).or_insert((k as u32, slot));
        }
    }
    // Per stage, nodes it loads from an earlier stage's output slot.
    let mut output_loads: Vec<FxHashMap<ExprId, u32>> = vec![FxHashMap::default(); stages.len()];
    // Pass 1: per stage, the DFS post-order of the nodes it needs, where a
    // node computed by an earlier stage it relies on is a leaf (a carry
    // load); each entry says whether the stage computes the node.
    let mut home = vec![UNSET; n];
    let mut visited = vec![UNSET; n];
    let mut carried = vec![false; n];
    let mut orders: Vec<Vec<(ExprId, bool)>> = Vec::with_capacity(stages.len());
    let mut stack: Vec<(ExprId, bool)> = Vec::new();
    for (k, spec) in stages.iter().enumerate() {
        let (relied_on, may_carry) = match reuse[k] {
            StageReuse::Carried => (k as u32, true),
            StageReuse::OutputsOf(p) => (p as u32, false),
        };
        let k = k as u32;
        let mut order = Vec::new();
        for &(root, _) in &spec.outputs {
            stack.push((root, false));
            while let Some((id, expanded)) = stack.pop() {
                let i = id.0 as usize;
                if expanded {
                    order.push((id, true));
                    continue;
                }
                // In a DAG a node seen again in this stage is already
                // finished (it cannot be its own ancestor).
                if visited[i] == k {
                    continue;
                }
                visited[i] = k;
                let node = graph.node(id);
                let earlier = home[i] != UNSET && home[i] < relied_on;
                let output_slot = match stored_as_output.get(&id) {
                    Some(&(s, slot)) if s < relied_on => Some(slot),
                    _ => None,
                };
                if matches!(node, Node::Const(_) | Node::Input(_)) {
                    order.push((id, false));
                } else if earlier && (may_carry || carried[i]) {
                    carried[i] = true;
                    order.push((id, false));
                } else if let (false, Some(slot)) = (may_carry, output_slot) {
                    output_loads[k as usize].insert(id, slot);
                    order.push((id, false));
                } else {
                    // New, or first computed by a stage this one may not
                    // load it from (then computed again here).
                    if home[i] == UNSET {
                        home[i] = k;
                    }
                    stack.push((id, true));
                    // Reversed so the first operand is scheduled first.
                    let ops: Vec<ExprId> = node.operands().collect();
                    for &o in ops.iter().rev() {
                        if visited[o.0 as usize] != k {
                            stack.push((o, false));
                        }
                    }
                }
            }
        }
        orders.push(order);
    }

    // Carry slots, in order of computation.
    let mut carry_slot = vec![UNSET; n];
    let mut n_carry: u32 = 0;
    for (k, order) in orders.iter().enumerate() {
        for &(id, computes) in order {
            let i = id.0 as usize;
            if computes && carried[i] && home[i] == k as u32 {
                carry_slot[i] = carry_base
                    .checked_add(n_carry)
                    .expect("carry region overflows the u32 slot space");
                n_carry += 1;
            }
        }
    }
    let carry_end = carry_base + n_carry;
    let in_carry = |s: u32| s >= carry_base && s < carry_end;

    // Pass 2: emit instructions.
    let mut max_slot_end = carry_end;
    let mut emitter = Emitter {
        graph,
        stage: 0,
        reg: vec![UNSET; n],
        reg_stage: vec![UNSET; n],
        converted: FxHashMap::default(),
        insts: Vec::new(),
        reg_is_bool: Vec::new(),
        home: &home,
        carry_slot: &carry_slot,
        output_loads: &output_loads,
        inputs_read: Vec::new(),
    };
    let mut tapes = Vec::with_capacity(stages.len());
    for (k, (spec, order)) in stages.iter().zip(&orders).enumerate() {
        emitter.start_stage(k as u32);
        let mut out_slots: FxHashMap<ExprId, Vec<u32>> = FxHashMap::default();
        for &(root, slot) in &spec.outputs {
            assert!(
                !in_carry(slot),
                "stage '{}': output slot {slot} lies in the carry region {carry_base}..{carry_end}",
                spec.name
            );
            max_slot_end = max_slot_end.max(slot + 1);
            out_slots.entry(root).or_default().push(slot);
        }
        for &(id, computed_here) in order {
            let i = id.0 as usize;
            if computed_here {
                let r = emitter.compute(id);
                if carried[i] && home[i] == k as u32 {
                    emitter.insts.push(Inst::Store {
                        slot: carry_slot[i],
                        src: r,
                    });
                }
            }
            if let Some(slots) = out_slots.get(&id) {
                let r = emitter.operand(id, emitter.natural_is_bool(id));
                for &slot in slots {
                    emitter.insts.push(Inst::Store { slot, src: r });
                }
            }
        }
        let reads = std::mem::take(&mut emitter.inputs_read);
        let written: rustc_hash::FxHashSet<u32> = spec.outputs.iter().map(|&(_, o)| o).collect();
        for &s in &reads {
            assert!(
                !in_carry(s),
                "stage '{}': input slot {s} lies in the carry region {carry_base}..{carry_end}",
                spec.name
            );
            max_slot_end = max_slot_end.max(s + 1);
            assert!(
                !written.contains(&s),
                "stage '{}' both reads and writes data slot {s}",
                spec.name
            );
        }
        tapes.push(Tape {
            name: spec.name.clone(),
            insts: std::mem::take(&mut emitter.insts),
            reg_is_bool: std::mem::take(&mut emitter.reg_is_bool),
        });
    }
    Program {
        stages: tapes,
        splines: Arc::from(graph.splines()),
        data_len: max_slot_end,
    }
}

/// Per-stage instruction emission state.
struct Emitter<'g> {
    graph: &'g Graph,
    stage: u32,
    /// Register holding each node in its natural type, valid when
    /// `reg_stage[node] == stage`.
    reg: Vec<Reg>,
    reg_stage: Vec<u32>,
    /// (node, wanted type) → register, for constants and type conversions.
    converted: FxHashMap<(ExprId, bool), Reg>,
    insts: Vec<Inst>,
    reg_is_bool: Vec<bool>,
    home: &'g [u32],
    carry_slot: &'g [u32],
    /// Per stage, the nodes it loads from an earlier stage's output slot.
    output_loads: &'g [FxHashMap<ExprId, u32>],
    inputs_read: Vec<u32>,
}

impl Emitter<'_> {
    fn start_stage(&mut self, k: u32) {
        self.stage = k;
        self.converted.clear();
    }

    fn new_reg(&mut self, is_bool: bool) -> Reg {
        let r = self.reg_is_bool.len() as Reg;
        self.reg_is_bool.push(is_bool);
        r
    }

    /// The type a node's value naturally has: booleans for logic nodes,
    /// numbers otherwise (constants count as numbers).
    fn natural_is_bool(&self, id: ExprId) -> bool {
        self.graph.is_bool(id)
    }

    /// The register of `id` in the wanted type, emitting constants, loads
    /// and conversions at first use.
    fn operand(&mut self, id: ExprId, want_bool: bool) -> Reg {
        let i = id.0 as usize;
        if let Node::Const(v) = *self.graph.node(id) {
            if let Some(&r) = self.converted.get(&(id, want_bool)) {
                return r;
            }
            let dst = self.new_reg(want_bool);
            self.insts.push(if want_bool {
                Inst::ConstBool {
                    dst,
                    value: num::truthy(v),
                }
            } else {
                Inst::Const { dst, value: v }
            });
            self.converted.insert((id, want_bool), dst);
            return dst;
        }
        let natural = self.natural_is_bool(id);
        let r = if self.reg_stage[i] == self.stage {
            self.reg[i]
        } else {
            // Not computed in this stage: an input, an earlier stage's
            // output or a carried value.
            let dst = self.new_reg(natural);
            let output_slot = self.output_loads[self.stage as usize].get(&id).copied();
            match *self.graph.node(id) {
                Node::Input(slot) => {
                    self.inputs_read.push(slot);
                    self.insts.push(Inst::Load { dst, slot });
                }
                _ if output_slot.is_some() => {
                    let slot = output_slot.unwrap_or(UNSET);
                    self.inputs_read.push(slot);
                    self.insts.push(if natural {
                        Inst::LoadBool { dst, slot }
                    } else {
                        Inst::Load { dst, slot }
                    });
                }
                _ => {
                    debug_assert!(
                        self.home[i] < self.stage && self.carry_slot[i] != UNSET,
                        "node {id:?} used before it was computed"
                    );
                    let slot = self.carry_slot[i];
                    self.insts.push(if natural {
                        Inst::LoadBool { dst, slot }
                    } else {
                        Inst::Load { dst, slot }
                    });
                }
            }
            self.reg[i] = dst;
            self.reg_stage[i] = self.stage;
            dst
        };
        if natural == want_bool {
            return r;
        }
        // A contract violation in the graph (a number used as a boolean or
        // vice versa) still evaluates like `Graph::eval` does.
        if let Some(&c) = self.converted.get(&(id, want_bool)) {
            return c;
        }
        let dst = self.new_reg(want_bool);
        self.insts.push(if want_bool {
            Inst::ToBool { dst, a: r }
        } else {
            Inst::FromBool { dst, a: r }
        });
        self.converted.insert((id, want_bool), dst);
        dst
    }

    /// Emits the instruction computing `id` (operands first, so they may
    /// emit loads and constants) and returns its register.
    fn compute(&mut self, id: ExprId) -> Reg {
        let node = *self.graph.node(id);
        let is_bool = self.natural_is_bool(id);
        // Which operands are wanted as booleans.
        let want: [bool; 3] = match node {
            Node::Const(_) | Node::Input(_) => return self.operand(id, is_bool),
            Node::And(..) | Node::Or(..) | Node::Not(..) => [true; 3],
            Node::Select(..) => [true, is_bool, is_bool],
            _ => [false; 3],
        };
        let mut r: [Reg; 3] = [UNSET; 3];
        for (j, o) in node.operands().enumerate() {
            r[j] = self.operand(o, want[j]);
        }
        let dst = self.new_reg(is_bool);
        let inst = match node {
            Node::Unary(op, _) => Inst::Unary { dst, op, a: r[0] },
            Node::Binary(op, ..) => Inst::Binary {
                dst,
                op,
                a: r[0],
                b: r[1],
            },
            Node::PowI(_, n) => Inst::PowI { dst, a: r[0], n },
            Node::Cmp(op, ..) => Inst::Cmp {
                dst,
                op,
                a: r[0],
                b: r[1],
            },
            Node::And(..) => Inst::And {
                dst,
                a: r[0],
                b: r[1],
            },
            Node::Or(..) => Inst::Or {
                dst,
                a: r[0],
                b: r[1],
            },
            Node::Not(_) => Inst::Not { dst, a: r[0] },
            Node::Select(..) => Inst::Select {
                dst,
                cond: r[0],
                a: r[1],
                b: r[2],
            },
            Node::Spline { spline, deriv, .. } => Inst::Spline {
                dst,
                spline: spline.0,
                deriv,
                x: r[0],
            },
            // Handled by the early return above.
            Node::Const(v) => Inst::Const { dst, value: v },
            Node::Input(slot) => Inst::Load { dst, slot },
        };
        self.insts.push(inst);
        let i = id.0 as usize;
        self.reg[i] = dst;
        self.reg_stage[i] = self.stage;
        dst
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::backend::interp::Interpreter;
    use crate::ir::expr::testgen::{Ops, Rng, grow, test_spline};

    fn stage(name: &str, outputs: Vec<(ExprId, u32)>) -> StageSpec {
        StageSpec {
            name: name.into(),
            outputs,
        }
    }

    /// Checks the SSA and typing invariants the interpreter and JIT rely on.
    fn assert_well_formed(tape: &Tape) {
        let mut defined = vec![false; tape.num_regs()];
        let mut next = 0;
        for inst in tape.insts() {
            let used: Vec<Reg> = match *inst {
                Inst::Unary { a, .. }
                | Inst::PowI { a, .. }
                | Inst::Not { a, .. }
                | Inst::ToBool { a, .. }
                | Inst::FromBool { a, .. } => vec![a],
                Inst::Spline { x, .. } => vec![x],
                Inst::Store { src, .. } => vec![src],
                Inst::Binary { a, b, .. }
                | Inst::Cmp { a, b, .. }
                | Inst::And { a, b, .. }
                | Inst::Or { a, b, .. } => vec![a, b],
                Inst::Select { cond, a, b, .. } => {
                    assert!(tape.is_bool_reg(cond));
                    assert_eq!(tape.is_bool_reg(a), tape.is_bool_reg(b));
                    vec![cond, a, b]
                }
                _ => vec![],
            };
            for u in used {
                assert!(defined[u as usize], "register {u} used before definition");
            }
            if let Some(d) = inst.dst() {
                assert_eq!(d, next, "registers must be defined in order, once");
                defined[d as usize] = true;
                next += 1;
            }
        }
        assert_eq!(next as usize, tape.num_regs());
    }

    #[test]
    fn a_node_shared_by_two_stages_is_computed_once_and_carried() {
        let mut g = Graph::new();
        let x = g.input(0);
        let y = g.input(1);
        let z = g.input(2);
        let s = g.sin(x);
        let a = g.mul(s, y); // stage 0 output, reused by stage 1
        let b = g.add(a, z);
        let carry_base = 10;
        let p = schedule(
            &g,
            &[stage("pos", vec![(a, 3)]), stage("vel", vec![(b, 4)])],
            carry_base,
        );
        assert_eq!(p.stages.len(), 2);
        assert_eq!(p.data_len, carry_base + 1, "one carry slot");
        let count = |k: usize, f: &dyn Fn(&Inst) -> bool| {
            p.stages[k].insts().iter().filter(|i| f(i)).count()
        };
        let is_sin = |i: &Inst| {
            matches!(
                i,
                Inst::Unary {
                    op: UnaryOp::Sin,
                    ..
                }
            )
        };
        let is_mul = |i: &Inst| {
            matches!(
                i,
                Inst::Binary {
                    op: BinaryOp::Mul,
                    ..
                }
            )
        };
        assert_eq!(count(0, &is_sin) + count(1, &is_sin), 1);
        assert_eq!(count(0, &is_mul) + count(1, &is_mul), 1);
        // Stage 0: load x, sin, load y, mul, store carry, store output.
        assert_eq!(p.stages[0].op_count(), 2);
        assert_eq!(p.stages[0].store_count(), 2);
        // Stage 1 loads the carried product instead of recomputing it.
        assert_eq!(p.stages[1].op_count(), 1);
        assert!(
            p.stages[1]
                .insts()
                .iter()
                .any(|i| matches!(i, Inst::Load { slot, .. } if *slot == carry_base))
        );
        for t in &p.stages {
            assert_well_formed(t);
        }
        let mut data = vec![0.0; p.data_len as usize];
        data[0] = 0.7;
        data[1] = -1.5;
        data[2] = 2.25;
        let mut it = Interpreter::new(&p);
        it.run_all(&mut data);
        assert_eq!(data[3], 0.7f64.sin() * -1.5);
        assert_eq!(data[4], 0.7f64.sin() * -1.5 + 2.25);
    }

    #[test]
    fn an_on_demand_stage_adds_nothing_to_earlier_stages() {
        let mut g = Graph::new();
        let x = g.input(0);
        let y = g.input(1);
        let s = g.sin(x); // stage 0 output, carried to stage 1
        let e = g.exp(x);
        let u = g.sqrt(e); // stage 0 output, not needed by stage 1
        let c = g.cos(y);
        let a = g.mul(s, c); // first computed by stage 1
        let b0 = g.add(a, s);
        let b1 = g.add(b0, u);
        let b = g.add(b1, e); // stage 2 needs `a` (skipped stage), `u` (an output), `e` (internal)
        let carry_base = 10;
        let specs = [
            stage("pos", vec![(s, 3), (u, 6)]),
            stage("acc", vec![(a, 4)]),
            stage("jac", vec![(b, 5)]),
        ];
        let reuse = [
            StageReuse::Carried,
            StageReuse::Carried,
            StageReuse::OutputsOf(1),
        ];
        let p = schedule_with_reuse(&g, &specs, &reuse, carry_base);
        for t in &p.stages {
            assert_well_formed(t);
        }
        let plain = schedule(&g, &specs[..2], carry_base);
        assert_eq!(
            p.stages[0].insts(),
            plain.stages[0].insts(),
            "stage 0 is unchanged"
        );
        let count = |k: usize, f: &dyn Fn(&Inst) -> bool| {
            p.stages[k].insts().iter().filter(|i| f(i)).count()
        };
        assert_eq!(
            count(2, &|i| matches!(
                i,
                Inst::Binary {
                    op: BinaryOp::Mul,
                    ..
                }
            )),
            1,
            "`a` recomputed"
        );
        assert_eq!(
            count(2, &|i| matches!(
                i,
                Inst::Unary {
                    op: UnaryOp::Exp,
                    ..
                }
            )),
            1,
            "`e` recomputed"
        );
        assert_eq!(
            count(2, &|i| matches!(
                i,
                Inst::Unary {
                    op: UnaryOp::Sqrt,
                    ..
                }
            )),
            0,
            "`u` loaded"
        );
        assert!(
            p.stages[2]
                .insts()
                .iter()
                .any(|i| matches!(i, Inst::Load { slot: 6, .. }))
        );
        assert_eq!(p.data_len, carry_base + 1, "only sin(x) is carried");
        let mut data = vec![f64::NAN; p.data_len as usize];
        data[0] = 0.7;
        data[1] = -1.5;
        let mut it = Interpreter::new(&p);
        it.run_stage(0, &mut data);
        it.run_stage(2, &mut data);
        assert!(data[4].is_nan(), "stage 1 did not run");
        let v = g.eval(&[b], &[0.7, -1.5]);
        assert_eq!(data[5], v[0]);
    }

    #[test]
    fn only_reachable_nodes_are_scheduled() {
        let mut g = Graph::new();
        let x = g.input(0);
        let used = g.exp(x);
        let _unused = g.cos(x);
        let _unused2 = g.sqrt(used);
        let p = schedule(&g, &[stage("s", vec![(used, 1)])], 2);
        assert_eq!(p.stages[0].op_count(), 1);
        assert_eq!(p.stages[0].len(), 3, "load, exp, store");
        assert_eq!(p.data_len, 2);
    }

    #[test]
    fn shared_subexpressions_within_a_stage_are_computed_once() {
        let mut g = Graph::new();
        let x = g.input(0);
        let s = g.sin(x);
        let a = g.mul(s, s);
        let b = g.add(s, a);
        let p = schedule(&g, &[stage("s", vec![(a, 1), (b, 2), (s, 3)])], 4);
        assert_eq!(p.stages[0].op_count(), 3);
        assert_eq!(p.data_len, 4, "no carries in a single stage");
        assert_well_formed(&p.stages[0]);
    }

    #[test]
    fn boolean_outputs_and_carried_booleans_are_one_and_zero() {
        let mut g = Graph::new();
        let x = g.input(0);
        let y = g.input(1);
        let c = g.lt(x, y);
        let d = g.not(c);
        let e = g.select(c, x, y);
        let p = schedule(
            &g,
            &[stage("a", vec![(c, 2)]), stage("b", vec![(d, 3), (e, 4)])],
            5,
        );
        assert!(
            p.stages[1]
                .insts()
                .iter()
                .any(|i| matches!(i, Inst::LoadBool { .. }))
        );
        let mut it = Interpreter::new(&p);
        for &(a, b) in &[(1.0, 2.0), (2.0, 1.0)] {
            let mut data = vec![f64::NAN; p.data_len as usize];
            data[0] = a;
            data[1] = b;
            it.run_all(&mut data);
            let lt = a < b;
            assert_eq!(data[2], if lt { 1.0 } else { 0.0 });
            assert_eq!(data[3], if lt { 0.0 } else { 1.0 });
            assert_eq!(data[4], if lt { a } else { b });
        }
    }

    #[test]
    fn constant_and_input_outputs() {
        let mut g = Graph::new();
        let x = g.input(0);
        let k = g.constant(2.5);
        let p = schedule(&g, &[stage("s", vec![(x, 1), (k, 2)])], 3);
        let mut data = vec![7.0, 0.0, 0.0];
        Interpreter::new(&p).run_all(&mut data);
        assert_eq!(data, vec![7.0, 7.0, 2.5]);
    }

    #[test]
    fn data_len_covers_slots_beyond_the_carry_region() {
        let mut g = Graph::new();
        let x = g.input(50);
        let s = g.sin(x);
        let p = schedule(&g, &[stage("s", vec![(s, 60)])], 5);
        assert_eq!(p.data_len, 61);
    }

    #[test]
    #[should_panic(expected = "both reads and writes")]
    fn a_stage_may_not_overwrite_its_own_input() {
        let mut g = Graph::new();
        let x = g.input(0);
        let s = g.sin(x);
        schedule(&g, &[stage("s", vec![(s, 0)])], 2);
    }

    #[test]
    #[should_panic(expected = "carry region")]
    fn outputs_may_not_land_in_the_carry_region() {
        let mut g = Graph::new();
        let x = g.input(0);
        let s = g.sin(x);
        let c = g.cos(x);
        schedule(
            &g,
            &[stage("a", vec![(s, 1)]), stage("b", vec![(s, 3), (c, 2)])],
            2,
        );
    }

    #[test]
    fn random_multistage_programs_match_direct_evaluation() {
        let mut rng = Rng::new(31);
        for trial in 0..60 {
            let mut g = Graph::new();
            let sp = test_spline(&mut g, &mut rng);
            let n_stages = 1 + rng.below(3);
            let mut pool: Vec<ExprId> = Vec::new();
            let mut specs = Vec::new();
            let mut next_out = 20u32;
            let mut bools = Vec::new();
            for k in 0..n_stages {
                // Each stage sees the inputs of the earlier stages plus its own.
                for s in 0..3 {
                    pool.push(g.input((3 * k + s) as u32));
                }
                bools.extend(grow(
                    &mut g,
                    &mut rng,
                    &mut pool,
                    25,
                    &[sp],
                    Ops {
                        kinks: true,
                        bools: true,
                    },
                ));
                let mut outputs = Vec::new();
                for _ in 0..4 {
                    let e = if !bools.is_empty() && rng.chance(0.2) {
                        bools[rng.below(bools.len())]
                    } else {
                        pool[rng.below(pool.len())]
                    };
                    outputs.push((e, next_out));
                    next_out += 1;
                }
                specs.push(stage(&format!("stage{k}"), outputs));
            }
            let p = schedule(&g, &specs, 40);
            for t in &p.stages {
                assert_well_formed(t);
            }
            let mut data = vec![0.0; p.data_len as usize];
            for v in data.iter_mut().take(9) {
                *v = rng.uniform(-2.0, 2.0);
            }
            let inputs = data.clone();
            Interpreter::new(&p).run_all(&mut data);
            for spec in &specs {
                for &(e, slot) in &spec.outputs {
                    let want = g.eval(&[e], &inputs)[0];
                    let got = data[slot as usize];
                    assert!(
                        got.to_bits() == want.to_bits(),
                        "trial {trial}: slot {slot}: interpreter {got}, eval {want}"
                    );
                }
            }
        }
    }
}
