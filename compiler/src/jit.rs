//! Lowering scheduled tapes to Cranelift IR and JIT-compiling them for the
//! host.
//!
//! Guarantees:
//! - Each stage becomes native code callable as `extern "C" fn(data: *mut
//!   f64)` that computes bit-for-bit what [`crate::interp::Interpreter`]
//!   computes: arithmetic maps to single IEEE instructions (`fadd`, `fsub`,
//!   `fmul`, `fdiv`, `sqrt`, `fabs`, `fneg`; Cranelift never fuses them),
//!   `powi` emits the multiplication schedule of [`num::powi_steps`],
//!   `min`/`max` are `fcmp` + `select`, and transcendental functions and
//!   splines are calls to the very `extern "C"` functions the interpreter
//!   uses.
//! - Loads and stores use constant offsets from the data pointer; booleans
//!   are `i8` 0/1 in registers and 1.0/0.0 in memory.
//! - Cranelift errors (and panics inside Cranelift's compiler threads)
//!   surface as [`JitError`].
//! - A [`JitProgram`] owns its code and the splines the code points into;
//!   dropping it frees the code. It is `Send + Sync`.
//!
//! Compile time: IR is built on the calling thread, then the functions are
//! compiled by Cranelift on up to `available_parallelism()` threads (most
//! of the time is register allocation, which is roughly linear in the
//! instruction count, about 2.5 µs per tape instruction on a current x86
//! core). A stage longer than the chunk length is split into several
//! functions ("chunks") called in sequence by the stage function, so one
//! dominant stage can still be compiled in parallel. Values crossing a
//! chunk boundary go through a stack buffer owned by the stage function
//! (stored right after definition, loaded at first use), so the caller's
//! data layout is unaffected and concurrent calls stay independent.

use crate::expr::num::{self, PowiStep};
use crate::expr::{BinaryOp, CmpOp, UnaryOp};
use crate::spline::{Spline, hilc_spline_eval};
use crate::tape::{Inst, Program, Reg, Tape};
use cranelift_codegen::Context;
use cranelift_codegen::control::ControlPlane;
use cranelift_codegen::ir::condcodes::FloatCC;
use cranelift_codegen::ir::{
    AbiParam, FuncRef, Function, InstBuilder, MemFlagsData, Signature, StackSlotData,
    StackSlotKind, Type, UserFuncName, Value, types,
};
use cranelift_codegen::isa::{OwnedTargetIsa, TargetFrontendConfig, TargetIsa};
use cranelift_codegen::settings::{self, Configurable};
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};
use cranelift_jit::{JITBuilder, JITModule};
use cranelift_module::{FuncId, Linkage, Module, ModuleReloc, default_libcall_names};
use rustc_hash::FxHashMap;
use std::fmt;
use std::sync::{Arc, Mutex};

/// Default maximum number of tape instructions per generated function.
///
/// Chunking costs some run time (values crossing a boundary go through
/// memory) and buys parallel compilation of a single long stage; below
/// this length a stage is always one function.
pub const CHUNK_LEN: usize = 16_384;

/// Below this many instructions in total, compiling on the calling thread
/// beats spawning workers.
const PARALLEL_THRESHOLD: usize = 4_000;

/// Why JIT compilation failed.
#[derive(Debug)]
pub enum JitError {
    /// The host machine is not supported by Cranelift, or a flag was
    /// rejected.
    Host(String),
    /// Cranelift failed to compile or link a function.
    Codegen { function: String, message: String },
    /// The data buffer is too large for 32-bit load/store offsets.
    DataTooLarge { data_len: u32 },
    /// A tape refers to a register before defining it (a bug in the
    /// scheduler; reported rather than miscompiled).
    MalformedTape { stage: String, reason: String },
}

impl fmt::Display for JitError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            JitError::Host(m) => write!(f, "cannot JIT-compile for this host: {m}"),
            JitError::Codegen { function, message } => {
                write!(f, "JIT compilation of {function} failed: {message}")
            }
            JitError::DataTooLarge { data_len } => write!(
                f,
                "data buffer of {data_len} slots is too large for the JIT (offsets exceed 2 GiB)"
            ),
            JitError::MalformedTape { stage, reason } => {
                write!(f, "malformed tape for stage '{stage}': {reason}")
            }
        }
    }
}

impl std::error::Error for JitError {}

/// A stage function: `data` must point to at least `data_len` f64s.
pub type StageFn = unsafe extern "C" fn(data: *mut f64);

/// Native code for every stage of a [`Program`].
pub struct JitProgram {
    /// `Some` until dropped; only touched again to free the code.
    module: Option<JITModule>,
    stage_fns: Vec<StageFn>,
    code_size: usize,
    data_len: u32,
    /// The code embeds addresses into this allocation.
    _splines: Arc<[Spline]>,
}

