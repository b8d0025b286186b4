//! (d) The vasarhelyi plugin loaded from its shared library flies bit-identically to the
//! statically linked build, and bad libraries are refused with a clear error.

use std::path::PathBuf;

use coflyers_host::{LoadedLibrary, Plugin};
use coflyers_sim::scenario::{Override, load_file};
use coflyers_sim::world::World;

/// `libvasarhelyi.so`, built beside the test binaries by the workspace build.
fn shared_library() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(|d| d.parent()).unwrap();
    let name = format!(
        "{}vasarhelyi{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    for cand in [dir.join(&name), dir.join("deps").join(&name)] {
        if cand.exists() {
            return cand;
        }
    }
    panic!(
        "{name} not found next to {} (build the workspace: cargo build -p vasarhelyi)",
        dir.display()
    );
}

fn fly(dynamic: bool) -> Vec<u64> {
    let path = format!(
        "{}/../../configs/vasarhelyi.toml",
        env!("CARGO_MANIFEST_DIR")
    );
    let ov = [
        Override::parse("time_max=8").unwrap(),
        Override::parse("number=16").unwrap(),
    ];
    let scenario = load_file(path.as_ref(), &ov).unwrap();
    let lib = dynamic.then(|| LoadedLibrary::load(&shared_library()).unwrap());
    let mut world = World::new(&scenario, "vasarhelyi", &vasarhelyi::PARAMS, &mut |v, c| {
        let p = match &lib {
            Some(lib) => Plugin::from_library(lib, v, c),
            None => Plugin::from_static(vasarhelyi::vtable(), v, c),
        };
        let p = p.map_err(|e| e.to_string())?;
        assert_eq!(p.is_dynamic(), dynamic);
        Ok(Box::new(p) as _)
    })
    .unwrap();
    world.run(&mut |_, _| {}).unwrap();
    let mut bits: Vec<u64> = world
        .trajectory()
        .states
        .iter()
        .flat_map(|a| [a.position_m, a.velocity_mps].concat())
        .map(f64::to_bits)
        .collect();
    bits.extend(world.metrics().values.iter().map(|v| v.to_bits()));
    bits
}

#[test]
fn dynamic_build_is_bit_identical_to_static() {
    let (s, d) = (fly(false), fly(true));
    assert!(!s.is_empty());
    assert!(
        s == d,
        "the dlopen'ed plugin diverged from the static build"
    );
}

#[test]
fn loaded_library_reports_its_metadata() {
    let lib = LoadedLibrary::load(&shared_library()).unwrap();
    assert_eq!(coflyers_abi::host::plugin_name(lib.vtable()), "vasarhelyi");
    assert_eq!(
        coflyers_abi::host::plugin_params(lib.vtable()).len(),
        vasarhelyi::PARAMS.len()
    );
}

#[test]
fn non_plugins_are_refused_with_the_path() {
    let dir = tempfile::tempdir().unwrap();
    let junk = dir.path().join("libjunk.so");
    std::fs::write(&junk, b"\x7fELF not really").unwrap();
    let err = LoadedLibrary::load(&junk)
        .err()
        .expect("junk must not load")
        .to_string();
    assert!(err.contains("libjunk.so"), "{err}");
    let missing = LoadedLibrary::load(&dir.path().join("nope.so"))
        .err()
        .unwrap()
        .to_string();
    assert!(missing.contains("nope.so"), "{missing}");
    // A real shared library without our entry symbol (this test binary's libc is one).
    let libc = [
        "/lib/x86_64-linux-gnu/libc.so.6",
        "/usr/lib/x86_64-linux-gnu/libc.so.6",
        "/lib/aarch64-linux-gnu/libc.so.6",
    ]
    .into_iter()
    .find(|p| std::path::Path::new(p).exists());
    if let Some(libc) = libc {
        let err = LoadedLibrary::load(libc.as_ref())
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("no exported symbol"), "{err}");
    }
}
