use coflyers_lab::run_dir;
use coflyers_lab::utc::UtcTime;

#[test]
fn name_has_timestamp_and_suffixes_on_collision() {
    let root = tempfile::tempdir().unwrap();
    let out = root.path().join("out/nested");
    let t = UtcTime::from_unix_secs(1_709_251_199);
    let a = run_dir::create_at(&out, "flock", t).unwrap();
    let b = run_dir::create_at(&out, "flock", t).unwrap();
    let c = run_dir::create_at(&out, "flock", t).unwrap();
    assert_eq!(a, out.join("flock-20240229-235959"));
    assert_eq!(b, out.join("flock-20240229-235959-2"));
    assert_eq!(c, out.join("flock-20240229-235959-3"));
    assert!(a.is_dir() && b.is_dir() && c.is_dir());
}

#[test]
fn unsafe_characters_are_replaced() {
    let root = tempfile::tempdir().unwrap();
    let t = UtcTime::from_unix_secs(0);
    let d = run_dir::create_at(root.path(), "../a b/c", t).unwrap();
    assert_eq!(d, root.path().join(".._a_b_c-19700101-000000"));
    let e = run_dir::create_at(root.path(), "..", t).unwrap();
    assert_eq!(e, root.path().join("run-19700101-000000"));
}

#[test]
fn create_uses_current_utc_time() {
    let root = tempfile::tempdir().unwrap();
    let before = UtcTime::now().compact();
    let d = run_dir::create(root.path(), "now").unwrap();
    let after = UtcTime::now().compact();
    let name = d.file_name().unwrap().to_str().unwrap();
    let stamp = name.strip_prefix("now-").unwrap();
    assert_eq!(stamp.len(), 15, "{name}");
    assert!(
        before.as_str() <= stamp && stamp <= after.as_str(),
        "{before} {stamp} {after}"
    );
}