// SAFETY: after `finalize_definitions` the module's code and data are
// immutable, and `JitProgram` never calls into the `JITModule` again except
// to free it in `Drop` (which has `&mut self`, so no other thread can be
// using it). The non-`Send`/`Sync` parts of `JITModule` (a `RefCell` symbol
// cache, raw pointers into the code memory) are therefore never accessed
// concurrently. The generated functions are pure functions of their data
// buffer that only read the immutable `Arc<[Spline]>` and call thread-safe
// std math, so calling them from several threads at once (on distinct
// buffers) is sound.
unsafe impl Send for JitProgram {}
// SAFETY: see the `Send` impl above; `&JitProgram` only exposes the
// immutable function pointers.
unsafe impl Sync for JitProgram {}

impl Drop for JitProgram {
    fn drop(&mut self) {
        if let Some(module) = self.module.take() {
            // SAFETY: the functions can only be called through `&self`
            // (`run_stage`) or through raw pointers from `stage_fn`, whose
            // contract forbids calling them after the program is dropped.
            unsafe { module.free_memory() };
        }
    }
}

impl fmt::Debug for JitProgram {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("JitProgram")
            .field("stages", &self.stage_fns.len())
            .field("code_size", &self.code_size)
            .field("data_len", &self.data_len)
            .finish()
    }
}

