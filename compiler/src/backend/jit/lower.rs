//! Tape instructions to Cranelift IR: arithmetic as single IEEE
//! instructions, `powi` as the multiplication schedule of
//! [`num::powi_steps`], intrinsics as calls, booleans as `i8`.

use super::JitError;
use super::chunks::Chunk;
use super::function::FuncRefs;
use super::intrinsics::Callee;
use crate::ir::expr::num::{self, PowiStep};
use crate::ir::expr::{BinaryOp, CmpOp, UnaryOp};
use crate::ir::tape::{Inst, Reg, Tape};
use cranelift_codegen::ir::condcodes::FloatCC;
use cranelift_codegen::ir::{InstBuilder, MemFlagsData, Type, Value, types};
use cranelift_frontend::FunctionBuilder;

/// The Cranelift condition of a comparison (NaN behaviour as [`num::cmp`]).
fn float_cc(op: CmpOp) -> FloatCC {
    match op {
        CmpOp::Lt => FloatCC::LessThan,
        CmpOp::Le => FloatCC::LessThanOrEqual,
        CmpOp::Gt => FloatCC::GreaterThan,
        CmpOp::Ge => FloatCC::GreaterThanOrEqual,
        CmpOp::Eq => FloatCC::Equal,
        // Cranelift's NotEqual is "unordered or not equal" = !(a == b).
        CmpOp::Ne => FloatCC::NotEqual,
    }
}

/// Translates tape instructions into Cranelift IR in the current block.
pub(super) struct Lowerer<'t> {
    tape: &'t Tape,
    data: Value,
    vals: Vec<Option<Value>>,
    /// Spill buffer base and the chunk's boundary registers, if chunked.
    spill: Option<(Value, &'t Chunk)>,
    ptr: Type,
    spline_addrs: &'t [i64],
}

const FLAGS: MemFlagsData = MemFlagsData::trusted();

fn offset(slot: u32) -> Result<i32, JitError> {
    i32::try_from(u64::from(slot) * 8).map_err(|_| JitError::DataTooLarge { data_len: slot })
}

impl<'t> Lowerer<'t> {
    pub(super) fn new(
        tape: &'t Tape,
        data: Value,
        spill: Option<(Value, &'t Chunk)>,
        ptr: Type,
        spline_addrs: &'t [i64],
    ) -> Lowerer<'t> {
        Lowerer {
            tape,
            data,
            vals: vec![None; tape.num_regs()],
            spill,
            ptr,
            spline_addrs,
        }
    }

    fn bad(&self, reason: String) -> JitError {
        JitError::MalformedTape {
            stage: self.tape.name().to_string(),
            reason,
        }
    }

    fn reg_type(&self, r: Reg) -> Type {
        if self.tape.is_bool_reg(r) {
            types::I8
        } else {
            types::F64
        }
    }

    /// The value of register `r`, loading it from the spill buffer at its
    /// first use in this chunk if an earlier chunk defined it.
    pub(super) fn get(&mut self, b: &mut FunctionBuilder, r: Reg) -> Result<Value, JitError> {
        if let Some(Some(v)) = self.vals.get(r as usize) {
            return Ok(*v);
        }
        if let Some((base, chunk)) = self.spill
            && let Some(&k) = chunk.live_in.get(&r)
        {
            // Booleans cross chunks as i8 in an 8-byte spill cell.
            let v = b.ins().load(self.reg_type(r), FLAGS, base, offset(k)?);
            self.vals[r as usize] = Some(v);
            return Ok(v);
        }
        Err(self.bad(format!("register {r} used before definition")))
    }

    /// Records the value of `r`, spilling it at once if a later chunk
    /// needs it (so it need not stay live to the end of this chunk).
    fn define(&mut self, b: &mut FunctionBuilder, r: Reg, v: Value) -> Result<(), JitError> {
        let cell = self
            .vals
            .get_mut(r as usize)
            .ok_or_else(|| JitError::MalformedTape {
                stage: self.tape.name().to_string(),
                reason: format!("register {r} out of range"),
            })?;
        *cell = Some(v);
        if let Some((base, chunk)) = self.spill
            && let Some(&k) = chunk.live_out.get(&r)
        {
            b.ins().store(FLAGS, v, base, offset(k)?);
        }
        Ok(())
    }

    fn call(
        &self,
        b: &mut FunctionBuilder,
        refs: &mut FuncRefs,
        c: Callee,
        args: &[Value],
    ) -> Value {
        let f = refs.get(b, c);
        let call = b.ins().call(f, args);
        b.inst_results(call)[0]
    }

