//! The `formica` binary: the command line of `lib.rs`.

use std::process::ExitCode;

fn main() -> ExitCode {
    // Piped into `head`, end quietly as command-line tools do instead of
    // panicking on a closed stdout.
    // SAFETY: restoring a signal's default disposition at start-up, before
    // any thread exists.
    #[cfg(unix)]
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    ExitCode::from(formica::main_with(std::env::args_os()))
}