/// The external functions the generated code may call.
#[derive(Copy, Clone, PartialEq, Eq, Debug)]
enum Callee {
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

const CALLEES: [Callee; 11] = [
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
    fn index(self) -> usize {
        self as usize
    }

    fn symbol(self) -> &'static str {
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

    fn address(self) -> *const u8 {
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

    fn signature(self, module: &JITModule, ptr: Type) -> Signature {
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

    fn of_unary(op: UnaryOp) -> Option<Callee> {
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

fn codegen_err(function: &str, e: impl fmt::Display) -> JitError {
    JitError::Codegen {
        function: function.to_string(),
        message: e.to_string(),
    }
}

/// A function whose IR is built and which awaits compilation.
struct Job {
    id: FuncId,
    name: String,
    /// Tape instructions it covers (for load balancing).
    weight: usize,
    func: Function,
}

/// Machine code of one function, ready for `define_function_bytes`.
struct Compiled {
    bytes: Vec<u8>,
    alignment: u64,
    relocs: Vec<ModuleReloc>,
}

/// A contiguous piece of a tape compiled as one function, and the
/// registers it receives from earlier chunks / hands to later ones through
/// the spill buffer (register → spill index).
struct Chunk {
    range: std::ops::Range<usize>,
    live_in: FxHashMap<Reg, u32>,
    live_out: FxHashMap<Reg, u32>,
}

/// Splits a tape into chunks of at most `chunk_len` instructions and
/// assigns spill-buffer indices to the registers used in a later chunk
/// than the one defining them. Returns the chunks and the spill count.
fn plan_chunks(tape: &Tape, chunk_len: usize) -> (Vec<Chunk>, u32) {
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

/// Shared state while building the IR of one program.
struct Compiler {
    module: JITModule,
    isa: OwnedTargetIsa,
    ptr: Type,
    frontend: TargetFrontendConfig,
    callee_ids: Vec<FuncId>,
    spline_addrs: Vec<i64>,
    fctx: FunctionBuilderContext,
}

impl Compiler {
    fn new() -> Result<Compiler, JitError> {
        let mut flags = settings::builder();
        let host = |e: settings::SetError| JitError::Host(e.to_string());
        flags.set("opt_level", "speed").map_err(host)?;
        flags.set("is_pic", "false").map_err(host)?;
        flags.set("use_colocated_libcalls", "false").map_err(host)?;
        // Stage functions of huge tapes can have large spill frames; probe
        // the stack so an overflow hits the guard page instead of memory
        // beyond it.
        flags.set("enable_probestack", "true").map_err(host)?;
        flags.set("probestack_strategy", "inline").map_err(host)?;
        // The verifier is a self-check of our IR; keep it in debug builds.
        flags
            .set(
                "enable_verifier",
                if cfg!(debug_assertions) {
                    "true"
                } else {
                    "false"
                },
            )
            .map_err(host)?;
        let isa_builder = cranelift_native::builder().map_err(|m| JitError::Host(m.to_string()))?;
        let isa = isa_builder
            .finish(settings::Flags::new(flags))
            .map_err(|e| JitError::Host(e.to_string()))?;
        let mut builder = JITBuilder::with_isa(Arc::clone(&isa), default_libcall_names());
        for c in CALLEES {
            builder.symbol(c.symbol(), c.address());
        }
        let mut module = JITModule::new(builder);
        let ptr = module.target_config().pointer_type();
        let frontend = module.target_config();
        let mut callee_ids = Vec::with_capacity(CALLEES.len());
        for c in CALLEES {
            let sig = c.signature(&module, ptr);
            let id = module
                .declare_function(c.symbol(), Linkage::Import, &sig)
                .map_err(|e| codegen_err(c.symbol(), e))?;
            callee_ids.push(id);
        }
        Ok(Compiler {
            module,
            isa,
            ptr,
            frontend,
            callee_ids,
            spline_addrs: Vec::new(),
            fctx: FunctionBuilderContext::new(),
        })
    }

    /// Declares a function taking `params` and builds its single-block
    /// body with `body`.
    fn build(
        &mut self,
        name: String,
        weight: usize,
        params: &[Type],
        body: impl FnOnce(&mut FunctionBuilder, &[Value], &mut FuncRefs) -> Result<(), JitError>,
    ) -> Result<Job, JitError> {
        let mut sig = self.module.make_signature();
        for &p in params {
            sig.params.push(AbiParam::new(p));
        }
        let id = self
            .module
            .declare_anonymous_function(&sig)
            .map_err(|e| codegen_err(&name, e))?;
        let mut func = Function::with_name_signature(UserFuncName::user(0, id.as_u32()), sig);
        let result = {
            let mut b = FunctionBuilder::new(&mut func, &mut self.fctx);
            let block = b.create_block();
            b.append_block_params_for_function_params(block);
            b.switch_to_block(block);
            b.seal_block(block);
            let args = b.block_params(block).to_vec();
            let mut refs = FuncRefs {
                module: &mut self.module,
                ids: &self.callee_ids,
                refs: [None; CALLEES.len()],
            };
            let result = body(&mut b, &args, &mut refs);
            // Always terminate the block so the builder context is left
            // clean, even when the body failed.
            b.ins().return_(&[]);
            b.finalize(self.frontend);
            result
        };
        result.map(|()| Job {
            id,
            name,
            weight,
            func,
        })
    }

    /// Builds the IR of one stage (one function, or chunks plus a driver)
    /// into `jobs`; returns the id of the stage's entry function.
    fn build_stage(
        &mut self,
        tape: &Tape,
        chunk_len: usize,
        jobs: &mut Vec<Job>,
    ) -> Result<FuncId, JitError> {
        let (chunks, n_spill) = plan_chunks(tape, chunk_len);
        let ptr = self.ptr;
        let addrs = self.spline_addrs.clone();
        if chunks.len() == 1 {
            let name = format!("stage '{}'", tape.name());
            let job = self.build(name, tape.len(), &[ptr], |b, args, refs| {
                let mut l = Lowerer::new(tape, args[0], None, ptr, &addrs);
                l.lower(b, refs, tape.insts())
            })?;
            let id = job.id;
            jobs.push(job);
            return Ok(id);
        }
        let mut chunk_ids = Vec::with_capacity(chunks.len());
        for (c, chunk) in chunks.iter().enumerate() {
            let name = format!("stage '{}' chunk {c}", tape.name());
            let job = self.build(name, chunk.range.len(), &[ptr, ptr], |b, args, refs| {
                let mut l = Lowerer::new(tape, args[0], Some((args[1], chunk)), ptr, &addrs);
                l.lower(b, refs, &tape.insts()[chunk.range.clone()])
            })?;
            chunk_ids.push(job.id);
            jobs.push(job);
        }
        let name = format!("stage '{}'", tape.name());
        let bytes = n_spill
            .max(1)
            .checked_mul(8)
            .ok_or_else(|| JitError::MalformedTape {
                stage: tape.name().to_string(),
                reason: "spill buffer exceeds 4 GiB".into(),
            })?;
        let job = self.build(name, chunks.len(), &[ptr], |b, args, refs| {
            let slot = b.create_sized_stack_slot(StackSlotData::new(
                StackSlotKind::ExplicitSlot,
                bytes,
                3,
            ));
            let spill = b.ins().stack_addr(ptr, slot, 0);
            for &id in &chunk_ids {
                let f = refs.declare(b, id);
                b.ins().call(f, &[args[0], spill]);
            }
            Ok(())
        })?;
        let id = job.id;
        jobs.push(job);
        Ok(id)
    }
}

/// Lazily imported callees of the function being built.
struct FuncRefs<'m> {
    module: &'m mut JITModule,
    ids: &'m [FuncId],
    refs: [Option<FuncRef>; CALLEES.len()],
}

impl FuncRefs<'_> {
    fn get(&mut self, b: &mut FunctionBuilder, c: Callee) -> FuncRef {
        let i = c.index();
        *self.refs[i].get_or_insert_with(|| self.module.declare_func_in_func(self.ids[i], b.func))
    }

    /// Imports a function defined in this module (a chunk of a stage).
    fn declare(&mut self, b: &mut FunctionBuilder, id: FuncId) -> FuncRef {
        self.module.declare_func_in_func(id, b.func)
    }
}

/// Translates tape instructions into Cranelift IR in the current block.
struct Lowerer<'t> {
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
    fn new(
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
    fn get(&mut self, b: &mut FunctionBuilder, r: Reg) -> Result<Value, JitError> {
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

    fn lower(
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

/// Compiles one function to machine code with its relocations.
fn compile_one(isa: &dyn TargetIsa, job: Job) -> Result<Compiled, JitError> {
    let Job { id, name, func, .. } = job;
    let mut ctx = Context::for_function(func);
    ctx.compile(isa, &mut ControlPlane::default())
        .map_err(|e| codegen_err(&name, e.inner))?;
    let code = ctx
        .compiled_code()
        .ok_or_else(|| codegen_err(&name, "no code was produced"))?;
    let relocs = code
        .buffer
        .relocs()
        .iter()
        .map(|r| ModuleReloc::from_mach_reloc(r, &ctx.func, id))
        .collect();
    Ok(Compiled {
        bytes: code.code_buffer().to_vec(),
        alignment: u64::from(code.buffer.alignment),
        relocs,
    })
}

/// Compiles all jobs, on several threads when it pays; results are in
/// job order.
fn compile_all(isa: &dyn TargetIsa, jobs: Vec<Job>) -> Vec<Result<Compiled, JitError>> {
    let total: usize = jobs.iter().map(|j| j.weight).sum();
    let threads = std::thread::available_parallelism()
        .map(usize::from)
        .unwrap_or(1)
        .min(jobs.len());
    if threads <= 1 || total < PARALLEL_THRESHOLD {
        return jobs.into_iter().map(|j| compile_one(isa, j)).collect();
    }
    let n = jobs.len();
    let names: Vec<String> = jobs.iter().map(|j| j.name.clone()).collect();
    // Longest jobs first balances the threads best.
    let mut queue: Vec<(usize, Job)> = jobs.into_iter().enumerate().collect();
    queue.sort_by_key(|(_, j)| std::cmp::Reverse(j.weight));
    let queue = Mutex::new(queue.into_iter());
    let mut results: Vec<Option<Result<Compiled, JitError>>> = (0..n).map(|_| None).collect();
    std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads)
            .map(|_| {
                s.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let next = match queue.lock() {
                            Ok(mut q) => q.next(),
                            Err(_) => None,
                        };
                        let Some((i, job)) = next else { break };
                        done.push((i, compile_one(isa, job)));
                    }
                    done
                })
            })
            .collect();
        for w in workers {
            // A panicking worker leaves its jobs without a result; they are
            // reported as errors below.
            if let Ok(done) = w.join() {
                for (i, r) in done {
                    results[i] = Some(r);
                }
            }
        }
    });
    results
        .into_iter()
        .zip(names)
        .map(|(r, name)| {
            r.unwrap_or_else(|| Err(codegen_err(&name, "the compiler thread panicked")))
        })
        .collect()
}

impl JitProgram {
    /// Compiles every stage of `program` for the host.
    pub fn compile(program: &Program) -> Result<JitProgram, JitError> {
        Self::compile_with_chunk_len(program, CHUNK_LEN)
    }