    pub(super) fn lower(
        &mut self,
        b: &mut FunctionBuilder,
        refs: &mut FuncRefs,
        insts: &[Inst],
    ) -> Result<(), JitError> {
        for inst in insts {
            let value = match *inst {
                Inst::Load { slot, .. } => {
                    b.ins().load(types::F64, FLAGS, self.data, offset(slot)?)
                }
                Inst::LoadBool { slot, .. } => {
                    let x = b.ins().load(types::F64, FLAGS, self.data, offset(slot)?);
                    let zero = b.ins().f64const(0.0);
                    b.ins().fcmp(FloatCC::NotEqual, x, zero)
                }
                Inst::Const { value, .. } => b.ins().f64const(value),
                Inst::ConstBool { value, .. } => b.ins().iconst(types::I8, i64::from(value)),
                Inst::Unary { op, a, .. } => {
                    let x = self.get(b, a)?;
                    match (op, Callee::of_unary(op)) {
                        (_, Some(c)) => self.call(b, refs, c, &[x]),
                        (UnaryOp::Neg, None) => b.ins().fneg(x),
                        (UnaryOp::Sqrt, None) => b.ins().sqrt(x),
                        (_, None) => b.ins().fabs(x),
                    }
                }
                Inst::Binary { op, a, b: rb, .. } => {
                    let x = self.get(b, a)?;
                    let y = self.get(b, rb)?;
                    match op {
                        BinaryOp::Add => b.ins().fadd(x, y),
                        BinaryOp::Sub => b.ins().fsub(x, y),
                        BinaryOp::Mul => b.ins().fmul(x, y),
                        BinaryOp::Div => b.ins().fdiv(x, y),
                        BinaryOp::Min => {
                            let c = b.ins().fcmp(FloatCC::LessThan, x, y);
                            b.ins().select(c, x, y)
                        }
                        BinaryOp::Max => {
                            let c = b.ins().fcmp(FloatCC::GreaterThan, x, y);
                            b.ins().select(c, x, y)
                        }
                        BinaryOp::PowF => self.call(b, refs, Callee::PowF, &[x, y]),
                        BinaryOp::Atan2 => self.call(b, refs, Callee::Atan2, &[x, y]),
                    }
                }
                Inst::PowI { a, n, .. } => {
                    let x = self.get(b, a)?;
                    powi(b, x, n)
                }
                Inst::Cmp { op, a, b: rb, .. } => {
                    let x = self.get(b, a)?;
                    let y = self.get(b, rb)?;
                    b.ins().fcmp(float_cc(op), x, y)
                }
                Inst::And { a, b: rb, .. } => {
                    let x = self.get(b, a)?;
                    let y = self.get(b, rb)?;
                    b.ins().band(x, y)
                }
                Inst::Or { a, b: rb, .. } => {
                    let x = self.get(b, a)?;
                    let y = self.get(b, rb)?;
                    b.ins().bor(x, y)
                }
                Inst::Not { a, .. } => {
                    let x = self.get(b, a)?;
                    b.ins().bxor_imm_u(x, 1)
                }
                Inst::Select { cond, a, b: rb, .. } => {
                    let c = self.get(b, cond)?;
                    let x = self.get(b, a)?;
                    let y = self.get(b, rb)?;
                    b.ins().select(c, x, y)
                }
                Inst::Spline {
                    spline, deriv, x, ..
                } => {
                    let xv = self.get(b, x)?;
                    let Some(&addr) = self.spline_addrs.get(spline as usize) else {
                        return Err(self.bad(format!("spline {spline} does not exist")));
                    };
                    let p = b.ins().iconst(self.ptr, addr);
                    let d = b.ins().iconst(types::I32, i64::from(deriv));
                    self.call(b, refs, Callee::Spline, &[p, xv, d])
                }
                Inst::ToBool { a, .. } => {
                    let x = self.get(b, a)?;
                    let zero = b.ins().f64const(0.0);
                    b.ins().fcmp(FloatCC::NotEqual, x, zero)
                }
                Inst::FromBool { a, .. } => {
                    let x = self.get(b, a)?;
                    bool_to_f64(b, x)
                }
                Inst::Store { slot, src } => {
                    let mut v = self.get(b, src)?;
                    if self.tape.is_bool_reg(src) {
                        v = bool_to_f64(b, v);
                    }
                    b.ins().store(FLAGS, v, self.data, offset(slot)?);
                    continue;
                }
            };
            if let Some(d) = inst.dst() {
                self.define(b, d, value)?;
            }
        }
        Ok(())
    }
}

/// `x^n` with exactly the multiplication sequence of [`num::powi`].
fn powi(b: &mut FunctionBuilder, x: Value, n: i32) -> Value {
    let mut base = x;
    let mut acc: Option<Value> = None;
    for step in num::powi_steps(n.unsigned_abs()) {
        match step {
            PowiStep::InitAcc => acc = Some(base),
            PowiStep::MulAcc => {
                acc = Some(match acc {
                    Some(a) => b.ins().fmul(a, base),
                    None => base,
                })
            }
            PowiStep::Square => base = b.ins().fmul(base, base),
        }
    }
    let p = match acc {
        Some(v) => v,
        None => b.ins().f64const(1.0),
    };
    if n < 0 {
        let one = b.ins().f64const(1.0);
        b.ins().fdiv(one, p)
    } else {
        p
    }
}

fn bool_to_f64(b: &mut FunctionBuilder, x: Value) -> Value {
    let one = b.ins().f64const(1.0);
    let zero = b.ins().f64const(0.0);
    b.ins().select(x, one, zero)
}
