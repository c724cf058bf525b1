//! Bare MCAP iteration: the floor that `grapple identify` is measured against (bench/rates.sh).
//!
//! Reads the file the way a user of the `mcap` crate would (`std::fs::read`, then
//! `mcap::MessageStream` over the bytes: every chunk decompressed, every message record
//! parsed) and prints the message count and the total payload bytes. No grapple code.
//!
//! Usage: cargo run --release -p grapple-bench --bin bare_read -- FILE.mcap

use std::time::Instant;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let path = std::env::args()
        .nth(1)
        .ok_or("usage: bare_read FILE.mcap")?;
    let start = Instant::now();
    let bytes = std::fs::read(&path)?;
    let mut messages: u64 = 0;
    let mut payload: u64 = 0;
    for message in mcap::MessageStream::new(&bytes)? {
        let message = message?;
        messages += 1;
        payload += message.data.len() as u64;
    }
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{path}: {messages} messages, {payload} payload bytes ({:.1} MB file), {secs:.3} s",
        bytes.len() as f64 / 1e6
    );
    Ok(())
}
