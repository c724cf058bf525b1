//! The `grapple` command line: simulate, inspect, identify, demo, batch.

mod cli;

use clap::Parser;

fn main() {
    let args = cli::Cli::parse();
    match cli::run(args) {
        Ok(cli::Exit::Complete) => {}
        Ok(cli::Exit::Lossy) => std::process::exit(cli::EXIT_LOSSY),
        Ok(cli::Exit::Failed) => std::process::exit(1),
        Err(e) => {
            eprintln!("grapple: {e:#}");
            std::process::exit(1);
        }
    }
}
