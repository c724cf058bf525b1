//! Chunk message counts by the official `mcap` crate (the oracle of the damage tests).

/// Messages in the chunk that starts at byte `chunk_start` of the MCAP file `bytes`, by
/// the official `mcap` crate's summary and message indexes.
pub fn messages_in_chunk(bytes: &[u8], chunk_start: usize) -> usize {
    let summary = mcap::Summary::read(bytes).unwrap().unwrap();
    let ci = summary
        .chunk_indexes
        .iter()
        .find(|c| c.chunk_start_offset == chunk_start as u64)
        .unwrap();
    summary
        .read_message_indexes(bytes, ci)
        .unwrap()
        .values()
        .map(Vec::len)
        .sum()
}
