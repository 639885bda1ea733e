//! The reference interpreter of a scheduled [`Program`].
//!
//! Guarantee: it executes each tape instruction with the functions of
//! [`crate::ir::expr::num`], exactly as constant folding does and as the JIT
//! emits them, so its results are the yardstick the JIT is tested against
//! (bit for bit). It is deliberately a plain `match` loop; booleans live in
//! the f64 register file as 1.0/0.0.

use crate::ir::expr::num;
use crate::ir::tape::{Inst, Program, Tape};
use crate::spline::Spline;
use std::sync::Arc;

/// Runs the stages of a program on a caller-owned data buffer.
pub struct Interpreter {
    stages: Vec<Tape>,
    splines: Arc<[Spline]>,
    data_len: u32,
    /// Register scratch, sized once for the largest tape.
    regs: Vec<f64>,
}

impl Interpreter {
    /// Prepares an interpreter for `program` (copies its tapes).
    pub fn new(program: &Program) -> Interpreter {
        let max_regs = program.stages.iter().map(Tape::num_regs).max().unwrap_or(0);
        Interpreter {
            stages: program.stages.clone(),
            splines: Arc::clone(&program.splines),
            data_len: program.data_len,
            regs: vec![0.0; max_regs],
        }
    }

    /// Number of stages.
    pub fn num_stages(&self) -> usize {
        self.stages.len()
    }

    /// Runs stage `k` on `data` (which must hold at least `data_len`
    /// values): reads its input and carry slots, writes its outputs and the
    /// carry slots later stages need.
    pub fn run_stage(&mut self, k: usize, data: &mut [f64]) {
        assert!(
            k < self.stages.len(),
            "stage {k} does not exist ({} stages)",
            self.stages.len()
        );
        assert!(
            data.len() >= self.data_len as usize,
            "data buffer has {} slots, the program needs {}",
            data.len(),
            self.data_len
        );
        let r = &mut self.regs;
        for inst in self.stages[k].insts() {
            match *inst {
                Inst::Load { dst, slot } => r[dst as usize] = data[slot as usize],
                Inst::LoadBool { dst, slot } => {
                    r[dst as usize] = num::bool_value(num::truthy(data[slot as usize]))
                }
                Inst::Const { dst, value } => r[dst as usize] = value,
                Inst::ConstBool { dst, value } => r[dst as usize] = num::bool_value(value),
                Inst::Unary { dst, op, a } => r[dst as usize] = num::unary(op, r[a as usize]),
                Inst::Binary { dst, op, a, b } => {
                    r[dst as usize] = num::binary(op, r[a as usize], r[b as usize])
                }
                Inst::PowI { dst, a, n } => r[dst as usize] = num::powi(r[a as usize], n),
                Inst::Cmp { dst, op, a, b } => {
                    r[dst as usize] = num::bool_value(num::cmp(op, r[a as usize], r[b as usize]))
                }
                Inst::And { dst, a, b } => {
                    r[dst as usize] =
                        num::bool_value(num::truthy(r[a as usize]) && num::truthy(r[b as usize]))
                }
                Inst::Or { dst, a, b } => {
                    r[dst as usize] =
                        num::bool_value(num::truthy(r[a as usize]) || num::truthy(r[b as usize]))
                }
                Inst::Not { dst, a } => {
                    r[dst as usize] = num::bool_value(!num::truthy(r[a as usize]))
                }
                Inst::Select { dst, cond, a, b } => {
                    r[dst as usize] = if num::truthy(r[cond as usize]) {
                        r[a as usize]
                    } else {
                        r[b as usize]
                    }
                }
                Inst::Spline {
                    dst,
                    spline,
                    deriv,
                    x,
                } => r[dst as usize] = self.splines[spline as usize].eval(r[x as usize], deriv),
                Inst::ToBool { dst, a } => {
                    r[dst as usize] = num::bool_value(num::truthy(r[a as usize]))
                }
                // A boolean register already holds 1.0/0.0.
                Inst::FromBool { dst, a } => r[dst as usize] = r[a as usize],
                Inst::Store { slot, src } => data[slot as usize] = r[src as usize],
            }
        }
    }

    /// Runs every stage in order.
    pub fn run_all(&mut self, data: &mut [f64]) {
        for k in 0..self.stages.len() {
            self.run_stage(k, data);
        }
    }
}
