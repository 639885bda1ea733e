//! Lowering scheduled tapes to Cranelift IR and JIT-compiling them for the
//! host.
//!
//! Guarantees:
//! - Each stage becomes native code callable as `extern "C" fn(data: *mut
//!   f64)` that computes bit-for-bit what [`crate::backend::interp::Interpreter`]
//!   computes: arithmetic maps to single IEEE instructions (`fadd`, `fsub`,
//!   `fmul`, `fdiv`, `sqrt`, `fabs`, `fneg`; Cranelift never fuses them),
//!   `powi` emits the multiplication schedule of [`crate::expr::num::powi_steps`],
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
//!
//! Here: [`JitProgram`] and its errors. `function.rs` builds functions
//! (host ISA, ABI, stages and chunks), `lower.rs` lowers each tape
//! instruction, `intrinsics.rs` lists the functions the code calls,
//! `chunks.rs` splits long tapes and `codegen.rs` compiles to machine code.

mod chunks;
mod codegen;
mod function;
mod intrinsics;
mod lower;
#[cfg(test)]
mod tests;

use crate::ir::tape::Program;
use crate::spline::Spline;
use codegen::compile_all;
use cranelift_jit::JITModule;
use cranelift_module::{FuncId, Module};
use function::Compiler;
use std::fmt;
use std::sync::Arc;

/// Default maximum number of tape instructions per generated function.
///
/// Chunking costs some run time (values crossing a boundary go through
/// memory) and buys parallel compilation of a single long stage; below
/// this length a stage is always one function.
pub const CHUNK_LEN: usize = 16_384;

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

fn codegen_err(function: &str, e: impl fmt::Display) -> JitError {
    JitError::Codegen {
        function: function.to_string(),
        message: e.to_string(),
    }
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
