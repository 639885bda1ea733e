//! Building functions: the host ISA and its flags, the intrinsics imported
//! into the module, one function's signature (the ABI: a pointer to the
//! data buffer, plus the spill buffer for a chunk) and its single-block
//! body, and a stage as one function or chunks called by a driver.

use super::chunks::plan_chunks;
use super::intrinsics::{CALLEES, Callee};
use super::lower::Lowerer;
use super::{JitError, codegen_err};
use crate::ir::tape::Tape;
use cranelift_codegen::ir::{
    AbiParam, FuncRef, Function, InstBuilder, StackSlotData, StackSlotKind, Type, UserFuncName,
    Value,
};
use cranelift_codegen::isa::{OwnedTargetIsa, TargetFrontendConfig};
use cranelift_codegen::settings::{self, Configurable};
use cranelift_frontend::{FunctionBuilder, FunctionBuilderContext};
use cranelift_jit::{JITBuilder, JITModule};
use cranelift_module::{FuncId, Linkage, Module, default_libcall_names};
use std::sync::Arc;

/// A function whose IR is built and which awaits compilation.
pub(super) struct Job {
    pub(super) id: FuncId,
    pub(super) name: String,
    /// Tape instructions it covers (for load balancing).
    pub(super) weight: usize,
    pub(super) func: Function,
}

/// Shared state while building the IR of one program.
pub(super) struct Compiler {
    pub(super) module: JITModule,
    pub(super) isa: OwnedTargetIsa,
    pub(super) ptr: Type,
    pub(super) frontend: TargetFrontendConfig,
    pub(super) callee_ids: Vec<FuncId>,
    pub(super) spline_addrs: Vec<i64>,
    pub(super) fctx: FunctionBuilderContext,
}

impl Compiler {
    pub(super) fn new() -> Result<Compiler, JitError> {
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
    pub(super) fn build(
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
    pub(super) fn build_stage(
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
pub(super) struct FuncRefs<'m> {
    pub(super) module: &'m mut JITModule,
    pub(super) ids: &'m [FuncId],
    pub(super) refs: [Option<FuncRef>; CALLEES.len()],
}

impl FuncRefs<'_> {
    pub(super) fn get(&mut self, b: &mut FunctionBuilder, c: Callee) -> FuncRef {
        let i = c.index();
        *self.refs[i].get_or_insert_with(|| self.module.declare_func_in_func(self.ids[i], b.func))
    }

    /// Imports a function defined in this module (a chunk of a stage).
    pub(super) fn declare(&mut self, b: &mut FunctionBuilder, id: FuncId) -> FuncRef {
        self.module.declare_func_in_func(id, b.func)
    }
}
