//! The math intrinsics generated code calls: the `extern "C"` functions
//! of [`num`] and the spline evaluator, with their symbols, addresses and
//! Cranelift signatures.

use crate::ir::expr::UnaryOp;
use crate::ir::expr::num;
use crate::spline::{Spline, hilc_spline_eval};
use cranelift_codegen::ir::{AbiParam, Signature, Type, types};
use cranelift_jit::JITModule;
use cranelift_module::Module;

/// The external functions the generated code may call.
#[derive(Copy, Clone, PartialEq, Eq, Debug)]
pub(super) enum Callee {
    Sin,
    Cos,
    Tan,
    Asin,
    Acos,
    Atan,
    Exp,
    Log,
    Atan2,
    PowF,
    Spline,
}

pub(super) const CALLEES: [Callee; 11] = [
    Callee::Sin,
    Callee::Cos,
    Callee::Tan,
    Callee::Asin,
    Callee::Acos,
    Callee::Atan,
    Callee::Exp,
    Callee::Log,
    Callee::Atan2,
    Callee::PowF,
    Callee::Spline,
];

impl Callee {
    pub(super) fn index(self) -> usize {
        self as usize
    }

    pub(super) fn symbol(self) -> &'static str {
        match self {
            Callee::Sin => "hilc_sin",
            Callee::Cos => "hilc_cos",
            Callee::Tan => "hilc_tan",
            Callee::Asin => "hilc_asin",
            Callee::Acos => "hilc_acos",
            Callee::Atan => "hilc_atan",
            Callee::Exp => "hilc_exp",
            Callee::Log => "hilc_log",
            Callee::Atan2 => "hilc_atan2",
            Callee::PowF => "hilc_powf",
            Callee::Spline => "hilc_spline_eval",
        }
    }

    pub(super) fn address(self) -> *const u8 {
        let unary = |f: extern "C" fn(f64) -> f64| f as *const u8;
        let binary = |f: extern "C" fn(f64, f64) -> f64| f as *const u8;
        match self {
            Callee::Sin => unary(num::hilc_sin),
            Callee::Cos => unary(num::hilc_cos),
            Callee::Tan => unary(num::hilc_tan),
            Callee::Asin => unary(num::hilc_asin),
            Callee::Acos => unary(num::hilc_acos),
            Callee::Atan => unary(num::hilc_atan),
            Callee::Exp => unary(num::hilc_exp),
            Callee::Log => unary(num::hilc_log),
            Callee::Atan2 => binary(num::hilc_atan2),
            Callee::PowF => binary(num::hilc_powf),
            Callee::Spline => {
                hilc_spline_eval as unsafe extern "C" fn(*const Spline, f64, u32) -> f64
                    as *const u8
            }
        }
    }

    pub(super) fn signature(self, module: &JITModule, ptr: Type) -> Signature {
        let mut sig = module.make_signature();
        match self {
            Callee::Atan2 | Callee::PowF => {
                sig.params.push(AbiParam::new(types::F64));
                sig.params.push(AbiParam::new(types::F64));
            }
            Callee::Spline => {
                sig.params.push(AbiParam::new(ptr));
                sig.params.push(AbiParam::new(types::F64));
                sig.params.push(AbiParam::new(types::I32));
            }
            _ => sig.params.push(AbiParam::new(types::F64)),
        }
        sig.returns.push(AbiParam::new(types::F64));
        sig
    }

    pub(super) fn of_unary(op: UnaryOp) -> Option<Callee> {
        Some(match op {
            UnaryOp::Sin => Callee::Sin,
            UnaryOp::Cos => Callee::Cos,
            UnaryOp::Tan => Callee::Tan,
            UnaryOp::Asin => Callee::Asin,
            UnaryOp::Acos => Callee::Acos,
            UnaryOp::Atan => Callee::Atan,
            UnaryOp::Exp => Callee::Exp,
            UnaryOp::Log => Callee::Log,
            UnaryOp::Neg | UnaryOp::Sqrt | UnaryOp::Abs => return None,
        })
    }
}