    /// Like [`JitProgram::compile`] with an explicit maximum number of tape
    /// instructions per generated function (tests and benchmarks use this
    /// to exercise or tune chunking).
    pub fn compile_with_chunk_len(
        program: &Program,
        chunk_len: usize,
    ) -> Result<JitProgram, JitError> {
        if u64::from(program.data_len) * 8 > i32::MAX as u64 {
            return Err(JitError::DataTooLarge {
                data_len: program.data_len,
            });
        }
        let mut c = Compiler::new()?;
        let splines = Arc::clone(&program.splines);
        c.spline_addrs = splines
            .iter()
            .map(|s| s as *const Spline as usize as i64)
            .collect();
        let mut jobs = Vec::new();
        let mut stage_ids = Vec::with_capacity(program.stages.len());
        for tape in &program.stages {
            stage_ids.push(c.build_stage(tape, chunk_len, &mut jobs)?);
        }
        let meta: Vec<(FuncId, String)> = jobs.iter().map(|j| (j.id, j.name.clone())).collect();
        let isa = Arc::clone(&c.isa);
        let mut code_size = 0;
        for ((id, name), compiled) in meta.into_iter().zip(compile_all(&*isa, jobs)) {
            let compiled = compiled?;
            code_size += compiled.bytes.len();
            c.module
                .define_function_bytes(id, compiled.alignment, &compiled.bytes, &compiled.relocs)
                .map_err(|e| codegen_err(&name, e))?;
        }
        c.module
            .finalize_definitions()
            .map_err(|e| codegen_err("program", e))?;
        let stage_fns = stage_ids
            .iter()
            .map(|&id| {
                let p = c.module.get_finalized_function(id);
                // SAFETY: `id` was defined with the signature `fn(ptr)` and
                // the default (C) calling convention.
                unsafe { std::mem::transmute::<*const u8, StageFn>(p) }
            })
            .collect();
        Ok(JitProgram {
            module: Some(c.module),
            stage_fns,
            code_size,
            data_len: program.data_len,
            _splines: splines,
        })
    }

