#![doc = include_str!("../README.md")]

use std::path::{Path, PathBuf};

/// The repository's `tests/data/` directory (absolute); panics if it is missing.
pub fn data_dir() -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("data");
    assert!(
        dir.is_dir(),
        "test data directory {} is missing: it is part of the repository (tests/data)",
        dir.display()
    );
    dir
}

/// `relative` inside [`data_dir`] (a file or a folder); panics naming the path if it is missing.
pub fn data(relative: impl AsRef<Path>) -> PathBuf {
    let path = data_dir().join(relative);
    assert!(
        path.exists(),
        "test data {} is missing: it is part of the repository (tests/data)",
        path.display()
    );
    path
}

#[cfg(test)]
mod tests {
    /// Every file the README's table promises is there.
    #[test]
    fn data_is_in_place() {
        for f in [
            "coflyers/xml/parameters.xml",
            "coflyers/stl/CoFlyers.STL",
            "coflyers/terrain/canyon_snow_sub.png",
            "reference/vasarhelyi_default_trace_states.csv",
            "reference/vicsek95_h_d_l_n_timeseries.csv",
        ] {
            assert!(super::data(f).is_file(), "{f}");
        }
    }

    /// A missing file is a panic naming it, not an empty result.
    #[test]
    #[should_panic(expected = "no/such.csv is missing")]
    fn missing_data_panics() {
        super::data("no/such.csv");
    }
}
