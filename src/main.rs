//! The `grapple` command line: simulate, inspect, identify, demo, batch.

mod cli;

use clap::Parser;

fn main() {
    let args = cli::Cli::parse();
    if let Err(e) = cli::run(args) {
        eprintln!("grapple: {e:#}");
        std::process::exit(1);
    }
}
