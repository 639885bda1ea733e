//! Machine code: every built function compiled by Cranelift, on worker
//! threads when the program is large enough to pay for them.

use super::function::Job;
use super::{JitError, codegen_err};
use cranelift_codegen::Context;
use cranelift_codegen::control::ControlPlane;
use cranelift_codegen::isa::TargetIsa;
use cranelift_module::ModuleReloc;
use std::sync::Mutex;

/// Below this many instructions in total, compiling on the calling thread
/// beats spawning workers.
const PARALLEL_THRESHOLD: usize = 4_000;

/// Machine code of one function, ready for `define_function_bytes`.
pub(super) struct Compiled {
    pub(super) bytes: Vec<u8>,
    pub(super) alignment: u64,
    pub(super) relocs: Vec<ModuleReloc>,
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
pub(super) fn compile_all(isa: &dyn TargetIsa, jobs: Vec<Job>) -> Vec<Result<Compiled, JitError>> {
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
