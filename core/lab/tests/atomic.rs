use std::io::Write;

use coflyers_lab::LabError;
use coflyers_lab::atomic::write_atomic;

fn entries(dir: &std::path::Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn failure_midway_keeps_the_previous_file_and_no_temporary() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.txt");
    write_atomic(&path, |w| {
        w.write_all(b"complete").map_err(|e| LabError::io("x", e))
    })
    .unwrap();
    let err = write_atomic(&path, |w| {
        w.write_all(&[b'p'; 100_000]).unwrap(); // more than the buffer: reaches the temp file
        Err(LabError::InvalidInput("stop".into()))
    });
    assert!(matches!(err, Err(LabError::InvalidInput(_))));
    assert_eq!(std::fs::read(&path).unwrap(), b"complete");
    assert_eq!(entries(dir.path()), ["out.txt"]);
}

#[test]
fn success_replaces_the_file_whole() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("out.txt");
    std::fs::write(&path, b"old content that is longer").unwrap();
    write_atomic(&path, |w| {
        w.write_all(b"new").map_err(|e| LabError::io("x", e))
    })
    .unwrap();
    assert_eq!(std::fs::read(&path).unwrap(), b"new");
    assert_eq!(entries(dir.path()), ["out.txt"]);
}