    /// Number of stages.
    pub fn num_stages(&self) -> usize {
        self.stage_fns.len()
    }

    /// Minimum data buffer length.
    pub fn data_len(&self) -> u32 {
        self.data_len
    }

    /// Total machine-code bytes.
    pub fn code_size(&self) -> usize {
        self.code_size
    }

    /// Runs stage `k` on `data` (at least `data_len` values).
    pub fn run_stage(&self, k: usize, data: &mut [f64]) {
        assert!(
            k < self.stage_fns.len(),
            "stage {k} does not exist ({} stages)",
            self.stage_fns.len()
        );
        assert!(
            data.len() >= self.data_len as usize,
            "data buffer has {} slots, the program needs {}",
            data.len(),
            self.data_len
        );
        // SAFETY: the buffer is long enough for every slot the code
        // touches, and the code is alive while `self` is.
        unsafe { (self.stage_fns[k])(data.as_mut_ptr()) }
    }

    /// Runs every stage in order.
    pub fn run_all(&self, data: &mut [f64]) {
        for k in 0..self.stage_fns.len() {
            self.run_stage(k, data);
        }
    }

    /// The raw function of stage `k`.
    ///
    /// Calling it is sound only while this `JitProgram` is alive and with a
    /// pointer to at least [`JitProgram::data_len`] writable f64s not
    /// accessed concurrently.
    pub fn stage_fn(&self, k: usize) -> StageFn {
        self.stage_fns[k]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::expr::testgen::{Ops, Rng, grow, test_spline};
    use crate::expr::{ExprId, Graph};
    use crate::interp::Interpreter;
    use crate::tape::{StageSpec, schedule};
    use std::time::Instant;

    const _: () = {
        const fn assert_send_sync<T: Send + Sync>() {}
        assert_send_sync::<JitProgram>();
    };

    /// A random multi-stage program over `3 · stages` inputs; returns the
    /// graph, the stage specs and the input slots.
    fn random_program(
        rng: &mut Rng,
        n_stages: usize,
        nodes_per_stage: usize,
        outputs_per_stage: usize,
    ) -> (Graph, Vec<StageSpec>) {
        let mut g = Graph::new();
        let splines = [test_spline(&mut g, rng), test_spline(&mut g, rng)];
        let mut pool: Vec<ExprId> = Vec::new();
        let mut bools = Vec::new();
        let mut specs = Vec::new();
        let mut next_out = 1000u32;
        for k in 0..n_stages {
            for s in 0..3 {
                pool.push(g.input((3 * k + s) as u32));
            }
            bools.extend(grow(
                &mut g,
                rng,
                &mut pool,
                nodes_per_stage,
                &splines,
                Ops {
                    kinks: true,
                    bools: true,
                },
            ));
            let mut outputs = Vec::new();
            for j in 0..outputs_per_stage {
                // The newest node always, so the whole stage is exercised.
                let e = if j == 0 {
                    *pool.last().unwrap()
                } else if !bools.is_empty() && rng.chance(0.2) {
                    bools[rng.below(bools.len())]
                } else {
                    pool[rng.below(pool.len())]
                };
                outputs.push((e, next_out));
                next_out += 1;
            }
            specs.push(StageSpec {
                name: format!("stage{k}"),
                outputs,
            });
        }
        (g, specs)
    }

    fn random_inputs(rng: &mut Rng, data_len: u32, n_inputs: usize) -> Vec<f64> {
        let mut data = vec![0.0; data_len as usize];
        for v in data.iter_mut().take(n_inputs) {
            *v = rng.uniform(-2.0, 2.0);
        }
        data
    }

    fn assert_bits_equal(a: &[f64], b: &[f64], what: &str) {
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert!(
                x.to_bits() == y.to_bits(),
                "{what}: slot {i}: {x:e} vs {y:e}"
            );
        }
    }

