//! The `hilc` command. All work happens in [`hilc_cli`]; this only hands
//! over the arguments and the exit status.

fn main() -> std::process::ExitCode {
    // A file that reaches the process's size limit is a failed write the
    // recorder reports (and the run stops on), not a signal that kills
    // the process mid-run.
    #[cfg(unix)]
    // SAFETY: setting a signal's disposition to "ignore" before any thread
    // is started has no memory-safety preconditions.
    unsafe {
        libc::signal(libc::SIGXFSZ, libc::SIG_IGN);
    }
    hilc_cli::main_with_args(std::env::args_os())
}
