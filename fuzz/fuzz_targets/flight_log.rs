//! The flight-log reader on arbitrary files: never panics, never allocates without bound,
//! ends cleanly, torn or with an error. The first byte picks the input: the raw bytes as a
//! whole file, or a valid preamble and header followed by the bytes as frames.
#![no_main]

use std::io::Write;

use coflyers_commander::log::file::{PREAMBLE_BYTES, preamble};
use coflyers_commander::log::{FlightLogReader, LogHeader};
use libfuzzer_sys::fuzz_target;

fn file_bytes(data: &[u8]) -> Vec<u8> {
    match data.split_first() {
        Some((&mode, rest)) if mode & 1 == 1 => {
            let json = HEADER.get_or_init(header_json);
            let mut v = Vec::with_capacity(PREAMBLE_BYTES + 8 + json.len() + rest.len());
            v.extend(preamble());
            v.extend((json.len() as u32).to_le_bytes());
            v.extend(crc32(&json).to_le_bytes());
            v.extend(json);
            v.extend(rest);
            v
        }
        _ => data.to_vec(),
    }
}

static HEADER: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();

fn header_json() -> Vec<u8> {
    // The writer's own encoding of a default header.
    let dir = std::env::temp_dir().join(format!("coflyers-fuzz-hdr-{}", std::process::id()));
    let _ = std::fs::create_dir_all(&dir);
    let path = dir.join("h.cflog");
    let (_, _, w) = coflyers_commander::log::FlightLog::create(&path, &LogHeader::default(), 1)
        .expect("header log");
    drop(w);
    let bytes = std::fs::read(&path).expect("read");
    let len = u32::from_le_bytes(bytes[24..28].try_into().unwrap()) as usize;
    bytes[32..32 + len].to_vec()
}

fn crc32(data: &[u8]) -> u32 {
    let mut crc = !0u32;
    for &b in data {
        crc ^= u32::from(b);
        for _ in 0..8 {
            crc = if crc & 1 != 0 { (crc >> 1) ^ 0xEDB8_8320 } else { crc >> 1 };
        }
    }
    !crc
}

fuzz_target!(|data: &[u8]| {
    let path = std::env::temp_dir().join(format!("coflyers-fuzz-{}.cflog", std::process::id()));
    let mut f = std::fs::File::create(&path).expect("temp file");
    f.write_all(&file_bytes(data)).expect("write");
    drop(f);
    let Ok((_, mut reader)) = FlightLogReader::open(&path) else {
        return;
    };
    for _ in 0..100_000 {
        match reader.next_frame() {
            Ok(Some(_)) => {}
            Ok(None) | Err(_) => break,
        }
    }
});