    #[test]
    fn jit_matches_interpreter_and_eval_on_random_programs() {
        let mut rng = Rng::new(0xC0FFEE);
        for trial in 0..300 {
            let n_stages = 1 + rng.below(3);
            let (n_nodes, n_out) = (10 + rng.below(40), 1 + rng.below(5));
            let (g, specs) = random_program(&mut rng, n_stages, n_nodes, n_out);
            let p = schedule(&g, &specs, 500);
            let jit = JitProgram::compile(&p).unwrap_or_else(|e| panic!("trial {trial}: {e}"));
            let mut interp = Interpreter::new(&p);
            for _ in 0..3 {
                let inputs = random_inputs(&mut rng, p.data_len, 3 * n_stages);
                let mut a = inputs.clone();
                let mut b = inputs.clone();
                // Stage by stage, so a mismatch points at its stage.
                for k in 0..n_stages {
                    interp.run_stage(k, &mut a);
                    jit.run_stage(k, &mut b);
                    assert_bits_equal(&a, &b, &format!("trial {trial} stage {k}"));
                }
                for spec in &specs {
                    for &(e, slot) in &spec.outputs {
                        let want = g.eval(&[e], &inputs)[0];
                        assert!(
                            want.to_bits() == b[slot as usize].to_bits(),
                            "trial {trial}: eval {want:e} vs jit {:e}",
                            b[slot as usize]
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn chunked_stages_match_unchunked() {
        let mut rng = Rng::new(77);
        for trial in 0..20 {
            let (g, specs) = random_program(&mut rng, 2, 80, 6);
            let p = schedule(&g, &specs, 500);
            let whole = JitProgram::compile(&p).unwrap();
            let chunked = JitProgram::compile_with_chunk_len(&p, 1 + rng.below(20)).unwrap();
            let mut interp = Interpreter::new(&p);
            let inputs = random_inputs(&mut rng, p.data_len, 6);
            let (mut a, mut b, mut c) = (inputs.clone(), inputs.clone(), inputs);
            interp.run_all(&mut a);
            whole.run_all(&mut b);
            chunked.run_all(&mut c);
            assert_bits_equal(&a, &b, &format!("trial {trial} whole"));
            assert_bits_equal(&a, &c, &format!("trial {trial} chunked"));
        }
    }

    #[test]
    fn every_operation_matches_direct_f64_computation() {
        let mut g = Graph::new();
        let x = g.input(0);
        let y = g.input(1);
        let s =
            crate::spline::Spline::natural(&[0.0, 1.0, 2.0, 4.0], &[0.0, 2.0, -1.0, 0.5]).unwrap();
        let s_copy = s.clone();
        let sid = g.add_spline(s);
        let c = g.lt(x, y);
        let nc = g.not(c);
        let le = g.le(x, y);
        let both = g.and(c, le);
        let either = g.or(nc, le);
        let outs: Vec<ExprId> = vec![
            g.add(x, y),
            g.sub(x, y),
            g.mul(x, y),
            g.div(x, y),
            g.neg(x),
            g.sqrt(y),
            g.sin(x),
            g.cos(x),
            g.tan(x),
            g.asin(x),
            g.acos(x),
            g.atan(x),
            g.exp(x),
            g.log(y),
            g.abs(x),
            g.powf(y, x),
            g.atan2(x, y),
            g.min(x, y),
            g.max(x, y),
            g.powi(x, 7),
            g.powi(y, -3),
            c,
            nc,
            both,
            either,
            g.select(c, x, y),
            g.spline(sid, x, 0),
            g.spline(sid, y, 1),
            g.spline(sid, x, 2),
            g.spline(sid, x, 3),
        ];
        let spec = StageSpec {
            name: "ops".into(),
            outputs: outs
                .iter()
                .enumerate()
                .map(|(i, &e)| (e, 2 + i as u32))
                .collect(),
        };
        let p = schedule(&g, &[spec], 100);
        let jit = JitProgram::compile(&p).unwrap();
        for &(a, b) in &[(0.3, 1.7), (-0.6, 0.4), (0.5, 0.5), (-0.25, 3.5)] {
            let mut data = vec![0.0; p.data_len as usize];
            data[0] = a;
            data[1] = b;
            jit.run_all(&mut data);
            let p7 = {
                // x^7 by squaring: x, x², x·x², x⁴, (x·x²)·x⁴.
                let x2 = a * a;
                let acc = a * x2;
                let x4 = x2 * x2;
                acc * x4
            };
            let pm3 = {
                let y2 = b * b;
                1.0 / (b * y2)
            };
            let t = |v: bool| if v { 1.0 } else { 0.0 };
            let want = [
                a + b,
                a - b,
                a * b,
                a / b,
                -a,
                b.sqrt(),
                a.sin(),
                a.cos(),
                a.tan(),
                a.asin(),
                a.acos(),
                a.atan(),
                a.exp(),
                b.ln(),
                a.abs(),
                b.powf(a),
                a.atan2(b),
                if a < b { a } else { b },
                if a > b { a } else { b },
                p7,
                pm3,
                t(a < b),
                t(a >= b),
                t(a < b && a <= b),
                t(a >= b || a <= b),
                if a < b { a } else { b },
                s_copy.eval(a, 0),
                s_copy.eval(b, 1),
                s_copy.eval(a, 2),
                s_copy.eval(a, 3),
            ];
            for (i, w) in want.iter().enumerate() {
                let got = data[2 + i];
                assert!(
                    got.to_bits() == w.to_bits(),
                    "output {i} at ({a}, {b}): jit {got:e}, direct {w:e}"
                );
            }
        }
    }

    #[test]
    fn nan_and_infinity_propagate_identically() {
        let mut g = Graph::new();
        let x = g.input(0);
        let y = g.input(1);
        let outs = [
            g.div(x, y),
            g.sqrt(x),
            g.log(x),
            g.min(x, y),
            g.max(x, y),
            g.ne(x, y),
            g.eq(x, y),
            g.powi(y, -2),
        ];
        let spec = StageSpec {
            name: "edge".into(),
            outputs: outs
                .iter()
                .enumerate()
                .map(|(i, &e)| (e, 2 + i as u32))
                .collect(),
        };
        let p = schedule(&g, &[spec], 20);
        let jit = JitProgram::compile(&p).unwrap();
        let mut interp = Interpreter::new(&p);
        for &(a, b) in &[
            (-1.0, 0.0),
            (f64::NAN, 1.0),
            (1.0, f64::NAN),
            (f64::INFINITY, f64::INFINITY),
            (0.0, -0.0),
        ] {
            let mut d1 = vec![0.0; p.data_len as usize];
            d1[0] = a;
            d1[1] = b;
            let mut d2 = d1.clone();
            interp.run_all(&mut d1);
            jit.run_all(&mut d2);
            assert_bits_equal(&d1, &d2, &format!("({a}, {b})"));
        }
    }

    #[test]
    fn programs_can_be_shared_across_threads() {
        let mut g = Graph::new();
        let x = g.input(0);
        let s = g.sin(x);
        let p = schedule(
            &g,
            &[StageSpec {
                name: "s".into(),
                outputs: vec![(s, 1)],
            }],
            2,
        );
        let jit = Arc::new(JitProgram::compile(&p).unwrap());
        let handles: Vec<_> = (0..4)
            .map(|i| {
                let jit = Arc::clone(&jit);
                std::thread::spawn(move || {
                    let mut data = [i as f64, 0.0];
                    jit.run_all(&mut data);
                    data[1] == (i as f64).sin()
                })
            })
            .collect();
        for h in handles {
            assert!(h.join().unwrap());
        }
        assert!(jit.code_size() > 0);
        // The raw function pointer computes the same.
        let mut data = [0.5, 0.0];
        // SAFETY: `jit` is alive and the buffer has data_len slots.
        unsafe { (jit.stage_fn(0))(data.as_mut_ptr()) };
        assert_eq!(data[1], 0.5f64.sin());
    }

    #[test]
    fn empty_stages_compile_and_do_nothing() {
        let g = Graph::new();
        let p = schedule(&g, &[StageSpec::default()], 0);
        let jit = JitProgram::compile(&p).unwrap();
        let mut data: [f64; 0] = [];
        jit.run_all(&mut data);
        assert_eq!(jit.num_stages(), 1);
    }

    #[test]
    #[should_panic(expected = "data buffer has")]
    fn short_buffers_are_rejected() {
        let mut g = Graph::new();
        let x = g.input(3);
        let s = g.sin(x);
        let p = schedule(
            &g,
            &[StageSpec {
                name: "s".into(),
                outputs: vec![(s, 4)],
            }],
            5,
        );
        let jit = JitProgram::compile(&p).unwrap();
        let mut data = [0.0; 3];
        jit.run_all(&mut data);
    }

    #[test]
    fn errors_display_their_cause() {
        let e = JitError::DataTooLarge { data_len: u32::MAX };
        assert!(e.to_string().contains("too large"));
        let e = JitError::Codegen {
            function: "stage 'x'".into(),
            message: "verifier".into(),
        };
        assert!(e.to_string().contains("stage 'x'") && e.to_string().contains("verifier"));
    }

    type Mat = [[ExprId; 3]; 3];

    fn mat_mul(g: &mut Graph, a: &Mat, b: &Mat) -> Mat {
        let mut out = [[ExprId(0); 3]; 3];
        for (i, row) in out.iter_mut().enumerate() {
            for (j, cell) in row.iter_mut().enumerate() {
                let mut acc = g.constant(0.0);
                for k in 0..3 {
                    let t = g.mul(a[i][k], b[k][j]);
                    acc = g.add(acc, t);
                }
                *cell = acc;
            }
        }
        out
    }

    /// Elementary rotation about axis `axis` by the angle `q`.
    fn rot(g: &mut Graph, axis: usize, q: ExprId) -> Mat {
        let (c, s) = (g.cos(q), g.sin(q));
        let ns = g.neg(s);
        let (zero, one) = (g.constant(0.0), g.constant(1.0));
        let (i, j) = ((axis + 1) % 3, (axis + 2) % 3);
        let mut m = [[zero; 3]; 3];
        m[axis][axis] = one;
        m[i][i] = c;
        m[j][j] = c;
        m[i][j] = ns;
        m[j][i] = s;
        m
    }

    /// A kinematics-like workload: a chain of bodies, each rotated by three
    /// joint angles relative to its parent. Stage 0 outputs the body
    /// positions and their Jacobian ∂p/∂q, stage 1 the velocities J q̇,
    /// stage 2 the convective accelerations (∂(J q̇)/∂q) q̇.
    fn chain_model(bodies: usize) -> (Graph, Vec<StageSpec>, usize) {
        let mut g = Graph::new();
        let n_q = bodies * 3;
        let q: Vec<ExprId> = (0..n_q).map(|i| g.input(i as u32)).collect();
        let qd: Vec<ExprId> = (0..n_q).map(|i| g.input((n_q + i) as u32)).collect();
        let zero = g.constant(0.0);
        let one = g.constant(1.0);
        let mut r: Mat = [[zero; 3]; 3];
        for (i, row) in r.iter_mut().enumerate() {
            row[i] = one;
        }
        let mut p = [zero; 3];
        let mut pos = Vec::new();
        for b in 0..bodies {
            for axis in [2, 1, 0] {
                let e = rot(&mut g, axis, q[3 * b + (2 - axis)]);
                r = mat_mul(&mut g, &r, &e);
            }
            let l = [0.3 + 0.01 * b as f64, 0.05, -0.02];
            for (i, pi) in p.iter_mut().enumerate() {
                for (k, &lk) in l.iter().enumerate() {
                    let c = g.constant(lk);
                    let t = g.mul(r[i][k], c);
                    *pi = g.add(*pi, t);
                }
            }
            pos.extend(p);
        }
        let mut vel = Vec::new();
        let mut jac = Vec::new();
        for &pi in &pos {
            let mut v = zero;
            for k in 0..n_q {
                let d = g.diff(pi, k as u32);
                jac.push(d);
                let t = g.mul(d, qd[k]);
                v = g.add(v, t);
            }
            vel.push(v);
        }
        let mut acc = Vec::new();
        for &v in &vel {
            let mut a = zero;
            for k in 0..n_q {
                let d = g.diff(v, k as u32);
                let t = g.mul(d, qd[k]);
                a = g.add(a, t);
            }
            acc.push(a);
        }
        let mut slot = (2 * n_q) as u32;
        let mut outs = |es: &[ExprId]| {
            es.iter()
                .map(|&e| {
                    slot += 1;
                    (e, slot - 1)
                })
                .collect::<Vec<_>>()
        };
        let mut s0 = outs(&pos);
        s0.extend(outs(&jac));
        let specs = vec![
            StageSpec {
                name: "position".into(),
                outputs: s0,
            },
            StageSpec {
                name: "velocity".into(),
                outputs: outs(&vel),
            },
            StageSpec {
                name: "acceleration".into(),
                outputs: outs(&acc),
            },
        ];
        (g, specs, 2 * n_q)
    }

    #[test]
    fn a_large_program_compiles_quickly_and_matches_the_interpreter() {
        let t0 = Instant::now();
        let (g, specs, n_inputs) = chain_model(10);
        let t_build = t0.elapsed();
        let t1 = Instant::now();
        let p = schedule(&g, &specs, 10_000);
        let t_sched = t1.elapsed();
        let n_inst = p.len();
        assert!(
            n_inst >= 20_000,
            "workload too small: {n_inst} instructions"
        );
        let t2 = Instant::now();
        let jit = JitProgram::compile(&p).unwrap();
        let t_jit = t2.elapsed();
        eprintln!(
            "large program: {} graph nodes, {n_inst} tape instructions ({:?} per stage), \
             graph {t_build:?}, schedule {t_sched:?}, JIT compile {t_jit:?}, {} bytes of code",
            g.len(),
            p.stages.iter().map(|t| t.len()).collect::<Vec<_>>(),
            jit.code_size()
        );
        let mut rng = Rng::new(3);
        let inputs = random_inputs(&mut rng, p.data_len, n_inputs);
        let (mut a, mut b) = (inputs.clone(), inputs);
        Interpreter::new(&p).run_all(&mut a);
        jit.run_all(&mut b);
        assert_bits_equal(&a, &b, "large program");
    }
}
