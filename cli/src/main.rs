//! The `hilc` command. All work happens in [`hilc_cli`]; this only hands
//! over the arguments and the exit status.

fn main() -> std::process::ExitCode {
    hilc_cli::main_with_args(std::env::args_os())
}
