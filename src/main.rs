//! The `bake` binary: parse arguments, run, map errors to exit codes (see `cli`).

use clap::Parser;

fn main() {
    let cli = match bake::cli::Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            // Help and version are not errors; clap's other errors are usage errors (2).
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            std::process::exit(code);
        }
    };
    if let Err(e) = bake::cli::run(cli) {
        eprintln!("{e}");
        std::process::exit(e.exit_code());
    }
}
